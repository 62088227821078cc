"""training never imports MuJoCo or Rerun (DESIGN §2)."""

import subprocess
import sys


def test_training_imports_neither_mujoco_nor_rerun():
    code = ("import sys, sensorimotor.training, sensorimotor.training.cli, sensorimotor.training.jobs; "
            "bad = [m for m in ('mujoco', 'rerun') if m in sys.modules]; print(bad); sys.exit(bool(bad))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
