"""`export-lerobot` opened by LeRobot's own reader (`LeRobotDataset`), in its own environment: `lerobot` cannot be
installed beside this project (it pins rerun-sdk < 0.27, opencv < 4.13, datasets < 5; we use 0.41, 5.0, 5.x), so
`make test-lerobot` builds `.venv-lerobot` and this test runs `scripts/lerobot_open.py` with its Python. Skipped,
with the reason, when that environment is absent (`make test` does not build it: see docs/lerobot.md)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
PYTHON = Path(os.environ.get("SENSORIMOTOR_LEROBOT_PYTHON", ROOT / ".venv-lerobot" / "bin" / "python"))

pytestmark = pytest.mark.skipif(not PYTHON.is_file(), reason=f"no LeRobot environment at {PYTHON}: "
                                "`make test-lerobot` builds it (torch + lerobot, several GB; docs/lerobot.md)")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A 4 s babbling session with images at 5 Hz, converted and exported."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from sensorimotor.datasets import ConvertConfig, convert, export_lerobot
    from sensorimotor.recorder.loop.frame_loop import record
    from sensorimotor.recorder.loop.session import BabbleConfig
    from sensorimotor.recorder.perception.camera import ImageConfig

    folder = tmp_path_factory.mktemp("lrr")
    log = folder / "cam.mcap"
    record(BabbleConfig(arm="left", strategy="rw", duration=4.0, seed=1), log, images=ImageConfig(5))
    convert(ConvertConfig((log,), folder / "ds"))
    export_lerobot(folder / "ds", folder / "lerobot", fps=25)
    return folder / "ds", folder / "lerobot"


def test_lerobot_dataset_reads_the_export(exported):
    from sensorimotor.datasets import open_dataset
    from sensorimotor.datasets.dataset import fsl_to_numpy
    from sensorimotor.recorder.perception.camera import decode_jpeg

    ds_path, out = exported
    rows = (0, 4, 5, 57, 99)
    res = subprocess.run([str(PYTHON), str(ROOT / "scripts" / "lerobot_open.py"), str(out), "--rows",
                          ",".join(map(str, rows))], capture_output=True, text=True, timeout=600,
                         env={**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"})
    assert res.returncode == 0, res.stderr[-3000:]
    got = json.loads(res.stdout.strip().splitlines()[-1])
    assert (got["len"], got["episodes"], got["fps"]) == (100, 1, 25)
    assert got["camera_keys"] == ["observation.images.camera"] == got["image_keys"]
    assert {"observation.state", "action", "observation.images.camera"} <= set(got["features"])
    # What LeRobot read against our own dataset: the joint positions (float32) of each frame, and the latest
    # image at or before it (JPEG decoded here; LeRobot's tensor is channels first, in [0, 1]).
    ds = open_dataset(ds_path)
    sid = ds.session_ids[0]
    q = fsl_to_numpy(ds.frames(sid, ["joint_position"]).column("joint_position"), 10)
    cam = ds.camera(sid).sort_by("frame")
    cam_frames = np.array(cam.column("frame").to_pylist())
    for i in rows:
        r = got["rows"][str(i)]
        assert (r["episode_index"], r["frame_index"]) == (0, i) and r["timestamp"] == pytest.approx(i / 25)
        np.testing.assert_allclose(r["state"], q[i].astype(np.float32), rtol=0, atol=0)
        img = r["observation.images.camera"]
        assert img["shape"] == [3, 240, 320] and img["dtype"] == "torch.float32" and img["max"] <= 1.0
        k = int(np.searchsorted(cam_frames, i, side="right")) - 1
        want = decode_jpeg(cam.column("data")[k].as_py()).astype(np.float64).mean() / 255
        assert img["mean"] == pytest.approx(want, abs=2e-3)  # JPEG decoders may differ by a grey level
