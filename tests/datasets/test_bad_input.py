"""Damaged and foreign input: one line naming the file and the reason, dataset unchanged; --recover."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from foxglove_schemas_protobuf.Log_pb2 import Log
from logfactory import write_log
from mcap_protobuf.writer import Writer
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.datasets import ConvertConfig, convert, open_dataset, validate_dataset
from sensorimotor.datasets import format as fmt
from sensorimotor.errors import InputFileError


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != fmt.LOCK_FILE}


def _corrupt_chunk(src: Path, dst: Path) -> None:
    data = bytearray(src.read_bytes())
    start = len(data) // 3
    data[start:start + 16] = bytes(b ^ 0xFF for b in data[start:start + 16])
    dst.write_bytes(bytes(data))


@pytest.fixture()
def base(tmp_path: Path) -> Path:
    """A dataset with one good session."""
    write_log(tmp_path / "good.mcap", n=30, seed=9)
    convert(ConvertConfig((tmp_path / "good.mcap",), tmp_path / "ds"))
    return tmp_path / "ds"


def _bad_files(tmp_path: Path) -> dict[str, Path]:
    files = {}
    files["empty"] = tmp_path / "empty.mcap"
    files["empty"].write_bytes(b"")
    files["not_mcap"] = tmp_path / "notes.mcap"
    files["not_mcap"].write_text("this is not an MCAP file\n" * 10)
    full = tmp_path / "full.mcap"
    write_log(full, n=100, seed=4, flush_every=10)
    files["truncated"] = tmp_path / "truncated.mcap"
    files["truncated"].write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    files["corrupt"] = tmp_path / "corrupt.mcap"
    _corrupt_chunk(full, files["corrupt"])
    files["foreign"] = tmp_path / "foreign.mcap"
    with open(files["foreign"], "wb") as f, Writer(f) as w:
        for i in range(5):
            w.write_message("/chatter", Log(message=f"hi {i}"), log_time=i, publish_time=i)
    files["killed"] = tmp_path / "killed.mcap"
    write_log(files["killed"], n=60, seed=5, finish=False, flush_every=25)
    return files


REASONS = {"empty": "empty file", "not_mcap": "not an MCAP file", "truncated": "truncated or unfinished",
           "corrupt": "CRC mismatch", "foreign": "not a sensorimotor session log",
           "killed": "truncated or unfinished"}


@pytest.mark.parametrize("case", list(REASONS))
def test_bad_file_one_line_and_dataset_unchanged(case: str, base: Path, tmp_path: Path) -> None:
    bad = _bad_files(tmp_path)[case]
    before = _snapshot(base)
    res = CliRunner().invoke(app, ["convert", str(bad), "-o", str(base), "-q"])
    assert res.exit_code == 1
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert any(str(bad) in ln and REASONS[case] in ln for ln in lines), res.stderr
    assert "Traceback" not in res.output
    assert _snapshot(base) == before


def test_killed_recording_recover(base: Path, tmp_path: Path) -> None:
    """A file written without finish and cut after its last flush: 50 of 60 frames can be salvaged."""
    bad = _bad_files(tmp_path)["killed"]
    report = convert(ConvertConfig((bad,), base, recover=True))
    assert [f.status for f in report.files] == ["added"]
    ds = open_dataset(base)
    row = ds.session_row(report.files[0].session)
    assert row["recovered"] is True and row["frames_salvaged"] == 50 == row["frames"]
    assert row["interrupted"] is None  # no session_end record
    assert ds.frames(row["session"]).column("frame").to_pylist() == list(range(50))
    assert validate_dataset(base) == []


def test_truncated_and_corrupt_recover(base: Path, tmp_path: Path) -> None:
    files = _bad_files(tmp_path)
    report = convert(ConvertConfig((files["truncated"], files["corrupt"]), base, recover=True))
    assert [f.status for f in report.files] == ["added", "added"]
    for f in report.files:
        row = open_dataset(base).session_row(f.session)
        assert row["recovered"] and 0 < row["frames_salvaged"] < 100
        # everything before the damage, in order
        assert open_dataset(base).frames(f.session).column("frame").to_pylist() == list(range(f.frames))
    assert validate_dataset(base) == []


def test_recover_cannot_fix_foreign_or_empty(base: Path, tmp_path: Path) -> None:
    files = _bad_files(tmp_path)
    report = convert(ConvertConfig((files["foreign"], files["empty"], files["not_mcap"]), base, recover=True))
    assert [f.status for f in report.files] == ["failed"] * 3


def test_other_files_still_convert(base: Path, tmp_path: Path) -> None:
    files = _bad_files(tmp_path)
    good = tmp_path / "good2.mcap"
    write_log(good, n=20, seed=11)
    res = CliRunner().invoke(app, ["convert", str(files["corrupt"]), str(good), "-o", str(base)])
    assert res.exit_code == 1
    assert "1 added, 0 skipped, 1 failed" in res.stdout
    assert len(open_dataset(base).session_ids) == 2


def test_fail_fast_commits_nothing(base: Path, tmp_path: Path) -> None:
    files = _bad_files(tmp_path)
    good = tmp_path / "good2.mcap"
    write_log(good, n=20, seed=11)
    before = _snapshot(base)
    with pytest.raises(InputFileError, match="empty file"):
        convert(ConvertConfig((files["empty"], good), base, fail_fast=True))
    assert _snapshot(base) == before


def test_failed_convert_into_new_dataset_leaves_nothing(tmp_path: Path) -> None:
    bad = _bad_files(tmp_path)["corrupt"]
    convert(ConvertConfig((bad,), tmp_path / "new"))
    assert not (tmp_path / "new").exists()


def test_damaged_dataset_fails_validation(base: Path, tmp_path: Path) -> None:
    root = tmp_path / "copy"
    shutil.copytree(base, root)
    sid = open_dataset(root).session_ids[0]
    shutil.rmtree(fmt.partition_dir(root, "markers", sid))
    (root / "frames" / "session=babble-000000000000").mkdir()
    problems = validate_dataset(root)
    assert any("no markers partition" in p for p in problems)
    assert any("not listed" in p for p in problems)
    res = CliRunner().invoke(app, ["dataset", "validate", str(root)])
    assert res.exit_code == 1


def test_real_recording_cut_short(recordings: dict[str, Path], tmp_path: Path) -> None:
    """A real recording cut at 60% (as if the recorder died): refused without --recover, salvaged with it."""
    data = recordings["left"].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    res = CliRunner().invoke(app, ["convert", str(cut), "-o", str(tmp_path / "ds"), "-q"])
    assert res.exit_code == 1 and "truncated or unfinished" in res.stderr and not (tmp_path / "ds").exists()
    res = CliRunner().invoke(app, ["convert", str(cut), "-o", str(tmp_path / "ds"), "--recover"])
    assert res.exit_code == 0 and "recovered" in res.stdout
    ds = open_dataset(tmp_path / "ds")
    row = ds.sessions.to_pylist()[0]
    assert row["recovered"] and 0 < row["frames_salvaged"] < 75
    assert ds.frames(row["session"]).column("frame").to_pylist() == list(range(row["frames"]))
    assert validate_dataset(tmp_path / "ds") == []
