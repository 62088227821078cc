"""Imports follow the data flow recorder -> datasets -> training -> replay (DESIGN §2)."""

from __future__ import annotations

import subprocess
import sys

import pytest

CASES = {
    # the log contract and the whole dataset package work without MuJoCo or Rerun
    "sensorimotor.recorder.log.schemas": ("mujoco", "rerun", "sensorimotor.datasets", "sensorimotor.training"),
    # the one reader of session files, used by datasets and replay
    "sensorimotor.recorder.log.log_reader": ("mujoco", "rerun", "sensorimotor.datasets", "sensorimotor.training",
                                             "sensorimotor.replay"),
    # the whole log package (writer, inspect) comes before the world: no MuJoCo, no world modules
    "sensorimotor.recorder.log.log_writer": ("mujoco", "rerun", "sensorimotor.recorder.world", "sensorimotor.datasets"),
    "sensorimotor.recorder.log.inspect": ("mujoco", "rerun", "sensorimotor.recorder.world", "sensorimotor.datasets"),
    "sensorimotor.datasets": ("mujoco", "rerun", "sensorimotor.training", "sensorimotor.replay"),
    "sensorimotor.datasets.cli": ("mujoco", "rerun", "sensorimotor.training", "sensorimotor.replay"),
    "sensorimotor.recorder.loop.session": ("rerun", "sensorimotor.datasets", "sensorimotor.training"),
}


@pytest.mark.parametrize("module", sorted(CASES))
def test_module_does_not_import_what_comes_later(module):
    banned = CASES[module]
    code = (f"import sys, {module}; bad = [m for m in {banned!r} if m in sys.modules]; print(bad); "
            "sys.exit(bool(bad))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
