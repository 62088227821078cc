"""A Ctrl-C during an MLP fit stops `sensorimotor train` (exit 130, one line, no traceback), in this process and in
`--jobs 2` workers. scikit-learn's MLP catches the KeyboardInterrupt itself and returns a half-trained network, so
without the project's handling the command would go on and save it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

# The real CLI, with each MLP fit made endless (only a Ctrl-C ends it) and announcing itself by a file per process.
HOOK = """
import os, pathlib, sys
import sklearn.neural_network as nn
real, marks = nn.MLPRegressor.fit, sys.argv[1]
def fit(self, X, y):
    self.set_params(max_iter=10**7, n_iter_no_change=10**7, tol=0.0)
    pathlib.Path(marks, str(os.getpid())).write_text("fitting")
    return real(self, X, y)
nn.MLPRegressor.fit = fit
from sensorimotor.cli import main
sys.argv = ["sensorimotor", *sys.argv[2:]]
main()
"""


def interrupt_while_fitting(tmp_path: Path, args: list[str], fitting: int) -> tuple[int, str, float]:
    """Run the CLI with `args`, send SIGINT to its process group (as a terminal's Ctrl-C does) once `fitting`
    processes are inside an MLP fit; returns (exit code, stderr, seconds from the signal to the exit)."""
    marks = tmp_path / "marks"
    marks.mkdir()
    env = {**os.environ, "MUJOCO_GL": "egl", "COLUMNS": "200"}
    proc = subprocess.Popen([sys.executable, "-c", HOOK, str(marks), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(list(marks.iterdir())) < fitting:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the MLP fits did not start"
            time.sleep(0.05)
        time.sleep(0.3)  # well inside the Adam loop
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        return proc.returncode, err, time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.parametrize("jobs", [1, 2])
def test_ctrl_c_during_an_mlp_fit_stops_train(small_dataset, tmp_path, jobs):
    if jobs == 1:
        args = ["train", str(small_dataset), "--state", "hand_xyz", "--motor", "arm_targets", "--backend", "mlp",
                "-q", "-o", str(tmp_path / "pair")]
    else:  # two MLP jobs on two workers
        job = tmp_path / "jobs.toml"
        job.write_text(f'dataset = "{small_dataset}"\nstate = "hand_xyz"\nmotor = "arm_targets"\nbackend = "mlp"\n'
                       '[[job]]\nname = "a"\nseed = 1\n[[job]]\nname = "b"\nseed = 2\n[[job]]\nname = "c"\n'
                       'seed = 3\n')
        args = ["train", str(job), "--jobs", "2", "-q", "-o", str(tmp_path / "pairs")]
    code, err, seconds = interrupt_while_fitting(tmp_path, args, fitting=jobs)
    assert code == 130, err
    assert err.strip().splitlines() == ["interrupted"], err
    assert seconds < 10
    # nothing half-trained was saved
    assert not list(tmp_path.glob("pair*/**/pair.json"))
