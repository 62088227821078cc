"""Ids, hashes and metadata taken from files are checked before they become paths or reach the terminal
(issue 9, DESIGN §11). Each case: crafted files in the test, nothing outside the named paths changes, one
line."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from logfactory import MJCF, write_log
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.datasets import ConvertConfig, convert, open_dataset, validate_dataset
from sensorimotor.datasets import format as fmt
from sensorimotor.errors import DatasetError


@pytest.fixture()
def ds(tmp_path: Path) -> Path:
    write_log(tmp_path / "a.mcap", n=20, seed=1)
    write_log(tmp_path / "b.mcap", n=20, seed=2, arm="right")
    convert(ConvertConfig((tmp_path / "a.mcap", tmp_path / "b.mcap"), tmp_path / "ds"))
    return tmp_path / "ds"


def _set_column(root: Path, name: str, row: int, value: object) -> None:
    t = pq.read_table(root / fmt.SESSIONS_FILE)
    values = t.column(name).to_pylist()
    values[row] = value
    t = t.set_column(t.schema.get_field_index(name), t.schema.field(name), pa.array(values, t.schema.field(name).type))
    pq.write_table(t, root / fmt.SESSIONS_FILE)


@pytest.mark.parametrize("sha", ["../../name", "../" * 8 + "tmp/x", "AB" * 32, "ab" * 31, "ab" * 32 + "/x"])
def test_mjcf_hash_from_the_log_never_becomes_a_path(sha: str, tmp_path: Path, outside, one_line) -> None:
    """`mjcf_sha256` of the session record would name the attachment's file under models/."""
    bad = tmp_path / "bad.mcap"
    write_log(bad, n=20, seed=3, extra_metadata={"mjcf_sha256": sha})
    guard = outside(bad, tmp_path / "ds")
    res = CliRunner().invoke(app, ["convert", str(bad), "-o", str(tmp_path / "ds"), "-q"])
    assert res.exit_code == 1 and "Traceback" not in res.output
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert any("mjcf_sha256" in ln and "64 lowercase hex digits" in ln for ln in errors), res.stderr
    assert not (tmp_path / "ds").exists()  # nothing committed into the new dataset
    guard.assert_unchanged()


def test_model_file_is_named_by_its_content(tmp_path: Path) -> None:
    """A log claiming another model's hash cannot plant its MJCF under that name."""
    write_log(tmp_path / "a.mcap", n=20, seed=1, extra_metadata={"mjcf_sha256": "0" * 64})
    convert(ConvertConfig((tmp_path / "a.mcap",), tmp_path / "ds"))
    real = hashlib.sha256(MJCF).hexdigest()
    assert sorted(p.name for p in (tmp_path / "ds" / fmt.MODELS_DIR).iterdir()) == [f"{real}.xml"]
    assert open_dataset(tmp_path / "ds").sessions.column("mjcf_sha256").to_pylist() == [real]
    assert validate_dataset(tmp_path / "ds") == []


BAD_IDS = ["x/../../../victim", "../victim", "babble-3f2a9c01b7e4/../../victim", "", "Babble-3f2a9c01b7e4",
           "babble-3f2a9c01b7e4\n", "[red]babble[/]-3f2a9c01b7e4"]


@pytest.mark.parametrize("bad", BAD_IDS)
def test_session_ids_from_sessions_parquet_are_checked_everywhere(bad: str, ds: Path, tmp_path: Path, outside,
                                                                 one_line) -> None:
    """An id like `x/../../../victim` made `dataset remove` delete a folder outside the dataset."""
    sid = open_dataset(ds).session_ids[0]
    (ds / "frames" / f"session={sid}").rename(ds / "frames" / "moved")
    _set_column(ds, "session", 0, bad)
    (tmp_path / "other").mkdir()
    guard = outside(ds, tmp_path / "out", tmp_path / "lr", tmp_path / "r.rrd", tmp_path / "m")
    runner = CliRunner()
    for args in (["dataset", "info", str(ds)], ["dataset", "remove", str(ds), bad or "x"],
                 ["dataset", "merge", str(ds), str(ds), "-o", str(tmp_path / "out")],
                 ["dataset", "export-lerobot", str(ds), "-o", str(tmp_path / "lr")],
                 ["replay", str(ds), "-o", str(tmp_path / "r.rrd")],
                 ["train", "--dataset", str(ds), "--state", "hand_xyz", "--motor", "arm_joints", "--split", "time",
                  "-o", str(tmp_path / "m"), "-q"]):
        line = one_line(runner.invoke(app, args), 1, "is not <kind>-<12 hex digits>", "row 0")
        assert "\n" not in line and "\x1b" not in line
    with pytest.raises(DatasetError, match="session id"):
        open_dataset(ds).sessions
    problems = validate_dataset(ds)
    assert any("row 0: session id" in p for p in problems)
    guard.assert_unchanged()


def test_model_hash_from_sessions_parquet_is_checked(ds: Path, tmp_path: Path, outside, one_line) -> None:
    """Removing the last session of a model deletes models/<mjcf_sha256>.xml: the hash must be a hash."""
    (tmp_path / "victim" / "notes.xml").write_text("<keep/>")
    d = open_dataset(ds)
    sid = d.session_ids[0]
    _set_column(ds, "mjcf_sha256", 0, "../../victim/notes")
    _set_column(ds, "mjcf_sha256", 1, "../../victim/notes")
    guard = outside(ds)
    one_line(CliRunner().invoke(app, ["dataset", "remove", str(ds), sid]), 1, "mjcf_sha256", "64 hex digits")
    one_line(CliRunner().invoke(app, ["replay", str(ds), "-o", str(tmp_path / "r.rrd")]), 1, "mjcf_sha256")
    assert any("mjcf_sha256" in p for p in validate_dataset(ds))
    guard.assert_unchanged()


def test_partition_link_outside_is_refused(ds: Path, tmp_path: Path, outside, one_line) -> None:
    """A partition folder that is a link to elsewhere is neither read nor followed by remove."""
    d = open_dataset(ds)
    sid = d.session_ids[0]
    part = ds / "markers" / f"session={sid}"
    (tmp_path / "victim" / "part-0.parquet").write_bytes((part / fmt.PART_FILE).read_bytes())
    for p in part.iterdir():
        p.unlink()
    part.rmdir()
    part.symlink_to(tmp_path / "victim")
    guard = outside(ds, tmp_path / "lr")
    problems = validate_dataset(ds)
    assert any(f"markers/session={sid}" in p and "symbolic link leading outside the dataset" in p for p in problems)
    with pytest.raises(DatasetError, match="outside"):
        open_dataset(ds).markers(sid)
    runner = CliRunner()
    one_line(runner.invoke(app, ["dataset", "remove", str(ds), sid]), 1, "outside")
    guard.assert_unchanged()


HOSTILE = "[bold red]owned[/] \x1b[2J\x1b]0;title\x07\r\u202eevil"


def test_markup_and_control_bytes_from_metadata_print_as_text(tmp_path: Path) -> None:
    """Labels in the `session` record must match a strict pattern (the log contract refuses the file); the
    one-line refusal quotes the hostile value as inert text: markup escaped, control bytes shown as escapes."""
    log = tmp_path / "a.mcap"
    write_log(log, n=20, seed=1, behaviour=HOSTILE, arm=HOSTILE, extra_metadata={"robot": HOSTILE})
    runner = CliRunner()
    for args in (["inspect", str(log)], ["convert", str(log), "-o", str(tmp_path / "ds")]):
        res = runner.invoke(app, args)
        assert res.exit_code == 1 and "Traceback" not in res.output, res.output
        assert "\x1b" not in res.output and "\r" not in res.output and "\u202e" not in res.output
        assert "[bold red]owned[/] \\x1b[2J\\x1b]0;title\\x07\\r\\u202eevil" in res.stderr, res.stderr
    assert not (tmp_path / "ds").exists()


def test_markup_in_an_error_message_prints_as_text(tmp_path: Path, one_line) -> None:
    line = one_line(CliRunner().invoke(app, ["dataset", "info", str(tmp_path / "[red]x\x1b[2J")]), 1)
    assert "[red]x\\x1b[2J" in line


def test_session_ids_stay_checked_in_partition_paths() -> None:
    with pytest.raises(DatasetError, match="cannot be a folder name"):
        fmt.partition_dir(Path("/ds"), "frames", "../x")
    with pytest.raises(DatasetError, match="cannot be a file name"):
        fmt.model_file(Path("/ds"), "../x")
    assert fmt.partition_dir(Path("/ds"), "frames", "babble-3f2a9c01b7e4").name == "session=babble-3f2a9c01b7e4"
    assert not any(fmt.is_session_id(b) for b in BAD_IDS)


def test_markup_and_control_bytes_from_a_dataset_print_as_text(ds: Path) -> None:
    """A dataset made by someone else may hold any text in its sessions table: `dataset info` shows it as text."""
    _set_column(ds, "behaviour", 0, HOSTILE)
    _set_column(ds, "source_file", 1, HOSTILE)
    runner = CliRunner()
    res = runner.invoke(app, ["dataset", "info", str(ds)])
    assert res.exit_code == 0, res.output
    assert "\x1b" not in res.output and "\r" not in res.output and "\u202e" not in res.output
    assert res.stdout.count("[bold red]owned[/] \\x1b[2J\\x1b]0;title\\x07\\x0d\\u202eevil") == 2
    info = json.loads(runner.invoke(app, ["dataset", "info", str(ds), "--json"]).stdout)
    assert HOSTILE in [s["behaviour"] for s in info["sessions"]]  # the data itself is kept as it was


def test_a_linked_models_folder_is_never_read(ds: Path, tmp_path: Path, outside, one_line) -> None:
    """Replay reads each session's MJCF from models/: a models folder linking elsewhere is refused."""
    models = ds / fmt.MODELS_DIR
    for p in models.iterdir():
        (tmp_path / "victim" / p.name).write_bytes(p.read_bytes())
        p.unlink()
    models.rmdir()
    models.symlink_to(tmp_path / "victim")
    guard = outside(ds, tmp_path / "r.rrd")
    one_line(CliRunner().invoke(app, ["replay", str(ds), "-o", str(tmp_path / "r.rrd")]), 1, "model file",
             "leads outside")
    assert any("models/" in p and "leads outside the dataset" in p for p in validate_dataset(ds))
    guard.assert_unchanged()
