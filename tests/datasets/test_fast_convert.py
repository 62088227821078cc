"""Conversion with the bulk decoder of our messages (`datasets.fast_decode`) against the protobuf decoder and against
the converter before it existed, on a recording of every session kind (tests/data/sessions, 37-87 KB each,
recorded with `sensorimotor record <kind>` at seed 3).

`hashes.json` holds each table's content hash (`table_hash`) as converted by commit 7013f59, before the bulk
decoder: the same rows must come out now. Damaged payloads (a byte changed inside a message of a file whose
chunks and CRCs are valid) must give the same dataset or the same one-line refusal both ways."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from session_rewrite import rewrite_session
from table_hash import staged_hashes

from sensorimotor.datasets import fast_decode as fd
from sensorimotor.datasets.ingest import ingest_file
from sensorimotor.errors import InputFileError
from sensorimotor.paths import file_sha256

DATA = Path(__file__).parent.parent / "data" / "sessions"
KINDS = ("babble", "teach", "trajectory", "demo", "explore")
BEFORE = json.loads((DATA / "hashes.json").read_text())


def convert(path: Path, staging: Path, fast: bool, recover: bool = False) -> dict[str, str] | str:
    """The staged session's hashes, or the refusal's one line."""
    try:
        return staged_hashes(ingest_file(path, file_sha256(path), staging, fast=fast, recover=recover))
    except InputFileError as exc:
        return f"refused: {exc}"


@pytest.fixture()
def bulk_rows(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts the messages the bulk decoder takes (so a test sees the fast path was used)."""
    taken = [0]
    decode = fd.BulkDecoder.decode_indexed  # (`decode` is its list form)

    def counting(self, buf, starts, ends):
        batches, which, index = decode(self, buf, starts, ends)
        taken[0] += int((which >= 0).sum())
        return batches, which, index

    monkeypatch.setattr(fd.BulkDecoder, "decode_indexed", counting)
    return taken


@pytest.mark.parametrize("kind", KINDS)
def test_every_session_kind_converts_to_the_rows_it_did_before_the_bulk_decoder(kind, tmp_path, bulk_rows):
    src = DATA / f"{kind}.mcap"
    got = convert(src, tmp_path / "fast", fast=True)
    assert bulk_rows[0] > 0
    assert got == BEFORE[kind]
    assert convert(src, tmp_path / "general", fast=False) == BEFORE[kind]


def rewrite(src: Path, dst: Path, mutate) -> None:
    """`src` written again with each message's payload passed through
    `mutate(topic, index on its topic, payload) -> payload`."""
    def each(old):
        seen: dict[str, int] = {}
        for topic, t, data, publish, seq in old:
            k = seen[topic] = seen.get(topic, -1) + 1
            yield topic, t, mutate(topic, k, data), publish, seq

    rewrite_session(src, dst, each)


@pytest.mark.parametrize("seed", range(8))
def test_damaged_payloads_convert_alike_both_ways(seed, tmp_path, bulk_rows):
    """A few bytes changed in a few messages of the bulk topics: the same dataset, or the same refusal (with and
    without --recover)."""
    rng = np.random.default_rng(seed)
    kind = KINDS[seed % len(KINDS)]
    topics = fd.BULK_TOPICS
    hits = {(topics[int(rng.integers(len(topics)))], int(rng.integers(1, 30))) for _ in range(3)}

    def mutate(topic: str, k: int, data: bytes) -> bytes:
        if (topic, k) not in hits or not data:
            return data
        b = bytearray(data)
        for _ in range(int(rng.integers(1, 3))):
            b[int(rng.integers(len(b)))] = int(rng.integers(256))
        return bytes(b)

    src = tmp_path / "damaged.mcap"
    rewrite(DATA / f"{kind}.mcap", src, mutate)
    for recover in (False, True):
        fast = convert(src, tmp_path / f"fast-{recover}", fast=True, recover=recover)
        general = convert(src, tmp_path / f"general-{recover}", fast=False, recover=recover)
        assert fast == general
    assert bulk_rows[0] > 0


def test_an_undamaged_rewrite_is_the_same_dataset(tmp_path):
    """The rewrite itself changes nothing the converter sees (so the damaged cases test the damage only)."""
    src = tmp_path / "same.mcap"
    rewrite(DATA / "demo.mcap", src, lambda topic, k, data: data)
    got = convert(src, tmp_path / "s", fast=True)
    assert isinstance(got, dict)
    # (the segments and the session row name the session, whose id is the file's hash)
    assert (got["frames"], got["markers"]) == (BEFORE["demo"]["frames"], BEFORE["demo"]["markers"])


@pytest.mark.parametrize("cut", [0.3, 0.55, 0.8, 0.97])
def test_a_cut_or_flipped_file_salvages_the_same_frames_both_ways(cut, tmp_path, bulk_rows):
    """Damage at the chunk level (a file cut short, a byte flipped inside a compressed chunk): with --recover both
    paths keep the same frames; without, the same one-line refusal."""
    data = (DATA / "trajectory.mcap").read_bytes()
    at = int(len(data) * cut)
    cut_file, flipped = tmp_path / "cut.mcap", tmp_path / "flipped.mcap"
    cut_file.write_bytes(data[:at])
    flipped.write_bytes(data[:at] + bytes([data[at] ^ 0x5A]) + data[at + 1:])
    for src in (cut_file, flipped):
        for recover in (False, True):
            fast = convert(src, tmp_path / f"fast-{src.stem}-{recover}", fast=True, recover=recover)
            general = convert(src, tmp_path / f"general-{src.stem}-{recover}", fast=False, recover=recover)
            assert fast == general, (src.name, recover)
    if cut > 0.7:  # (the first half of the file is mostly the model attachment)
        assert bulk_rows[0] > 0
