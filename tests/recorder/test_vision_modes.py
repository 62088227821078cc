"""`--vision` on every record command that records: a bad mode is one line naming the choices, and ArUco
vision runs in a session kind other than babbling (kinesthetic teaching), its estimates near ground truth."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app

os.environ.setdefault("MUJOCO_GL", "egl")
COMMANDS = (["babble"], ["teach"], ["trajectory"], ["demo"], ["explore"], ["attend"])


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: c[0])
def test_a_bad_vision_mode_is_one_line(tmp_path, command):
    out = tmp_path / "a.mcap"
    res = CliRunner().invoke(app, ["record", *command, "--vision", "nope", "-o", str(out)])
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
    assert res.exit_code != 0 and len(lines) == 1, res.output
    assert "unknown vision mode 'nope': choose one of geometric, aruco" in lines[0] and not out.exists()


def test_aruco_vision_in_a_teaching_session(tmp_path):
    from sensorimotor.recorder.behaviours.teaching import TeachConfig
    from sensorimotor.recorder.loop.frame_loop import record
    from sensorimotor.recorder.perception.vision import VisionConfig
    from sensorimotor.replay.sources import load_mcap

    path = tmp_path / "t.mcap"
    summary = record(TeachConfig(duration=1.0, seed=1, vision=VisionConfig(mode="aruco")), path)
    data = load_mcap(path)
    assert json.loads(data.meta["vision"])["mode"] == "aruco"
    k = data.markers.index(data.effector)
    det = data.detected[:, k]
    assert summary.detections == det.sum() >= 6  # of 25 frames
    err = np.linalg.norm(data.xyz[det, k] - data.xyz_true[det, k], axis=1)
    assert np.median(err) < 0.005 and err.max() < 0.03  # m; babbling's test states median < 5 mm too
