"""`validate` and every reader on hand-edited or damaged datasets: one line per problem, never a traceback,
nothing outside the dataset touched (issue 9)."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from logfactory import write_log
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.datasets import ConvertConfig, convert, open_dataset, validate_dataset
from sensorimotor.datasets import format as fmt
from sensorimotor.errors import DatasetError


@pytest.fixture()
def ds(tmp_path: Path) -> Path:
    write_log(tmp_path / "a.mcap", n=20, seed=1)
    convert(ConvertConfig((tmp_path / "a.mcap",), tmp_path / "ds"))
    return tmp_path / "ds"


def _edit_info(root: Path, edit) -> None:
    info = json.loads((root / fmt.INFO_FILE).read_text())
    edit(info)
    (root / fmt.INFO_FILE).write_text(json.dumps(info))


INFO_CASES = {
    "no-features": (lambda d: d.pop("features"), "dataset.json has no features"),
    "empty-features": (lambda d: d.update(features={}), "dataset.json has no features"),
    "features-list": (lambda d: d.update(features=[1, 2]), "dataset.json has no features"),
    "feature-no-shape": (lambda d: d["features"]["t"].pop("shape"), "feature 't' has no 'shape'"),
    "feature-shape-type": (lambda d: d["features"]["t"].update(shape="big"), "feature 't': shape must be a list"),
    "feature-not-object": (lambda d: d["features"].update(t=3), "feature 't' is int, expected an object"),
    "feature-names": (lambda d: d["features"]["joint_position"].update(names=5), "names must be a list of strings"),
    "counts-type": (lambda d: d.update(counts=[1, 2]), "counts must map names to integers >= 0"),
    "counts-value": (lambda d: d["counts"].update(frames="many"), "counts must map names to integers >= 0"),
    "counts-negative": (lambda d: d["counts"].update(frames=-5), "counts must map names to integers >= 0"),
    "fps-negative": (lambda d: d.update(fps=-1), "fps must be a positive number or null, got -1"),
    "fps-text": (lambda d: d.update(fps="25"), "fps must be a positive number or null"),
    "not-object": (None, "has no format version"),
}


@pytest.mark.parametrize("case", list(INFO_CASES))
def test_a_hand_edited_dataset_json_is_one_line(case: str, ds: Path, outside, one_line) -> None:
    edit, text = INFO_CASES[case]
    if edit is None:
        (ds / fmt.INFO_FILE).write_text("[1, 2]")
    else:
        _edit_info(ds, edit)
    guard = outside(ds)
    problems = validate_dataset(ds)
    assert len(problems) == 1 and text in problems[0], problems
    one_line(CliRunner().invoke(app, ["dataset", "info", str(ds)]), 1, text)
    with pytest.raises(DatasetError, match="dataset"):
        open_dataset(ds)
    guard.assert_unchanged()


def test_features_that_differ_from_the_format_are_reported(ds: Path) -> None:
    _edit_info(ds, lambda d: (d["features"].pop("joint_velocity"), d["features"]["t"].update(unit="s")))
    problems = validate_dataset(ds)
    assert any("features joint_velocity of the format are not declared" in p for p in problems)
    assert any("features t differ from the format's" in p for p in problems)


@pytest.mark.parametrize("table", ["frames", "markers", "sessions", "segments"])
def test_a_truncated_parquet_file_is_one_problem(table: str, ds: Path, outside) -> None:
    sid = open_dataset(ds).session_ids[0]
    path = (fmt.partition_dir(ds, table, sid) / fmt.PART_FILE if table in ("frames", "markers")
            else ds / f"{table}.parquet")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    guard = outside(ds)
    problems = validate_dataset(ds)
    assert any(str(path) in p and "cannot be read" in p for p in problems), problems
    res = CliRunner().invoke(app, ["dataset", "validate", str(ds)])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
    assert "problem: " in res.stderr and "cannot be read" in res.stderr
    guard.assert_unchanged()


def test_reading_a_truncated_table_is_one_line(ds: Path, one_line) -> None:
    path = ds / fmt.SESSIONS_FILE
    path.write_bytes(path.read_bytes()[:100])
    one_line(CliRunner().invoke(app, ["dataset", "info", str(ds)]), 1, "sessions.parquet", "cannot be read")


def _set(root: Path, column: str, value: object) -> None:
    t = pq.read_table(root / fmt.SESSIONS_FILE)
    i = t.schema.get_field_index(column)
    t = t.set_column(i, t.schema.field(i), pa.array([value] * t.num_rows, t.schema.field(i).type))
    pq.write_table(t, root / fmt.SESSIONS_FILE)


@pytest.mark.parametrize("column, value, text", [
    ("fps", -1.0, "fps -1.0 is not a positive frame rate"),
    ("fps", float("nan"), "fps nan is not a positive frame rate"),
    ("duration", -0.8, "duration -0.8 is not a non-negative number of seconds"),
    ("frames", -20, "frames -20 is negative"),
])
def test_hostile_session_numbers_are_not_valid(column: str, value: object, text: str, ds: Path) -> None:
    """fps = -1 gave a negative duration and `validate` said valid."""
    _set(ds, column, value)
    problems = validate_dataset(ds)
    assert any(text in p for p in problems), problems


def test_a_hostile_stats_json_is_one_problem(ds: Path) -> None:
    for content in ("[1, 2]", '{"joint_position": {"count": "x"}}', '{"joint_position": 5}'):
        (ds / fmt.STATS_FILE).write_text(content)
        problems = validate_dataset(ds)
        assert problems and all("\n" not in p for p in problems)
        assert any(str(ds / fmt.STATS_FILE) in p for p in problems), problems


def test_a_linked_table_is_reported(ds: Path, tmp_path: Path, outside) -> None:
    (tmp_path / "victim" / "segments.parquet").write_bytes((ds / fmt.SEGMENTS_FILE).read_bytes())
    (ds / fmt.SEGMENTS_FILE).unlink()
    (ds / fmt.SEGMENTS_FILE).symlink_to(tmp_path / "victim" / "segments.parquet")
    guard = outside(ds)
    problems = validate_dataset(ds)
    assert any("segments.parquet" in p and "symbolic link leading outside the dataset" in p for p in problems)
    guard.assert_unchanged()


def test_commands_reading_a_truncated_partition_say_so_in_one_line(ds: Path, tmp_path: Path, one_line) -> None:
    sid = open_dataset(ds).session_ids[0]
    path = fmt.partition_dir(ds, "frames", sid) / fmt.PART_FILE
    path.write_bytes(path.read_bytes()[:200])
    runner = CliRunner()
    for args in (["dataset", "export-lerobot", str(ds), "-o", str(tmp_path / "lr")],
                 ["train", "--dataset", str(ds), "--state", "hand_xyz", "--motor", "arm_joints", "--split", "time",
                  "-o", str(tmp_path / "m"), "-q"]):
        one_line(runner.invoke(app, args), 1, str(path), "cannot be read")


@pytest.mark.parametrize("fps", ["-1", "0", "nan", "inf", "1e400"])
def test_a_log_with_a_hostile_fps_is_refused_not_converted(fps: str, tmp_path: Path, outside) -> None:
    """fps = -1 in the session record gave a negative duration; now the file is refused in one line."""
    log = tmp_path / "bad.mcap"
    write_log(log, n=20, seed=1, extra_metadata={"fps": fps})
    guard = outside(log, tmp_path / "new")
    res = CliRunner().invoke(app, ["convert", str(log), "-o", str(tmp_path / "new"), "-q"])
    assert res.exit_code == 1 and "Traceback" not in res.output
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert any("'fps'" in ln and "positive finite number" in ln for ln in errors), res.stderr
    assert not (tmp_path / "new").exists()
    guard.assert_unchanged()
