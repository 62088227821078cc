"""Motion detection (thesis 3.1): Farnebäck flow on 80×60 with the thesis' minimum magnitude and blob size."""

from __future__ import annotations

import numpy as np

from sensorimotor.recorder.perception.motion import MotionConfig, MotionDetector


def _frame(x: int, y: int = 70) -> np.ndarray:
    """320×240 RGB: a smooth textured background and a brighter smooth textured 96×96 square at (x, y) (its
    top-left corner); smooth, as Farnebäck's polynomial expansion needs texture on the 80×60 image."""
    yy, xx = np.mgrid[0:240, 0:320]
    img = 60 + 20 * np.sin(xx / 23.0) * np.cos(yy / 19.0)
    sy, sx = np.mgrid[0:96, 0:96]
    img[y:y + 96, x:x + 96] = 170 + 60 * np.sin(sx / 9.0) * np.cos(sy / 11.0)
    return np.repeat(img.astype(np.uint8)[..., None], 3, axis=2)


def test_a_moving_square_is_one_blob_near_it():
    det = MotionDetector((320, 240))
    head = np.zeros(2)
    assert det.update(_frame(100), head) == []  # the first image: nothing to compare with
    found = det.update(_frame(132), head)  # 32 px right = 8 px of the 80×60 image, above the 7 px minimum
    assert len(found) == 1
    u, v = found[0]
    assert 100 <= u <= 228 and 70 <= v <= 166  # inside the square's old and new place


def test_small_or_no_motion_and_a_moving_head_give_nothing():
    det = MotionDetector((320, 240))
    det.update(_frame(100), np.zeros(2))
    assert det.update(_frame(100), np.zeros(2)) == []  # still
    assert det.update(_frame(108), np.zeros(2)) == []  # 2 px of the small image: below 7 px
    assert det.update(_frame(140), np.array([0.1, 0.0])) == []  # the head turned: its own motion
    assert MotionConfig().to_dict() == {"width": 80, "height": 60, "min_magnitude": 7.0, "min_blob": 50,
                                        "still_rad": 1e-3}
