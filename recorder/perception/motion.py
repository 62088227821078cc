"""Motion detection from camera images (thesis 3.1): dense optical flow between two images taken from the same
head pose, on an 80×60 image (the thesis': 320×240 scaled down by 4, "inspired by peripheral vision"), with a
minimum flow magnitude (7 px) and a minimum blob size (50 px), both the thesis' values.

With camera images on (`--camera-rate`), this replaces the gaze search's geometric stand-in (the projected arm
parts): the head saccades toward the centroid of the largest moving blob. Flow is computed only between
consecutive images with the head still between them (the head's own motion would make the whole image move).
OpenCV's `calcOpticalFlowFarneback` computes the flow.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class MotionConfig:
    """Parameters (recorded in the session metadata under `vision.motion`)."""

    width: int = 80
    height: int = 60
    min_magnitude: float = 7.0  # px of the small image between two images
    min_blob: int = 50  # px of the small image
    still_rad: float = 1e-3  # the head moved less than this (each joint) between the two images

    def to_dict(self) -> dict:
        return asdict(self)


class MotionDetector:
    """Moving blobs between consecutive images of a still head.

    Args:
        full: (width, height) px of the camera images; blob centroids are returned in those pixels.
    """

    def __init__(self, full: tuple[int, int], config: MotionConfig | None = None):
        import cv2

        self.cv2 = cv2
        self.config = config or MotionConfig()
        self._scale = (full[0] / self.config.width, full[1] / self.config.height)
        self._prev: np.ndarray | None = None
        self._prev_head: np.ndarray | None = None

    def blobs(self, gray: np.ndarray) -> list[tuple[float, float, int]]:
        """Moving blobs (u, v, area) of the small image `gray` against the previous one, largest first."""
        cv2, c = self.cv2, self.config
        prev, self._prev = self._prev, gray
        if prev is None:
            return []
        flow = cv2.calcOpticalFlowFarneback(prev, gray, None, 0.5, 3, 9, 3, 5, 1.1, 0)
        moving = (np.hypot(flow[..., 0], flow[..., 1]) > c.min_magnitude).astype(np.uint8)
        n, _, stats, centroids = cv2.connectedComponentsWithStats(moving, connectivity=8)
        out = [(float(centroids[i][0]), float(centroids[i][1]), int(stats[i, cv2.CC_STAT_AREA]))
               for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= c.min_blob]
        return sorted(out, key=lambda b: -b[2])

    def update(self, rgb: np.ndarray, head: np.ndarray) -> list[tuple[float, float]]:
        """The centroid (u, v) px of the largest moving blob in `rgb` (H, W, 3) against the previous image, in a
        list (empty: nothing moves, the first image, or the head moved since the previous image)."""
        cv2, c = self.cv2, self.config
        small = cv2.cvtColor(cv2.resize(rgb, (c.width, c.height), interpolation=cv2.INTER_AREA), cv2.COLOR_RGB2GRAY)
        head = np.asarray(head, float).copy()
        still = self._prev_head is not None and bool(np.all(np.abs(head - self._prev_head) < c.still_rad))
        self._prev_head = head
        found = self.blobs(small)
        if not still or not found:
            return []
        u, v, _ = found[0]
        return [((u + 0.5) * self._scale[0], (v + 0.5) * self._scale[1])]
