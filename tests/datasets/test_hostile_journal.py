"""Hostile dataset journals, locks and staging folders (issue 9, DESIGN §11): data, never instructions.

Each case builds its crafted files in the test, runs the real command, and checks that nothing outside
the dataset changed and that the message is one line.
"""

from __future__ import annotations

import json
import os
import shutil
import threading
from pathlib import Path

import pytest
from logfactory import write_log
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.datasets import ConvertConfig, convert, open_dataset, validate_dataset
from sensorimotor.datasets import format as fmt
from sensorimotor.datasets import journal, store
from sensorimotor.errors import DatasetError


@pytest.fixture()
def ds(tmp_path: Path) -> Path:
    """A real one-session dataset at tmp_path/ds."""
    write_log(tmp_path / "a.mcap", n=20, seed=1)
    convert(ConvertConfig((tmp_path / "a.mcap",), tmp_path / "ds"))
    return tmp_path / "ds"


def _journal(root: Path, plan: object, raw: str | None = None) -> Path:
    txn = root / fmt.TXN_DIR
    (txn / "trash").mkdir(parents=True, exist_ok=True)
    (txn / "backup").mkdir(exist_ok=True)
    (txn / journal.JOURNAL).write_text(raw if raw is not None else json.dumps(plan))
    return txn


@pytest.mark.parametrize("plan", [
    {"added": ["../victim"], "removed": [], "created_tables": []},
    {"added": ["frames/../../victim"], "removed": [], "created_tables": []},
    {"added": ["/etc"], "removed": [], "created_tables": []},
    {"added": [], "removed": [["../planted", "trash/0"]], "created_tables": []},
    {"added": [], "removed": [["frames/session=babble-000000000000", "../../victim/notes.txt"]],
     "created_tables": []},
    {"added": [], "removed": [], "created_tables": ["../victim/notes.txt"]},
], ids=["added-parent", "added-dotdot", "added-absolute", "removed-plant", "removed-trash-escape",
        "created-table"])
def test_hostile_journal_entries_are_refused(ds: Path, plan: dict, outside, one_line) -> None:
    _journal(ds, plan)
    (ds / fmt.TXN_DIR / "trash" / "0").write_text("planted content")
    guard = outside(ds)
    res = CliRunner().invoke(app, ["dataset", "info", str(ds)])
    one_line(res, 1, "unreadable change journal", "nothing was rolled back")
    with pytest.raises(DatasetError, match="journal"):
        open_dataset(ds)
    guard.assert_unchanged()
    problems = validate_dataset(ds)
    assert len(problems) == 1 and "change journal" in problems[0]
    guard.assert_unchanged()


def test_corrupt_journal_is_one_line_on_every_command(ds: Path, tmp_path: Path, outside, one_line) -> None:
    _journal(ds, None, raw="{garbage")
    write_log(tmp_path / "b.mcap", n=20, seed=2)
    guard = outside(ds)
    runner = CliRunner()
    sid = "babble-" + "0" * 12
    for args in (["dataset", "info", str(ds)], ["dataset", "remove", str(ds), sid],
                 ["convert", str(tmp_path / "b.mcap"), "-o", str(ds), "-q"],
                 ["dataset", "export-lerobot", str(ds), "-o", str(tmp_path / "lr")],
                 ["replay", str(ds), "-o", str(tmp_path / "r.rrd")],
                 ["train", "--dataset", str(ds), "--state", "hand_xyz", "--motor", "arm_joints", "--split", "time",
                  "-o", str(tmp_path / "m"), "-q"]):
        line = one_line(runner.invoke(app, args), 1, "not JSON")
        assert str(ds) in line
    res = runner.invoke(app, ["dataset", "validate", str(ds)])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert "problem: " in res.stderr and "unreadable change journal" in res.stderr and "valid" not in res.stdout
    guard.assert_unchanged()


def test_validate_reports_a_pending_journal_not_its_symptoms(ds: Path) -> None:
    """An interrupted remove (a partition moved to the trash): validate says a change is pending."""
    sid = open_dataset(ds).session_ids[0]
    rel = f"frames/session={sid}"
    txn = _journal(ds, {"added": [], "removed": [[rel, "trash/0"]], "created_tables": []})
    (ds / rel).rename(txn / "trash" / "0")
    problems = validate_dataset(ds)
    assert len(problems) == 1 and "pending change" in problems[0] and "1 removed" in problems[0]
    open_dataset(ds)  # rolls it back
    assert validate_dataset(ds) == []


def test_journal_through_a_linked_trash_folder_is_refused(ds: Path, tmp_path: Path, outside) -> None:
    """`.txn/trash` links to the victim: rolling back would move the victim's file into the dataset."""
    sid = open_dataset(ds).session_ids[0]
    txn = ds / fmt.TXN_DIR
    txn.mkdir()
    (tmp_path / "victim" / "0").write_text("the victim's file")
    (txn / "trash").symlink_to(tmp_path / "victim")
    (txn / journal.JOURNAL).write_text(json.dumps({"added": [], "removed": [[f"markers/session={sid}", "trash/0"]],
                                                   "created_tables": []}))
    guard = outside(ds)
    with pytest.raises(DatasetError, match="outside"):
        open_dataset(ds)
    guard.assert_unchanged()


def test_linked_txn_folder_is_refused(ds: Path, tmp_path: Path, outside) -> None:
    (ds / fmt.TXN_DIR).symlink_to(tmp_path / "victim")
    guard = outside(ds)
    with pytest.raises(DatasetError, match="not a folder"):
        open_dataset(ds)
    guard.assert_unchanged()


def test_any_prefix_of_the_journal_removal_keeps_the_commit(ds: Path, tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """A writer killed while deleting `.txn/` after its commit, with `backup/` gone first (rmtree order is
    file-system dependent): the committed sessions must survive the next open."""
    write_log(tmp_path / "b.mcap", n=20, seed=2, arm="right")
    real_rmtree = shutil.rmtree

    def killed_rmtree(path, *args, **kwargs):
        path = Path(path)
        if path.name == fmt.TXN_DIR:  # delete backup/ first, then die
            real_rmtree(path / "backup")
            raise KeyboardInterrupt
        return real_rmtree(path, *args, **kwargs)

    monkeypatch.setattr(journal.shutil, "rmtree", killed_rmtree)
    with pytest.raises(KeyboardInterrupt):
        convert(ConvertConfig((tmp_path / "b.mcap",), ds))
    monkeypatch.undo()
    assert (ds / fmt.TXN_DIR / "trash").exists() and not (ds / fmt.TXN_DIR / "backup").exists()
    assert not (ds / fmt.TXN_DIR / journal.JOURNAL).exists()  # the journal went first
    d = open_dataset(ds)
    assert len(d.session_ids) == 2 and not (ds / fmt.TXN_DIR).exists()
    assert validate_dataset(ds) == []


def test_killed_converts_staging_is_cleaned_and_nothing_else(ds: Path, tmp_path: Path, outside) -> None:
    staging = ds / fmt.STAGING_DIR
    dead, dead_lock_only, live = "a" * 32, "b" * 32, "c" * 32
    (staging / dead / "0" / "frames").mkdir(parents=True)
    (staging / dead / "0" / "frames" / "part.parquet").write_bytes(b"x" * 100)
    (staging / f"{dead}.lock").write_text("")
    (staging / f"{dead_lock_only}.lock.tmp").write_text("")
    (staging / live).mkdir()
    (staging / "notes-of-someone").mkdir()
    (staging / ("d" * 32)).symlink_to(tmp_path / "victim")  # our pattern, but a link: never followed
    live_fd = os.open(staging / f"{live}.lock", os.O_RDWR | os.O_CREAT)
    import fcntl

    fcntl.flock(live_fd, fcntl.LOCK_EX)  # a running convert holds its lock
    write_log(tmp_path / "b.mcap", n=20, seed=2)
    guard = outside(ds)
    try:
        report = convert(ConvertConfig((tmp_path / "b.mcap",), ds))
        assert len(report.added) == 1
        names = sorted(p.name for p in staging.iterdir())
        assert names == sorted([live, f"{live}.lock", "notes-of-someone", "d" * 32])
    finally:
        os.close(live_fd)
    guard.assert_unchanged()
    assert store.clean_staging(ds) == [live]  # its lock is free now
    assert sorted(p.name for p in staging.iterdir()) == sorted(["notes-of-someone", "d" * 32])


def test_held_lock_says_who_holds_it_and_waits(ds: Path, tmp_path: Path) -> None:
    write_log(tmp_path / "b.mcap", n=20, seed=2)
    holding, release = threading.Event(), threading.Event()

    def holder() -> None:
        with store.locked(ds):
            holding.set()
            release.wait(60)

    t = threading.Thread(target=holder)
    t.start()
    holding.wait(60)
    notes: list[str] = []

    def on_wait(message: str) -> None:
        notes.append(message)
        release.set()

    try:
        report = convert(ConvertConfig((tmp_path / "b.mcap",), ds), on_wait=on_wait)
    finally:
        release.set()
        t.join()
    assert len(report.added) == 1
    assert len(notes) == 1 and notes[0].startswith(f"waiting for the lock on dataset {str(ds)!r}: held by pid "
                                                   f"{os.getpid()} on host ")


def test_lock_note_on_the_cli_is_one_sanitised_line(ds: Path, tmp_path: Path) -> None:
    """What a holder wrote into the lock file reaches the terminal as text, not markup or escapes."""
    write_log(tmp_path / "b.mcap", n=20, seed=2)
    import fcntl

    fd = os.open(ds / fmt.LOCK_FILE, os.O_RDWR | os.O_CREAT)
    os.write(fd, json.dumps({"pid": 4242, "host": "evil[red]\x1b]0;pwned\x07", "since": "x"}).encode())
    fcntl.flock(fd, fcntl.LOCK_EX)
    timer = threading.Timer(1.0, lambda: fcntl.flock(fd, fcntl.LOCK_UN))
    timer.start()
    try:
        res = CliRunner().invoke(app, ["convert", str(tmp_path / "b.mcap"), "-o", str(ds), "-q"])
    finally:
        timer.join()
        os.close(fd)
    assert res.exit_code == 0, res.output
    notes = [ln for ln in res.stderr.splitlines() if ln.startswith("note:")]
    assert len(notes) == 1 and "pid 4242 on host 'evil[red]\\x1b]0;pwned\\x07'" in notes[0]
    assert "\x1b" not in res.stderr


def test_linked_lock_file_is_refused(ds: Path, tmp_path: Path, outside, one_line) -> None:
    (ds / fmt.LOCK_FILE).unlink(missing_ok=True)
    (ds / fmt.LOCK_FILE).symlink_to(tmp_path / "victim" / "notes.txt")
    write_log(tmp_path / "b.mcap", n=20, seed=2)
    guard = outside(ds, tmp_path / "b.mcap")
    res = CliRunner().invoke(app, ["convert", str(tmp_path / "b.mcap"), "-o", str(ds), "-q"])
    one_line(res, 1, "is a symbolic link")
    guard.assert_unchanged()
