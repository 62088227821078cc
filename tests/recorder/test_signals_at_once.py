"""Ctrl-C and SIGTERM take effect at once (issue 16 item 8): during the planning of `record teach`/`explore`
(35.7 s and 16.1 s after the signal before) and during the CLI's own start-up (one line, exit 130)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SCRIPT = str(Path(sys.executable).parent / "sensorimotor")
ENV = {**os.environ, "MUJOCO_GL": "egl"}


def _signal_after(args: list[str], delay_s: float, sig: int = signal.SIGINT) -> tuple[int, float, str, str]:
    """Run the CLI, send `sig` after `delay_s`; returns (exit code, seconds from the signal to the exit, out, err)."""
    proc = subprocess.Popen([SCRIPT, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV)
    time.sleep(delay_s)
    assert proc.poll() is None, "the command ended before the signal"
    sent = time.monotonic()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    return proc.returncode, time.monotonic() - sent, out.decode(), err.decode()


@pytest.mark.parametrize(("kind", "sig"), [("teach", signal.SIGINT), ("explore", signal.SIGTERM)])
def test_a_signal_during_planning_ends_the_session_at_once(tmp_path, kind, sig):
    out = tmp_path / f"{kind}.mcap"
    # 5 minutes: planning alone takes tens of seconds; the signal comes well inside it (start-up is ~1-2 s).
    code, after_s, stdout, stderr = _signal_after(["record", kind, "--duration", "5m", "-o", str(out)], 6.0, sig)
    assert code == 130, stderr
    assert after_s < 10.0, f"{kind} took {after_s:.1f} s to stop"
    assert "Traceback" not in stderr and "(interrupted)" in stdout
    assert f"{kind} " in stderr and "interrupted" in stderr and "done" not in stderr  # the progress line says so
    from typer.testing import CliRunner

    from sensorimotor.cli import app

    report = json.loads(CliRunner().invoke(app, ["inspect", str(out), "--json"]).output)
    assert report["complete"] and report["session_end"]["interrupted"] is True


@pytest.mark.parametrize("delay_s", [0.3, 0.8])
def test_ctrl_c_during_start_up_is_one_line_and_exit_130(tmp_path, delay_s):
    out = tmp_path / "s.mcap"
    code, _, stdout, stderr = _signal_after(["record", "babble", "--duration", "5m", "-o", str(out)], delay_s)
    assert code == 130, stderr
    assert "Traceback" not in stderr and "Fatal Python error" not in stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) <= 1, stderr  # "interrupted", or the progress line of a file with no frames
    assert not lines or "interrupted" in lines[0]


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the swallowing is the point
def test_a_ctrl_c_swallowed_by_a_finaliser_still_stops_the_recording(monkeypatch):
    # Python ignores (prints) a KeyboardInterrupt raised inside __del__; CI once saw a 0.3 s Ctrl-C vanish so and
    # `record babble --duration 5m` ran to its end with exit 0.
    from sensorimotor import interrupts
    from sensorimotor.recorder.loop.stopping import StopFlag, stop_on_signals

    monkeypatch.setattr(interrupts, "_received", None)  # restored afterwards: later in-process recordings run on

    class Finaliser:
        def __del__(self) -> None:
            interrupts.remember(signal.SIGINT, None)

    Finaliser()
    assert interrupts.received() == signal.SIGINT
    flag = StopFlag()
    with stop_on_signals(flag):
        assert flag() and flag.signal == signal.SIGINT
    monkeypatch.setattr(interrupts, "_received", None)
    with stop_on_signals(StopFlag()) as fresh:
        assert not fresh()
