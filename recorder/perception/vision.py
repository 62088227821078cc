"""Geometric marker detection through the Nao's bottom camera (DESIGN §3).

A marker is detected when it projects inside the image, faces the camera (angle between its normal
and the ray to the camera below `max_facing_deg`), lies `min_range`..`max_range` from the camera and is
not occluded (`mj_ray`). The observation is its pixel position (σ = `pixel_noise` px) and a position
estimate in the torso frame (σ = `position_noise` × distance per axis). Ground truth is returned too,
for evaluation only: nothing that drives behaviour may read it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from sensorimotor.recorder.world.nao import CAMERA_FOV_V_DEG, CAMERA_HEIGHT, CAMERA_WIDTH
from sensorimotor.recorder.world.parts import INVISIBLE_GROUP
from sensorimotor.recorder.world.world import World, _as_slice


#: geometric: projection of the marker geometry (the default); aruco: rendered ArUco plates and OpenCV (`aruco`).
VISION_MODES = ("geometric", "aruco")


@dataclass(frozen=True)
class VisionConfig:
    """Parameters of the geometric detector (all recorded in the session metadata)."""

    mode: str = "geometric"
    width: int = CAMERA_WIDTH
    height: int = CAMERA_HEIGHT
    fov_v_deg: float = CAMERA_FOV_V_DEG
    max_facing_deg: float = 75.0
    min_range: float = 0.05
    max_range: float = 1.5
    pixel_noise: float = 0.5
    position_noise: float = 0.005

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (square pixels; principal point at the image centre)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, width: int, height: int, fov_v_deg: float) -> Intrinsics:
        fy = (height / 2) / math.tan(math.radians(fov_v_deg) / 2)
        return cls(width, height, fy, fy, width / 2, height / 2)

    @property
    def matrix(self) -> np.ndarray:
        """(3, 3) camera matrix K."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


@dataclass
class Observation:
    """Markers seen in one frame; arrays have one row per marker of `World.markers`.

    Attributes:
        detected: (n,) bool.
        in_image: (n,) bool, projects inside the image in front of the camera (before other tests).
        uv: (n, 2) px, observed pixel position with noise (NaN where not detected).
        xyz: (n, 3) m, torso-frame estimate with noise (NaN where not detected).
        xyz_true: (n, 3) m, ground truth (evaluation only).
    """

    detected: np.ndarray
    in_image: np.ndarray
    uv: np.ndarray
    xyz: np.ndarray
    xyz_true: np.ndarray


class Camera:
    """Projection and detection for the camera of a `World` (the Nao's bottom camera).

    Args:
        noise_block: frames of detection noise drawn from `observe`'s generator at a time (the same numbers as
            one draw per frame, provided nothing else draws from that generator: the frame loop's vision
            generator is the camera's alone).
    """

    def __init__(self, world: World, config: VisionConfig | None = None, *, noise_block: int = 1):
        self.world = world
        self.config = config or VisionConfig()
        c = self.config
        self.intrinsics = Intrinsics.from_fov(c.width, c.height, c.fov_v_deg)
        self._sites = np.array([mk.site for mk in world.markers])
        self._site_list = self._sites.tolist()
        # The markers' sites as a slice where they are a run (a view copied: cheaper than a fancy index)
        self._site_run = _as_slice(self._sites)
        # The detector's thresholds as plain floats, read once per frame
        self._limits = (math.cos(math.radians(c.max_facing_deg)), c.min_range, c.max_range, c.pixel_noise,
                        c.position_noise)
        self._bodies = [mk.body for mk in world.markers]
        k = self.intrinsics
        self._pinhole = (k.cx, k.cy, k.fx, k.fy, k.width, k.height)
        self._direction = np.empty(3)  # mj_ray's direction, rewritten for each ray
        self._geomid = np.zeros(1, dtype=np.int32)
        # Rays test every geom group but the one of parts that are drawn and never hide anything.
        self._groups = np.ones(6, dtype=np.uint8)
        self._groups[INVISIBLE_GROUP] = 0
        # Views of MjData's arrays, taken once: MuJoCo writes into the same memory every step, and each attribute
        # access would build a new array object.
        d = world.data
        self._site_xpos, self._site_xmat = d.site_xpos, d.site_xmat
        self._cam_pos, self._cam_rot = d.cam_xpos[world.camera], d.cam_xmat[world.camera].reshape(3, 3)
        self._noise_block = max(1, int(noise_block))
        self._noise: list = []
        self._noise_rng: np.random.Generator | None = None
        self._blocks: list[tuple[np.ndarray, ...]] = []

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Camera position (3,) and rotation (3, 3) (columns: image right, image up, backward) in the world."""
        return self._cam_pos, self._cam_rot

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel positions (n, 2) and depths (n,) m of world points (n, 3); depth <= 0 is behind the camera."""
        pos, rot = self.pose()
        pc = (np.asarray(points) - pos) @ rot  # camera coordinates: x right, y up, looking along -z
        depth = -pc[:, 2]
        safe = np.where(depth > 1e-9, depth, np.nan)
        k = self.intrinsics
        uv = np.column_stack([k.cx + k.fx * pc[:, 0] / safe, k.cy - k.fy * pc[:, 1] / safe])
        return uv, depth

    def pixels(self, points: np.ndarray) -> tuple[list[tuple[float, float] | None], list[bool]]:
        """Pixel positions of a few world points (n, 3): (u, v) or None behind the camera, and inside flags."""
        (cx, cy, cz), r = self._cam_pos.tolist(), self._cam_rot.tolist()
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
        kcx, kcy, fx, fy, width, height = self._pinhole
        out: list[tuple[float, float] | None] = []
        inside = []
        for px, py, pz in (points.tolist() if isinstance(points, np.ndarray) else np.asarray(points).tolist()):
            dx, dy, dz = px - cx, py - cy, pz - cz
            depth = -(dx * r02 + dy * r12 + dz * r22)
            if depth <= 1e-9:
                out.append(None)
                inside.append(False)
                continue
            u = kcx + fx * (dx * r00 + dy * r10 + dz * r20) / depth
            v = kcy - fy * (dx * r01 + dy * r11 + dz * r21) / depth
            out.append((u, v))
            inside.append(0 <= u < width and 0 <= v < height)
        return out, inside

    def inside(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """(n,) bool, in front of the camera and inside the image."""
        k = self.intrinsics
        with np.errstate(invalid="ignore"):
            return (depth > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < k.width) & (uv[:, 1] >= 0) & (uv[:, 1] < k.height)

    def observe(self, rng: np.random.Generator) -> Observation:
        """Detect every marker in the current state. Draws the same amount of noise every frame."""
        d, m = self.world.data, self.world.model
        true = self._site_xpos[self._site_run]
        if isinstance(self._site_run, slice):
            true = true.copy()  # kept in the observation: not a view of MjData
        xmat = self._site_xmat.tolist()  # (a few sites: one list beats indexing the normals out as an array)
        cam_pos = self._cam_pos
        (cx, cy, cz), r = cam_pos.tolist(), self._cam_rot.tolist()
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
        kcx, kcy, fx, fy, width, height = self._pinhole
        n = len(self._sites)
        if rng is not self._noise_rng or not self._noise:
            self._noise = rng.standard_normal((self._noise_block, n, 5)).tolist()[::-1]
            self._noise_rng = rng
        noise = self._noise.pop()
        if not self._blocks:  # each frame's arrays are views of fresh blocks, never reused: observations can be kept
            blocks = (np.zeros((64, n), np.bool_), np.zeros((64, n), np.bool_), np.full((64, n, 2), math.nan),
                      np.full((64, n, 3), math.nan))
            self._blocks = list(zip(*blocks))[::-1]
        detected, in_image, uv, xyz = self._blocks.pop()
        direction = self._direction
        cos_facing, min_range, max_range, pixel_noise, position_noise = self._limits
        # A handful of markers: plain floats are several times faster than numpy on arrays this small.
        for i, ((px, py, pz), site) in enumerate(zip(true.tolist(), self._site_list)):
            dx, dy, dz = px - cx, py - cy, pz - cz
            xc = dx * r00 + dy * r10 + dz * r20
            yc = dx * r01 + dy * r11 + dz * r21
            depth = -(dx * r02 + dy * r12 + dz * r22)
            if depth <= 1e-9:
                continue
            u, v = kcx + fx * xc / depth, kcy - fy * yc / depth
            if not (0 <= u < width and 0 <= v < height):
                continue
            in_image[i] = True
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            # facing: angle between the normal (the rotation's third column) and the ray to the camera (-d) below
            # the threshold
            _, _, nx, _, _, ny, _, _, nz = xmat[site]
            if -(nx * dx + ny * dy + nz * dz) <= cos_facing * dist or not min_range <= dist <= max_range:
                continue
            # A ray from the camera to the marker; the marker's own body is excluded (the marker sits on it).
            direction[0], direction[1], direction[2] = dx / dist, dy / dist, dz / dist
            hit = mujoco.mj_ray(m, d, cam_pos, direction, self._groups, 1, self._bodies[i], self._geomid)
            if 0 <= hit < dist - 1e-4:
                continue
            detected[i] = True
            e = noise[i]
            uv[i, 0], uv[i, 1] = u + pixel_noise * e[0], v + pixel_noise * e[1]
            s = position_noise * dist
            xyz[i, 0], xyz[i, 1], xyz[i, 2] = px + s * e[2], py + s * e[3], pz + s * e[4]
        return Observation(detected, in_image, uv, xyz, true)
