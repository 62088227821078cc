"""ArUco vision: the rendered plates are found by OpenCV's detector with the right ids, and the solvePnP estimates
lie within the stated error of ground truth on a recorded session (docs/perception.md)."""

from __future__ import annotations

import os

import numpy as np
import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.recorder.perception.aruco import pattern
from sensorimotor.recorder.loop.frame_loop import record
from sensorimotor.recorder.loop.session import BabbleConfig
from sensorimotor.recorder.perception.vision import VisionConfig

os.environ.setdefault("MUJOCO_GL", "egl")


def test_patterns_are_distinct_aruco_codes():
    cv2 = pytest.importorskip("cv2")
    a, b = pattern(0), pattern(1)
    assert a.shape == (6, 6) and a[0].all() and a[:, 0].all()  # the black border
    assert not np.array_equal(a, b)
    # an image of the pattern (white margin) decodes to its id
    img = np.full((8, 8), 255, np.uint8)
    img[1:7, 1:7] = np.where(pattern(7), 0, 255)
    img = cv2.resize(img, (160, 160), interpolation=cv2.INTER_NEAREST)
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    _, ids, _ = det.detectMarkers(img)
    assert ids is not None and ids.ravel().tolist() == [7]


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    from sensorimotor.replay.sources import load_mcap

    path = tmp_path_factory.mktemp("aruco") / "a.mcap"
    summary = record(BabbleConfig(arm="left", strategy="rw", duration=20.0, seed=1,
                                  vision=VisionConfig(mode="aruco")), path)
    return summary, load_mcap(path)


def test_estimates_within_the_stated_error(session):
    summary, d = session
    det = d.detected[:, 0]
    assert det.sum() >= 10  # measured: 18 of 500 frames for this seed
    err = np.linalg.norm(d.xyz[det, 0] - d.xyz_true[det, 0], axis=1) * 1000
    # stated in docs/perception.md (two 60 s sessions): median and p95 of the 3D estimate error, mm
    assert np.median(err) < 5.0
    assert np.percentile(err, 95) < 20.0
    # the pixel is the estimate's projection (of a marker in view): inside the image
    uv = d.uv[det, 0]
    assert np.all((uv >= 0).all(axis=1) & (uv[:, 0] < 320) & (uv[:, 1] < 240))
    assert d.in_image[det, 0].all()
    assert d.meta.get("vision") and '"mode": "aruco"' in d.meta["vision"]


def test_cli_unknown_vision_is_one_line(tmp_path, one_line):
    res = CliRunner().invoke(app, ["record", "babble", "--vision", "nope", "-o", str(tmp_path / "a.mcap")])
    one_line(res, 2, "unknown vision mode 'nope': choose one of geometric, aruco")
