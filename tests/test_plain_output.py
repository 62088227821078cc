"""Output to a log or a pipe (not a terminal): whole progress lines and tables as wide as their content."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

from sensorimotor.cli import app

SCRIPT = str(Path(sys.executable).parent / "sensorimotor")


def test_progress_is_one_whole_final_line_in_a_pipe(tmp_path):
    res = subprocess.run([SCRIPT, "record", "babble", "--duration", "2", "-o", str(tmp_path / "a.mcap")],
                         capture_output=True, text=True, env={"PATH": "", "COLUMNS": "", "MUJOCO_GL": "egl"})
    assert res.returncode == 0, res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    assert re.fullmatch(r"babble rw left: done, 50/50 in \d+\.\d s  2\.0 s sim \d+\.\dx real-time \d+ detections",
                        lines[0]), lines[0]
    assert "\x1b" not in res.stderr and "━" not in res.stderr and "…" not in res.stderr


def test_tables_are_as_wide_as_their_content(record, tmp_path):
    runner = CliRunner()
    name = "a-job-name-longer-than-any-eighty-column-terminal-would-show-in-one-cell-of-this-table"
    ds = tmp_path / "ds"
    assert runner.invoke(app, ["convert", str(record(seed=0)), str(record(seed=1)), "-o", str(ds), "-q"]).exit_code == 0
    res = runner.invoke(app, ["train", "--dataset", str(ds), "--state", "hand_xyz", "--motor", "arm_joints",
                              "--name", name, "-o", str(tmp_path / "m")], env={"COLUMNS": None})
    assert res.exit_code == 0, res.output
    rows = [line for line in res.stdout.splitlines() if line.startswith("│")]
    assert len(rows) == 1 and name in rows[0] and len(rows[0]) > 120  # one row, not folded at 80 columns
    header = [line for line in res.stdout.splitlines() if line.startswith("┃")]
    assert len(header) == 1 and len(header[0]) == len(rows[0])
