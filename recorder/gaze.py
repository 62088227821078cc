"""Sensorimotor coordination of the head (thesis 3.1): keep the effector marker centred, search when lost.

The controller sees only what the camera could see: the marker's pixel position when it is detected,
and the pixel positions of moving parts of the arm that project into the image (a stand-in for the
thesis' motion detection). It never reads the marker's true position.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from sensorimotor.recorder.vision import Intrinsics


@dataclass(frozen=True)
class GazeConfig:
    """Gains and timings of the gaze controller (recorded in the session metadata)."""

    gain: float = 0.6                # fraction of the angular error corrected per frame
    return_s: float = 1.0            # after a loss, look back to where the marker was last seen this long
    motion_px: float = 1.0           # a part moving less than this between frames is ignored
    sweep_period_s: float = 6.0      # one horizontal sweep
    sweep_yaw: float = 1.2           # rad, half-width of the sweep
    sweep_pitch: tuple[float, float] = (-0.2, 0.45)  # rad

    def to_dict(self) -> dict:
        return asdict(self)


class GazeController:
    """Head targets (HeadYaw, HeadPitch) in rad from one frame's view to the next.

    Args:
        intrinsics: the camera's pinhole model.
        lower, upper: (2,) head joint limits (rad).
        dt: frame period (s).
    """

    def __init__(self, intrinsics: Intrinsics, lower: np.ndarray, upper: np.ndarray, dt: float,
                 config: GazeConfig | None = None):
        self.k = intrinsics
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.dt = dt
        self.config = config or GazeConfig()
        self.last_seen: np.ndarray | None = None  # absolute (yaw, pitch) where the marker was last seen
        self.lost_for = 0.0
        self.sweep_phase = 0.0
        self._prev_parts: np.ndarray | None = None

    def _angles(self, uv: np.ndarray) -> np.ndarray:
        """Angular offset (yaw, pitch) of a pixel from the image centre; +yaw is left, +pitch is down."""
        return np.array([-math.atan((uv[0] - self.k.cx) / self.k.fx), math.atan((uv[1] - self.k.cy) / self.k.fy)])

    def update(self, head: np.ndarray, marker_uv: np.ndarray | None, parts_uv: np.ndarray,
               parts_visible: np.ndarray) -> np.ndarray:
        """The next head target (2,) rad.

        Args:
            head: (2,) current HeadYaw, HeadPitch (rad).
            marker_uv: (2,) px of the effector marker when detected, else None.
            parts_uv: (p, 2) px of the arm's parts (NaN where behind the camera).
            parts_visible: (p,) bool, parts inside the image.
        """
        c = self.config
        moving = np.zeros(len(parts_uv), bool)
        if self._prev_parts is not None:
            with np.errstate(invalid="ignore"):
                moving = np.linalg.norm(parts_uv - self._prev_parts, axis=1) > c.motion_px
        self._prev_parts = np.where(parts_visible[:, None], parts_uv, np.nan)
        if marker_uv is not None:
            offset = self._angles(marker_uv)
            self.last_seen = head + offset
            self.lost_for = 0.0
            target = head + c.gain * offset
        else:
            self.lost_for += self.dt
            seen_moving = parts_visible & moving
            if seen_moving.any():
                target = head + c.gain * self._angles(parts_uv[seen_moving].mean(axis=0))
            elif self.last_seen is not None and self.lost_for <= c.return_s:
                target = head + c.gain * (self.last_seen - head)
            else:
                self.sweep_phase += 2 * math.pi * self.dt / c.sweep_period_s
                lo, hi = c.sweep_pitch
                target = np.array([c.sweep_yaw * math.sin(self.sweep_phase),
                                   lo + (hi - lo) * 0.5 * (1 - math.cos(3 * self.sweep_phase))])
        return np.clip(target, self.lower, self.upper)
