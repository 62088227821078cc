"""Sensorimotor coordination of the head (thesis 3.1): keep the effector marker centred, search when lost.

The controller sees only what the camera could see: the marker's pixel position when it is detected,
and the pixel positions of moving parts of the arm that project into the image (a stand-in for the
thesis' motion detection). As in the thesis, motion is detected only while the head holds still (optical
flow between two frames taken from the same pose), so the search alternates short fixations with saccades.
It never reads the marker's true position.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from sensorimotor.recorder.perception.vision import Intrinsics


@dataclass(frozen=True)
class GazeConfig:
    """Gains and timings of the gaze controller (recorded in the session metadata)."""

    gain: float = 0.6                # fraction of the angular error corrected per frame
    return_s: float = 1.0            # after a loss, look back to where the marker was last seen this long
    motion_px: float = 1.0           # a part moving less than this between frames is ignored
    still_rad: float = 0.005         # the head counts as still when it moved less than this between frames
    hold_frames: int = 3             # frames of fixation (looking for motion) between search saccades
    sweep_step: float = 0.35         # rad of sweep phase per search saccade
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
        self._limits = (tuple(self.lower.tolist()), tuple(self.upper.tolist()))
        self.dt = dt
        self.config = config or GazeConfig()
        self.last_seen: tuple[float, float] | None = None  # absolute (yaw, pitch) where it was last seen
        self.lost_for = 0.0
        self.sweep_phase = 0.0
        self._prev_parts: list | None = None
        self._prev_head: tuple[float, float] | None = None
        self._held = 0
        self._target: tuple[float, float] | None = None

    def _angles(self, u: float, v: float) -> tuple[float, float]:
        """Angular offset (yaw, pitch) of a pixel from the image centre; +yaw is left, +pitch is down."""
        return -math.atan((u - self.k.cx) / self.k.fx), math.atan((v - self.k.cy) / self.k.fy)

    def update(self, head: np.ndarray, marker_uv: np.ndarray | None, parts_uv: list, parts_visible: list,
               motion: list | None = None) -> np.ndarray:
        """The next head target (2,) rad.

        Args:
            head: (2,) current HeadYaw, HeadPitch (rad).
            marker_uv: (2,) px of the effector marker when detected, else None.
            parts_uv: p pixel positions (u, v) of the arm's parts, None where behind the camera.
            parts_visible: p flags, parts inside the image.
            motion: pixel positions (u, v) of motion seen in the camera images (`motion.MotionDetector`), which
                replace the parts' geometric stand-in when given (camera images on).
        """
        c = self.config
        yaw, pitch = head.tolist() if isinstance(head, np.ndarray) else (float(head[0]), float(head[1]))
        ph = self._prev_head
        still = ph is not None and abs(yaw - ph[0]) < c.still_rad and abs(pitch - ph[1]) < c.still_rad
        self._prev_head = (yaw, pitch)
        prev = self._prev_parts
        self._prev_parts = [p if vis else None for p, vis in zip(parts_uv, parts_visible)]
        if marker_uv is not None:
            u, v = marker_uv.tolist() if isinstance(marker_uv, np.ndarray) else map(float, marker_uv)
            dyaw, dpitch = self._angles(u, v)
            self.last_seen = (yaw + dyaw, pitch + dpitch)
            self.lost_for = 0.0
            target = (yaw + c.gain * dyaw, pitch + c.gain * dpitch)
            self._target = None
        else:
            self.lost_for += self.dt
            # The moving parts matter only while the marker is lost: looked for then alone.
            moving = []
            if motion is not None:
                moving = list(motion)
            elif still and prev is not None:  # optical flow needs two frames from the same head pose
                for p, vis, q in zip(parts_uv, parts_visible, prev):
                    if vis and p is not None and q is not None and \
                            math.hypot(p[0] - q[0], p[1] - q[1]) > c.motion_px:
                        moving.append(p)
            if moving:  # a saccade toward the moving part of the arm
                dyaw, dpitch = self._angles(sum(p[0] for p in moving) / len(moving),
                                            sum(p[1] for p in moving) / len(moving))
                target = self._target = (yaw + dyaw, pitch + dpitch)
                self._held = 0
            elif self.last_seen is not None and self.lost_for <= c.return_s:
                target = self.last_seen
            elif not still and self._target is not None:
                target = self._target  # a saccade under way
            elif self._held < c.hold_frames:
                self._held += 1
                target = (yaw, pitch)  # fixate: look for motion
            else:
                self._held = 0
                self.sweep_phase += c.sweep_step
                lo, hi = c.sweep_pitch
                target = self._target = (c.sweep_yaw * math.sin(self.sweep_phase),
                                         lo + (hi - lo) * 0.5 * (1 - math.cos(3 * self.sweep_phase)))
        # np.clip's values, without its overhead on two numbers
        (lo_yaw, lo_pitch), (hi_yaw, hi_pitch) = self._limits
        return np.array((min(max(target[0], lo_yaw), hi_yaw), min(max(target[1], lo_pitch), hi_pitch)))
