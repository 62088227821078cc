"""Motion saliency on the ego-sphere (thesis 3.4): moving blobs of a camera image as directions from the neck, and
the head joint angles that look along a direction.

Frames: the ego-sphere is centred at the neck (the Nao's `HeadYawLink` origin) with the torso's axes (= the
world's: x forward, y left, z up), so it does not turn with the head. A blob at pixel (u, v) is the ray of the
camera through that pixel; its direction is taken from the camera's position (3–6 cm from the neck: the parallax
is < 5° beyond 0.5 m, below the depth-3 node spacing, and the thesis projected the same way).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

#: The body whose origin is the ego-sphere's centre (the Nao's neck: the head-yaw joint).
NECK_BODY = "HeadYawLink"


@dataclass(frozen=True)
class SaliencyConfig:
    """How motion becomes saliency (recorded in the session metadata under `params.saliency`).

    Attributes:
        rate: attention iterations per simulated second (an image, flow against the previous one, one ego-sphere
            update); at most the frame rate.
        full_area: blob area (px of the 80×60 flow image) that counts as saliency 1 (smaller blobs in proportion).
    """

    rate: float = 5.0
    full_area: int = 100

    def to_dict(self) -> dict:
        return asdict(self)


def pixel_rays(uv: np.ndarray, fx: float, fy: float, cx: float, cy: float, cam_rot: np.ndarray) -> np.ndarray:
    """Unit directions (n, 3), world frame, of the camera rays through pixels `uv` (n, 2) (image: u right, v
    down); `cam_rot` (3, 3) is MuJoCo's camera rotation (columns: image right, image up, backward)."""
    uv = np.asarray(uv, float).reshape(-1, 2)
    local = np.column_stack([(uv[:, 0] - cx) / fx, -(uv[:, 1] - cy) / fy, -np.ones(len(uv))])
    world = local @ np.asarray(cam_rot, float).T
    return world / np.linalg.norm(world, axis=1, keepdims=True)


def blob_saliency(blobs: list[tuple[float, float, int]], scale: tuple[float, float],
                  config: SaliencyConfig) -> tuple[np.ndarray, np.ndarray]:
    """Pixel centres (k, 2) in the full image and saliency values (k,) in (0, 1] of the flow image's blobs
    (u, v, area) (`motion.MotionDetector.blobs`); `scale` = full px per flow-image px (x, y)."""
    if not blobs:
        return np.zeros((0, 2)), np.zeros(0)
    b = np.asarray(blobs, float)
    uv = np.column_stack([(b[:, 0] + 0.5) * scale[0], (b[:, 1] + 0.5) * scale[1]])
    return uv, np.minimum(1.0, b[:, 2] / config.full_area)


class HeadAim:
    """Head joint angles (yaw, pitch) that put a direction from the neck on the image centre.

    Works on its own `MjData` (the recording's state is never touched): the world's joint positions are copied,
    the head joints iterated (like `objects.aim_head`) and clipped to their limits.
    """

    def __init__(self, world: object, fx: float, fy: float, cx: float, cy: float, head: list[int]):
        import mujoco

        self._mj = mujoco
        self.world = world
        self.m = world.model  # type: ignore[attr-defined]
        self.d = mujoco.MjData(self.m)
        self.k = (fx, fy, cx, cy)
        self.head = list(head)  # positions of HeadYaw, HeadPitch in World.joints
        self.lower = world.lower[self.head]  # type: ignore[attr-defined]
        self.upper = world.upper[self.head]  # type: ignore[attr-defined]
        self.neck = world.data.xpos[world.body(NECK_BODY)].copy()  # type: ignore[attr-defined]

    def angles(self, direction: np.ndarray, q: np.ndarray, *, iters: int = 8) -> np.ndarray:
        """(2,) rad: yaw and pitch looking along `direction` (3,) (neck frame), starting from the joint positions
        `q` (J,) rad; each clipped to its limits."""
        mj, m, d, w = self._mj, self.m, self.d, self.world
        fx, fy, cx, cy = self.k
        direction = np.asarray(direction, float) / np.linalg.norm(direction)
        point = self.neck + 2.0 * direction  # 2 m out: the camera's offset from the neck hardly matters
        qq = np.array(q, float)
        # A first guess from the direction's azimuth, so a target behind the camera is turned toward.
        qq[self.head[0]] = math.atan2(direction[1], direction[0])
        qq[self.head] = np.clip(qq[self.head], self.lower, self.upper)
        cam = w.camera  # type: ignore[attr-defined]
        for _ in range(iters):
            d.qpos[w.joint_qpos] = qq  # type: ignore[attr-defined]
            mj.mj_kinematics(m, d)
            mj.mj_camlight(m, d)
            pc = (point - d.cam_xpos[cam]) @ d.cam_xmat[cam].reshape(3, 3)
            depth = -pc[2]
            if depth <= 1e-6:
                break
            u, v = cx + fx * pc[0] / depth, cy - fy * pc[1] / depth
            step = np.array([-math.atan((u - cx) / fx), math.atan((v - cy) / fy)])
            qq[self.head] = np.clip(qq[self.head] + step, self.lower, self.upper)
            if float(np.abs(step).sum()) < 1e-4:
                break
        return qq[self.head].copy()
