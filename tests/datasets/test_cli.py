"""CLI: exit codes, one-line messages, help on every command, remove and merge."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from logfactory import write_log
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.datasets import open_dataset, validate_dataset
from sensorimotor.engine import LocalEngine, get_engine
from sensorimotor.errors import UsageError

runner = CliRunner()


@pytest.mark.parametrize("cmd", [["convert"], ["dataset"], ["dataset", "info"], ["dataset", "validate"],
                                 ["dataset", "export-lerobot"], ["dataset", "remove"], ["dataset", "merge"]])
def test_help(cmd: list[str]) -> None:
    res = runner.invoke(app, [*cmd, "--help"])
    assert res.exit_code == 0 and len(res.stdout) > 100


def test_convert_usage_errors(tmp_path: Path) -> None:
    res = runner.invoke(app, ["convert", str(tmp_path / "missing.mcap"), "-o", str(tmp_path / "ds")])
    assert res.exit_code == 2 and "missing.mcap" in res.stderr and "does not exist" in res.stderr
    write_log(tmp_path / "a.mcap", n=10)
    res = runner.invoke(app, ["convert", str(tmp_path / "a.mcap"), "-o", str(tmp_path / "ds"), "--engine", "spark"])
    assert res.exit_code == 2 and "valid engines are local, ray" in res.stderr
    assert not (tmp_path / "ds").exists()


def test_convert_reports_added_and_skipped(tmp_path: Path) -> None:
    write_log(tmp_path / "a.mcap", n=10)
    args = ["convert", str(tmp_path / "a.mcap"), "-o", str(tmp_path / "ds")]
    res = runner.invoke(app, args)
    assert res.exit_code == 0 and "1 added, 0 skipped, 0 failed" in res.stdout
    res = runner.invoke(app, args)
    assert res.exit_code == 0 and "skipped" in res.stdout and "same sha256" in res.stdout


def test_info_on_missing_and_validate(tmp_path: Path, dataset_path: Path) -> None:
    res = runner.invoke(app, ["dataset", "info", str(tmp_path / "nope")])
    assert res.exit_code == 1 and res.stderr.count("\n") == 1 and "does not exist" in res.stderr
    res = runner.invoke(app, ["dataset", "validate", str(dataset_path)])
    assert res.exit_code == 0 and "valid" in res.stdout
    res = runner.invoke(app, ["dataset", "info", str(dataset_path)])
    assert res.exit_code == 0 and "2 sessions, 150 frames" in res.stdout


def test_remove_and_merge(dataset_path: Path, tmp_path: Path) -> None:
    root = tmp_path / "ds"
    shutil.copytree(dataset_path, root)
    ids = open_dataset(root).session_ids
    res = runner.invoke(app, ["dataset", "remove", str(root), "babble-ffffffffffff"])
    assert res.exit_code == 2 and "unknown session" in res.stderr and ids[0] in res.stderr
    res = runner.invoke(app, ["dataset", "remove", str(root), ids[0]])
    assert res.exit_code == 0, res.output
    ds = open_dataset(root)
    assert ds.session_ids == ids[1:] and ds.info.counts["frames"] == 75
    assert not (root / "frames" / f"session={ids[0]}").exists()
    assert validate_dataset(root) == []
    # merge the shrunk copy back with the original: 2 sessions, the shared one once
    res = runner.invoke(app, ["dataset", "merge", str(root), str(dataset_path), "-o", str(tmp_path / "m")])
    assert res.exit_code == 0, res.output
    merged = open_dataset(tmp_path / "m")
    assert sorted(merged.session_ids) == sorted(ids) and merged.fingerprint == open_dataset(dataset_path).fingerprint
    assert validate_dataset(tmp_path / "m") == []
    res = runner.invoke(app, ["dataset", "merge", str(root), str(dataset_path), "-o", str(tmp_path / "m")])
    assert res.exit_code == 2 and "--force" in res.stderr


def test_merge_refuses_one_robot_name_with_other_joints(dataset_path: Path, tmp_path: Path) -> None:
    import json

    other = tmp_path / "other"
    shutil.copytree(dataset_path, other)
    info = json.loads((other / "dataset.json").read_text())
    info["robots"]["nao"]["joints"][0] = "NeckYaw"
    (other / "dataset.json").write_text(json.dumps(info))
    res = runner.invoke(app, ["dataset", "merge", str(dataset_path), str(other), "-o", str(tmp_path / "m")])
    assert res.exit_code == 1 and "robot 'nao' has joints NeckYaw, HeadPitch" in res.stderr
    assert not (tmp_path / "m").exists()


def _square(x: int) -> int:
    return x * x


def test_engines() -> None:
    assert list(LocalEngine(1).map(_square, range(5))) == [0, 1, 4, 9, 16]
    assert list(LocalEngine(2).map(_square, range(7))) == [x * x for x in range(7)]
    with pytest.raises(UsageError, match="valid engines are local, ray"):
        get_engine("dask", 2)


def test_convert_refuses_a_foreign_folder(tmp_path: Path) -> None:
    write_log(tmp_path / "a.mcap", n=10)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    res = runner.invoke(app, ["convert", str(tmp_path / "a.mcap"), "-o", str(tmp_path / "other")])
    assert res.exit_code == 1 and "is not a sensorimotor dataset" in res.stderr
    assert sorted(p.name for p in (tmp_path / "other").iterdir()) == ["notes.txt"]


def test_convert_fail_fast_says_the_error_once_and_commits_nothing(tmp_path: Path) -> None:
    write_log(tmp_path / "a.mcap", n=10)
    (tmp_path / "b.mcap").write_bytes((tmp_path / "a.mcap").read_bytes()[:3000])
    res = runner.invoke(app, ["convert", str(tmp_path / "a.mcap"), str(tmp_path / "b.mcap"), "-o",
                              str(tmp_path / "ds"), "--fail-fast", "--quiet"])
    assert res.exit_code == 1
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "b.mcap" in lines[0] and "truncated" in lines[0]
    assert not (tmp_path / "ds").exists()
