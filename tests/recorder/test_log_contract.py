"""The log contract: the typed session record, the format version check, the one reader and its bounds."""

from __future__ import annotations

import json
import re
import struct
import sys
import zlib
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parents[1] / "datasets"))  # the logfactory helper
from logfactory import write_log  # noqa: E402

from sensorimotor.cli import app  # noqa: E402
from sensorimotor.errors import InputFileError  # noqa: E402
from sensorimotor.recorder import schemas as S  # noqa: E402
from sensorimotor.recorder.inspect import inspect_file  # noqa: E402
from sensorimotor.recorder.log_reader import LIMITS, SegmentTracker, SessionReader, open_session  # noqa: E402
from sensorimotor.recorder.metadata import SessionEnd, SessionMeta  # noqa: E402

ROOT = Path(__file__).parents[2]
PACKAGES = ("sensorimotor", "recorder", "datasets", "training", "replay", "experiments")
SRC = "/x.mcap"


def _meta(**kw) -> SessionMeta:
    base = dict(kind="babble", behaviour="rw", params={"a": 1}, arm="left", robot="nao", effector="hand_left",
                tool=False, seed=3, fps=25, timestep=0.002, duration_requested=4.0, package_version="0.1.0",
                mjcf_sha256="0f" * 32, wall_clock_start="2026-01-01T00:00:00+00:00",
                markers=("hand_left", "hand_right"), joints=S.NAO_JOINTS, robots={"nao": S.NAO_JOINTS},
                vision={"mode": "geometric"})
    return SessionMeta(**(base | kw))


names = st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,10}", fullmatch=True)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**63 - 1), fps=st.sampled_from([1, 10, 25, 30, 500]),
       timestep=st.floats(1e-5, 0.1), duration=st.one_of(st.none(), st.floats(0.01, 1e6)),
       markers=st.lists(names, min_size=1, max_size=4, unique=True), tool=st.booleans(),
       arm=st.sampled_from([None, "left", "right"]), extra=st.lists(names, max_size=6, unique=True))
def test_session_record_round_trips(seed, fps, timestep, duration, markers, tool, arm, extra):
    joints = tuple(dict.fromkeys((*S.NAO_JOINTS, *(f"X{e}" for e in extra))))
    robots = {"nao": S.NAO_JOINTS, "other": joints[len(S.NAO_JOINTS):]}
    meta = _meta(seed=seed, fps=fps, timestep=timestep, duration_requested=duration, markers=tuple(markers),
                 effector=markers[-1], tool=tool, arm=arm, joints=joints, robots=robots)
    record = meta.encode()
    assert all(isinstance(v, str) for v in record.values())
    assert SessionMeta.decode(record, source=SRC) == meta
    end = SessionEnd(interrupted=tool, frames=seed % 10**6, duration_recorded=duration or 0.0, detections=3)
    assert SessionEnd.decode(end.encode(), source=SRC) == end


@pytest.mark.parametrize(("field", "value", "why"), [
    ("mjcf_sha256", "abc", "it must be 64 lowercase hex digits"),
    ("mjcf_sha256", "../../etc/passwd" + "0" * 48, "it must be 64 lowercase hex digits"),
    ("mjcf_sha256", "0" * 64 + "\n", "it must be 64 lowercase hex digits"),  # `$` would let a newline pass
    ("kind", "babble\n", "it must be 1 to 32 lowercase letters"),
    ("fps", "0", "it must be a positive finite number"),
    ("fps", "nan", "it must be a positive finite number"),
    ("fps", "-25", "it must be a positive finite number"),
    ("timestep", "inf", "it must be a positive finite number"),
    ("timestep", "fast", "not a number"),
    ("seed", "-1", "it must be a non-negative integer"),
    ("seed", str(2**63), f"it must be an integer from 0 to {2**63 - 1}"),  # the recorder's own bound
    ("kind", "babble-x", "it must be 1 to 32 lowercase letters"),
    ("arm", "middle", "choose one of left, right (or empty)"),
    ("tool", "yes", "it must be true or false"),
    ("markers", '["ok", "../bad"]', "it must be a list of names (letters, digits, _ . -)"),
    ("effector", "tool_tip", "it must be one of the markers (hand_left, hand_right)"),
    ("params", "[1, 2]", "it must be a JSON object"),
    ("robots", '{"nao": ["HeadYaw"]}', "the robots' joints must be exactly the session's joints, each once"),
])
def test_every_field_from_a_file_is_validated(field, value, why):
    record = _meta().encode() | {field: value}
    with pytest.raises(InputFileError) as exc:
        SessionMeta.decode(record, source=SRC)
    assert str(exc.value) == f"{SRC}: session metadata field {field!r} = {value!r} is invalid: {why}"


def test_format_1_files_without_robots_are_read():
    record = _meta().encode()
    del record["robots"]
    record["format"] = "sensorimotor-log/1"
    assert SessionMeta.decode(record, source=SRC).robots == {"nao": S.NAO_JOINTS}
    record["format"] = "sensorimotor-log/2"
    with pytest.raises(InputFileError, match="lacks the field 'robots'"):
        SessionMeta.decode(record, source=SRC)


def _one_line(res) -> str:
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    return lines[0]


def test_a_newer_log_format_is_refused_by_inspect_convert_and_replay(tmp_path):
    path = tmp_path / "new.mcap"
    write_log(path, n=10, extra_metadata={"format": "sensorimotor-log/3"})
    expected = (f"{path}: log format 'sensorimotor-log/3' is newer than this version of sensorimotor reads "
                f"('{S.LOG_FORMAT}'); upgrade sensorimotor to read it")
    runner = CliRunner()
    for args in (["inspect", str(path)], ["replay", str(path), "-o", str(tmp_path / "r.rrd")]):
        res = runner.invoke(app, args)
        assert res.exit_code == 1, (args, res.output)
        assert _one_line(res) == f"error: {expected}", args
    # convert: one line per failed file, then its count
    res = runner.invoke(app, ["convert", str(path), "-o", str(tmp_path / "ds"), "-q"])
    assert res.exit_code == 1 and res.stderr.splitlines()[0] == f"error: {expected}"
    assert not (tmp_path / "ds").exists() and not (tmp_path / "r.rrd").exists()


def test_no_second_mcap_reader_in_the_source_tree():
    """Every session file is read through recorder/log_reader.py; nothing else opens an MCAP reader."""
    pattern = re.compile(r"\b(make_reader|StreamReader|NonSeekingReader|SeekingReader|McapReader)\b|mcap\.reader")
    offenders = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if path == ROOT / "recorder" / "log_reader.py":
                continue
            for i, line in enumerate(path.read_text().splitlines(), 1):
                if pattern.search(line):
                    offenders.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert offenders == []


# -- bounded inflation ------------------------------------------------------------------------------
def _zstd_rle_bomb(total: int) -> bytes:
    """A zstd frame of `total` zero bytes made of 128 KiB RLE blocks (4 bytes each): tiny, inflating hugely."""
    block = 128 << 10
    assert total % block == 0
    frame = bytearray(b"\x28\xb5\x2f\xfd")  # magic
    frame += bytes([0x00, 0x38])  # no content size, no single segment; window descriptor: 128 KiB
    n = total // block
    for i in range(n):
        last = 1 if i == n - 1 else 0
        frame += ((block << 3) | (1 << 1) | last).to_bytes(3, "little") + b"\x00"
    return bytes(frame)


def _chunk_record(payload: bytes, declared: int) -> bytes:
    comp = b"zstd"
    body = struct.pack("<QQQI", 0, 0, declared, 0) + struct.pack("<I", len(comp)) + comp
    body += struct.pack("<Q", len(payload)) + payload
    return struct.pack("<BQ", 0x06, len(body)) + body


def _with_chunk(tmp_path: Path, name: str, chunk: bytes) -> Path:
    """A finished session log with `chunk` inserted right after its first flushed chunk of frames."""
    good = tmp_path / "good.mcap"
    write_log(good, n=30, flush_every=10)
    data = good.read_bytes()
    at = _first_chunk_end(data)
    new = bytearray(data[:at] + chunk + data[at:])
    # the footer's summary offsets move by the inserted length (its CRC is then left out: 0)
    foot = len(new) - 8 - 29
    op, length, summary, offsets, _ = struct.unpack_from("<BQQQI", new, foot)
    struct.pack_into("<BQQQI", new, foot, op, length, summary + len(chunk), offsets + len(chunk), 0)
    out = tmp_path / name
    out.write_bytes(bytes(new))
    return out


def _first_chunk_end(data: bytes) -> int:
    pos = len(S.MCAP_MAGIC)
    while True:
        op, length = struct.unpack_from("<BQ", data, pos)
        pos += 9 + length
        if op == 0x06:
            # skip the chunk's message indexes too, so the inserted chunk stands between two chunks
            while data[pos] == 0x07:
                pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
            return pos


def test_a_131_kb_chunk_declaring_4_gib_is_refused_before_inflating(tmp_path):
    bomb = _zstd_rle_bomb(4 << 30)
    assert 130_000 < len(bomb) < 132_000
    path = _with_chunk(tmp_path, "bomb.mcap", _chunk_record(bomb, declared=4 << 30))
    res = CliRunner().invoke(app, ["convert", str(path), "-o", str(tmp_path / "ds"), "-q"])
    assert res.exit_code == 1
    line = res.stderr.splitlines()[0]
    assert re.fullmatch(rf"error: {re.escape(str(path))}: chunk at offset \d+ declares 4294967296 bytes "
                        rf"uncompressed, over the limit of {LIMITS.chunk_bytes} bytes", line), line
    report = inspect_file(path)
    assert not report.complete and "declares 4294967296 bytes uncompressed" in report.problem
    assert report.frames == 10  # the chunk before it is read


def test_a_chunk_inflating_past_its_declared_size_is_refused_after_that_size(tmp_path):
    path = _with_chunk(tmp_path, "liar.mcap", _chunk_record(_zstd_rle_bomb(4 << 30), declared=1000))
    with pytest.raises(InputFileError, match=r"inflates to more than 1000 bytes, it declares 1000"):
        open_session(path).read_all()


def test_a_record_longer_than_the_limit_is_refused(tmp_path):
    path = _with_chunk(tmp_path, "long.mcap", struct.pack("<BQ", 0x09, 1 << 40))
    with pytest.raises(InputFileError, match=rf"declares {1 << 40} bytes, over the limit of {LIMITS.record_bytes}"):
        open_session(path).read_all()


def test_a_crc_mismatch_is_damage_and_recover_keeps_what_is_before(tmp_path):
    payload = b"\x00" * 100
    body = struct.pack("<QQQI", 0, 0, len(payload), zlib.crc32(payload) ^ 1) + struct.pack("<I", 0)
    body += struct.pack("<Q", len(payload)) + payload
    path = _with_chunk(tmp_path, "crc.mcap", struct.pack("<BQ", 0x06, len(body)) + body)
    with pytest.raises(InputFileError, match="CRC mismatch"):
        open_session(path).read_all()
    reader = SessionReader(path, recover=True).read_all()
    assert reader.damage_kind == "crc" and reader.counts[S.TOPIC_JOINT_STATES] == 10


# -- inspect ----------------------------------------------------------------------------------------
def test_inspect_reports_a_file_without_the_session_topics_as_incomplete(tmp_path):
    path = tmp_path / "notf.mcap"
    write_log(path, n=10, tf=False)
    report = inspect_file(path)
    assert not report.complete
    assert report.problem == "not a sensorimotor session log (missing topic(s) /tf)"
    res = CliRunner().invoke(app, ["inspect", str(path)])
    assert res.exit_code == 0 and "complete" not in res.output.split("\n")[0].replace("incomplete", "")
    assert "missing topic(s) /tf" in res.output


def test_inspect_of_a_complete_file(tmp_path):
    path = tmp_path / "ok.mcap"
    write_log(path, n=10)
    report = inspect_file(path)
    assert report.complete and report.problem is None and report.frames == 10
    assert report.session["robots"] == {"nao": list(S.NAO_JOINTS)} and report.session["fps"] == 25.0


# -- segments ---------------------------------------------------------------------------------------
class _Ev:
    def __init__(self, frame, event, action="a", target="", episode=0):
        self.frame, self.event, self.action, self.target, self.episode = frame, event, action, target, episode


def test_segments_are_rebuilt_one_way():
    t = SegmentTracker()
    assert t.label == (None, None, None, None)
    t.event(_Ev(2, "start", "reach", "obj", 1))
    assert t.label == (0, "reach", "obj", 1)
    t.event(_Ev(5, "end", "reach", "obj", 1))
    t.event(_Ev(6, "start", "push"))
    t.event(_Ev(8, "start", "pull"))  # closes "push" at 8
    segs = t.finish(10)
    assert [(s.index, s.start, s.end, s.action) for s in segs] == [(0, 2, 5, "reach"), (1, 6, 8, "push"),
                                                                    (2, 8, 10, "pull")]


def test_encode_of_a_babbling_record_keeps_the_format_1_keys():
    """The keys and value spellings of the `session` record are those every earlier file has."""
    record = _meta().encode()
    assert set(S.SESSION_KEYS) == set(record)
    assert record["fps"] == "25" and record["timestep"] == "0.002" and record["tool"] == "false"
    assert json.loads(record["robots"]) == {"nao": list(S.NAO_JOINTS)}
    assert SessionMeta.decode(replace(_meta(), fps=12.5).encode(), source=SRC).fps == 12.5
