"""The converter's fast paths against the record-by-record walk and the general decoder (issue 20):

- chunks located from their message indexes (`record_scan`, tested on its own in test_record_scan.py) give the
  reader's counts and the dataset of the record walk, on our files and on files whose message indexes were
  corrupted (they are data, not trusted);
- frames grouped with numpy from bulk segments (`ingest.take_segment`) give the rows the message loop gives,
  also with odd log times (a message at an earlier time, duplicated, missing or moved messages) and row groups
  of a few frames.

The oracle is the same file read the general way (`ingest_file(fast=False)`, no bulk walk) and, for intact
files, the hashes of the converter before these paths (tests/data/sessions/hashes.json)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
from session_rewrite import rewrite_session
from table_hash import staged_hashes

from sensorimotor.datasets import fast_decode as fd
from sensorimotor.datasets.ingest import DECODED_TOPICS, ingest_file
from sensorimotor.errors import InputFileError
from sensorimotor.paths import file_sha256
from sensorimotor.recorder.log import bulk_walk as bw
from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.log.log_reader import SessionReader

DATA = Path(__file__).parent.parent / "data" / "sessions"
KINDS = ("babble", "teach", "trajectory", "demo", "explore")
BEFORE = json.loads((DATA / "hashes.json").read_text())


def convert(path: Path, staging: Path, fast: bool, recover: bool = False, batch_frames: int = 4096
            ) -> dict[str, str] | str:
    """The staged session's hashes, or the refusal's one line."""
    try:
        return staged_hashes(ingest_file(path, file_sha256(path), staging, fast=fast, recover=recover,
                                         batch_frames=batch_frames))
    except InputFileError as exc:
        return f"refused: {exc}"


def rewrite(src: Path, dst: Path, messages) -> None:
    """`src` written again with its messages replaced by `messages(list of (topic, log_time, data)) -> list of
    (topic, log_time, data)` (file order; publish time = log time, sequence = position)."""
    rewrite_session(src, dst, lambda old: ((topic, t, data, t, seq) for seq, (topic, t, data)
                                           in enumerate(messages([m[:3] for m in old]))))


@pytest.fixture()
def located(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts the chunks whose records were found from their message indexes (`bulk_walk._tiled` for a walk
    batch of our logs' chunks at once, `record_scan.scan_chunk` for one chunk)."""
    found = [0]
    scan, tiled = bw.scan_chunk, bw._tiled

    def counting(*args):
        got = scan(*args)
        found[0] += got is not None
        return got

    def counting_tiled(*args):
        got = tiled(*args)
        found[0] += int(got[0].sum())
        return got

    monkeypatch.setattr(bw, "scan_chunk", counting)
    monkeypatch.setattr(bw, "_tiled", counting_tiled)
    return found


def read_both(path: Path) -> tuple[SessionReader, SessionReader]:
    """`path` read record by record (no bulk decoder) and the way `ingest` reads it (bulk segments)."""
    plain, fast = SessionReader(path, decode=DECODED_TOPICS), SessionReader(path, decode=DECODED_TOPICS,
                                                                         bulk=fd.bulk_decoder)
    plain.read_all()
    fast.bulk_segments = True
    fast.read_all()
    return plain, fast


@pytest.mark.parametrize("kind", KINDS)
def test_the_message_indexes_locate_the_records_of_our_files(kind, tmp_path, located):
    src = tmp_path / "small-chunks.mcap"
    rewrite(DATA / f"{kind}.mcap", src, lambda msgs: msgs)
    for path in (DATA / f"{kind}.mcap", src):  # our recorder's files, the mcap library writer's
        before = located[0]
        plain, fast = read_both(path)
        assert (fast.counts, fast.messages_read, fast.first_time, fast.last_time) == \
            (plain.counts, plain.messages_read, plain.first_time, plain.last_time)
        assert located[0] > before


def corrupt_indexes(data: bytes, rng: np.random.Generator, hits: int) -> bytes:
    """`data` (an MCAP file) with `hits` random changes to its message index records (offsets moved, swapped,
    duplicated or set at random, a declared length changed): the records stay where they are."""
    out = bytearray(data)
    spots = []
    pos = 8
    while pos + 9 <= len(out):
        op, length = struct.unpack_from("<BQ", out, pos)
        if op == 0x02:
            break
        if op == 0x07 and length > 6:
            spots.append((pos + 9, length))
        pos += 9 + length
    assert spots
    for _ in range(hits):
        body, length = spots[int(rng.integers(len(spots)))]
        n = (length - 6) // 16
        what = int(rng.integers(6))
        if what == 5 or not n:  # the entries' declared length
            struct.pack_into("<I", out, body + 2, int(rng.integers(0, length + 16)))
            continue
        i = body + 6 + 16 * int(rng.integers(n)) + 8  # an entry's offset
        (old,) = struct.unpack_from("<Q", out, i)
        j = body + 6 + 16 * int(rng.integers(n)) + 8
        anything = int(rng.integers(0, 1 << 64, dtype=np.uint64))
        new = [old + int(rng.integers(1, 40)), max(old - int(rng.integers(1, 40)), 0),
               struct.unpack_from("<Q", out, j)[0], int(rng.integers(0, 1 << 16)), anything][what]
        struct.pack_into("<Q", out, i, new)
    return bytes(out)


@pytest.mark.parametrize("seed", range(10))
def test_corrupted_message_indexes_change_nothing(seed, tmp_path, located):
    """Message indexes are data: wrong ones are not trusted (the record walk takes the chunk), so the reader's
    counts and the dataset are those of the intact file."""
    rng = np.random.default_rng(seed)
    kind = KINDS[seed % len(KINDS)]
    src = tmp_path / "small.mcap"
    rewrite(DATA / f"{kind}.mcap", src, lambda msgs: msgs)
    bad = tmp_path / "bad-index.mcap"
    bad.write_bytes(corrupt_indexes(src.read_bytes(), rng, hits=int(rng.integers(1, 6))))
    plain, fast = read_both(bad)
    assert (fast.counts, fast.messages_read, fast.first_time, fast.last_time) == \
        (plain.counts, plain.messages_read, plain.first_time, plain.last_time)
    assert located[0] > 0  # (the chunks whose indexes were left alone)
    got, want = convert(bad, tmp_path / "bad", fast=True), convert(src, tmp_path / "good", fast=False)
    assert isinstance(got, dict) and isinstance(want, dict)
    assert (got["frames"], got["markers"]) == (want["frames"], want["markers"]) == \
        (BEFORE[kind]["frames"], BEFORE[kind]["markers"])


@pytest.mark.parametrize("kind", KINDS)
def test_row_groups_of_a_few_frames_give_the_same_rows(kind, tmp_path):
    src = DATA / f"{kind}.mcap"
    assert convert(src, tmp_path / "fast", fast=True, batch_frames=7) == BEFORE[kind]
    assert convert(src, tmp_path / "general", fast=False, batch_frames=5) == BEFORE[kind]


EDITS = ("earlier", "duplicate", "drop", "later", "same-time-after")


def _edit(what: str, seed: int):
    """An edit of a session's message list (`what` at a random message): one of the odd orders a foreign or
    damaged file may hold."""
    rng = np.random.default_rng(seed)
    topic = [S.TOPIC_JOINT_STATES, S.TOPIC_JOINT_COMMAND, S.TOPIC_MARKERS][int(rng.integers(3))]

    def edit(msgs):
        msgs = list(msgs)
        on_topic = [i for i, m in enumerate(msgs) if m[0] == topic]
        i = on_topic[int(rng.integers(2, len(on_topic) - 2))]
        t_topic, t, data = msgs[i]
        if what == "earlier":  # a log time that goes backwards
            msgs[i] = (t_topic, t - int(rng.integers(1, 3)) * 40_000_000, data)
        elif what == "duplicate":  # the same topic twice in a frame (the last one counts)
            other = next(m for m in msgs[i + 1:] if m[0] == t_topic)
            msgs.insert(i + 1, (t_topic, t, other[2]))
        elif what == "drop":  # a frame without this topic
            del msgs[i]
        else:
            j = i  # the frame's last message
            while j + 1 < len(msgs) and msgs[j + 1][1] == t:
                j += 1
            if what == "later":  # moved into the next frame, first there (two of its topic there, none here)
                msgs.insert(j, (t_topic, msgs[j + 1][1], msgs.pop(i)[2]))
            else:  # after the frame's other messages, at its time
                msgs.insert(j, msgs.pop(i))
        return msgs

    return edit


@pytest.fixture()
def blocks(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts the frames the converter adds as numpy blocks (so a test sees that path was taken)."""
    from sensorimotor.datasets.frame_writer import FrameWriter

    added = [0]
    add = FrameWriter.add_block

    def counting(self, block):
        added[0] += len(block)
        return add(self, block)

    monkeypatch.setattr(FrameWriter, "add_block", counting)
    return added


@pytest.mark.parametrize("what", EDITS)
@pytest.mark.parametrize("kind", KINDS)
def test_odd_message_orders_convert_alike_both_ways(kind, what, tmp_path, blocks):
    src = tmp_path / "odd.mcap"
    rewrite(DATA / f"{kind}.mcap", src, _edit(what, KINDS.index(kind) * 10 + EDITS.index(what)))
    for recover in (False, True):
        fast = convert(src, tmp_path / f"fast-{recover}", fast=True, recover=recover)
        general = convert(src, tmp_path / f"general-{recover}", fast=False, recover=recover)
        assert fast == general
    if what == "earlier":
        assert "log times go backwards" in str(fast)
    else:
        assert blocks[0] > 0
        assert isinstance(fast, dict)
        if what == "same-time-after":  # (a frame's messages in another order: the same rows)
            assert (fast["frames"], fast["markers"]) == (BEFORE[kind]["frames"], BEFORE[kind]["markers"])
