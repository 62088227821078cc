"""`record babble` and `inspect` as a user runs them: exit codes, one-line messages, signals."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app

runner = CliRunner()
SCRIPT = str(Path(sys.executable).parent / "sensorimotor")


def run(*args: str):
    return runner.invoke(app, list(args))


def one_line_error(result) -> str:
    lines = [ln for ln in result.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, result.output
    assert "Traceback" not in result.output
    return lines[0]


@pytest.mark.parametrize(("args", "needle"), [
    (["--strategy", "zz"], "unknown strategy 'zz': choose one of pr, rw, irw"),
    (["--arm", "middle"], "unknown arm 'middle': choose one of left, right"),
    (["--duration", "-5"], "invalid duration '-5'"),
    (["--duration", "ten"], "invalid duration 'ten'"),
    (["--duration", "0s"], "it must be greater than 0"),
])
def test_bad_input_is_one_line_with_the_choices(tmp_path, args, needle):
    result = run("record", "babble", "-o", str(tmp_path / "x.mcap"), *args)
    assert result.exit_code == 2
    assert needle in one_line_error(result)
    assert not (tmp_path / "x.mcap").exists()


def test_existing_output_needs_force(tmp_path):
    out = tmp_path / "x.mcap"
    out.write_bytes(b"keep")
    result = run("record", "babble", "--duration", "1", "-o", str(out))
    assert result.exit_code == 2 and "pass --force" in one_line_error(result)
    assert out.read_bytes() == b"keep"
    # --force replaces only a session log: "keep" is not one (issue 9).
    result = run("record", "babble", "--duration", "1", "-o", str(out), "--force", "-q")
    assert result.exit_code == 2 and "it is not a session log (MCAP file)" in one_line_error(result)
    assert out.read_bytes() == b"keep"
    out.write_bytes(b"\x89MCAP0\r\n an older, unfinished log")
    result = run("record", "babble", "--duration", "1", "-o", str(out), "--force", "-q")
    assert result.exit_code == 0 and "25 frames" in result.output


def test_unwritable_output(tmp_path):
    result = run("record", "babble", "--duration", "1", "-o", str(tmp_path / "no" / "such" / "x.mcap"))
    assert result.exit_code == 2 and "does not exist" in one_line_error(result)
    result = run("record", "babble", "--duration", "1", "-o", str(tmp_path))
    assert result.exit_code == 2 and "it is a folder" in one_line_error(result)


def test_every_command_has_help_with_examples():
    assert run("--version").output.startswith("sensorimotor ")
    for cmd in (["record", "babble"], ["inspect"]):
        result = run(*cmd, "--help")
        assert result.exit_code == 0 and "Examples" in result.output, cmd


def test_record_summary_and_inspect_json(tmp_path):
    out = tmp_path / "a.mcap"
    result = run("record", "babble", "--arm", "right", "--strategy", "irw", "--duration", "2s", "--seed", "5",
                 "-o", str(out), "-q")
    assert result.exit_code == 0, result.output
    assert "50 frames" in result.output and "detections/s" in result.output
    report = json.loads(run("inspect", str(out), "--json").output)
    assert report["complete"] and report["frames"] == 50 and report["duration_s"] == pytest.approx(2.0)
    assert report["session"]["arm"] == "right" and report["session"]["behaviour"] == "irw"
    topics = {t["topic"]: t for t in report["topics"]}
    assert topics["/tf"]["count"] == 50 and topics["/tf"]["schema"] == "foxglove.FrameTransforms"


@pytest.mark.parametrize(("content", "needle"), [(b"", "empty"), (b"hello world, not mcap", "not an MCAP")])
def test_inspect_rejects_non_mcap(tmp_path, content, needle):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    result = run("inspect", str(bad))
    assert result.exit_code == 1 and needle in one_line_error(result)


def _start(out: Path) -> subprocess.Popen:
    proc = subprocess.Popen([SCRIPT, "record", "babble", "--duration", "1h", "-q", "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "CI": "true"})
    deadline = time.monotonic() + 60
    while not (out.exists() and out.stat().st_size > 20_000):  # past start-up and a few flushes
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    time.sleep(1.0)
    return proc


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sigint_or_sigterm_finishes_the_file_with_interrupted_true(tmp_path, sig):
    out = tmp_path / "int.mcap"
    proc = _start(out)
    proc.send_signal(sig)
    stdout, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert b"(interrupted)" in stdout
    report = json.loads(run("inspect", str(out), "--json").output)
    assert report["complete"] and report["session_end"]["interrupted"] is True
    assert report["session_end"]["frames"] == report["frames"] > 25


def test_sigkill_loses_at_most_the_last_simulated_second(tmp_path):
    out = tmp_path / "killed.mcap"
    proc = _start(out)
    proc.kill()
    proc.wait(timeout=30)
    result = run("inspect", str(out), "--json")
    assert result.exit_code == 0
    report = json.loads(result.output)
    assert not report["complete"] and "unfinished" in report["problem"]
    topics = {t["topic"]: t["count"] for t in report["topics"]}
    frames = report["frames"]
    # Every flushed second is readable in full: all per-frame topics agree, on a whole number of seconds.
    assert frames > 25 and frames % 25 == 0
    assert {topics[t] for t in ("/tf", "/robot/joint_states", "/robot/joint_command", "/vision/markers",
                                "/vision/markers/poses")} == {frames}
    assert report["session"]["kind"] == "babble"
    text = run("inspect", str(out)).output
    assert "unfinished" in text and f"{frames} frames" in text


def test_inspect_reports_a_corrupted_chunk_and_what_is_readable(record, tmp_path):
    data = bytearray(record().read_bytes())
    middle = len(data) // 2
    data[middle:middle + 16] = bytes(16)  # zero 16 bytes inside a compressed chunk
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(bytes(data))
    result = run("inspect", str(bad), "--json")
    assert result.exit_code == 0
    report = json.loads(result.output)
    assert not report["complete"] and report["problem"].startswith("damaged")
    assert 0 < report["frames"] < 100  # the chunks before the damage are still readable
    assert "damaged" in run("inspect", str(bad)).output
