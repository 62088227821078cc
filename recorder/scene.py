"""A fixed scene camera: how a robot without a head is watched, with the same geometric vision as the Nao's.

The camera stands at `pos` looking at `target` (world frame, m; image up is the world's +z as far as the view
allows), with the vertical field of view `fov_v_deg`; the detector images it at the vision config's size
(320×240 by default). By default it looks at the centre of the effector's workspace from the front, the right
and above, far enough that the workspace fills about 80% of the image height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.nao import CAMERA_FOV_V_DEG as NAO_CAMERA_FOV_V_DEG
from sensorimotor.recorder.vision import VisionConfig

SCENE_CAMERA = "scene_camera"
#: Direction from the workspace centre to the default camera: in front (+x), to the right (-y), above (+z).
DEFAULT_VIEW = (1.0, -0.7, 0.6)
FILL = 0.8  # share of the image height the workspace's diameter fills by default


def default_pose(centre: tuple[float, float, float], radius: float,
                 fov_v_deg: float = NAO_CAMERA_FOV_V_DEG) -> tuple[tuple[float, float, float], tuple[float, ...]]:
    """The default camera position (3,) m for a workspace of `centre` (3,) m and `radius` m; and its target."""
    view = np.array(DEFAULT_VIEW) / np.linalg.norm(DEFAULT_VIEW)
    distance = max(radius, 0.02) / (FILL * math.tan(math.radians(fov_v_deg) / 2))
    pos = np.asarray(centre, float) + distance * view
    return tuple(float(x) for x in pos), tuple(float(x) for x in centre)  # type: ignore[return-value]


def xyaxes(pos: np.ndarray, target: np.ndarray) -> list[float]:
    """MuJoCo's camera `xyaxes` (image right, image up) for a camera at `pos` looking at `target`."""
    forward = np.asarray(target, float) - np.asarray(pos, float)
    norm = np.linalg.norm(forward)
    if not norm > 1e-6:
        raise UsageError(f"the scene camera at {list(pos)} cannot look at {list(target)}: give two different points")
    forward /= norm
    up = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < 0.999 else np.array([1.0, 0.0, 0.0])
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    return [*right.tolist(), *np.cross(right, forward).tolist()]


@dataclass(frozen=True)
class SceneCamera:
    """A camera fixed in the world (a part).

    Attributes:
        pos: (3,) m; target: (3,) m, the point at the image centre; fov_v_deg: vertical field of view (deg).
    """

    pos: tuple[float, float, float]
    target: tuple[float, float, float]
    fov_v_deg: float = NAO_CAMERA_FOV_V_DEG
    name: str = SCENE_CAMERA

    def __post_init__(self) -> None:
        for what, v in (("--camera-pos", self.pos), ("--camera-target", self.target)):
            if len(v) != 3 or not all(math.isfinite(float(x)) for x in v):
                raise UsageError(f"invalid {what} {','.join(map(str, v))}: give three finite numbers X,Y,Z in m")
        if not 5.0 <= self.fov_v_deg <= 150.0:
            raise UsageError(f"invalid --camera-fov {self.fov_v_deg}: use 5 to 150 degrees (vertical)")
        xyaxes(np.array(self.pos), np.array(self.target))

    def add_to(self, spec: mujoco.MjSpec) -> None:
        spec.worldbody.add_camera(name=self.name, pos=list(self.pos), fovy=self.fov_v_deg,
                                  xyaxes=xyaxes(np.array(self.pos), np.array(self.target)))

    def vision(self, base: VisionConfig, workspace: tuple[tuple[float, float, float], float]) -> VisionConfig:
        """`base` with this camera's field of view, its range reaching past the far side of the workspace."""
        far = float(np.linalg.norm(np.subtract(workspace[0], self.pos))) + workspace[1]
        return replace(base, fov_v_deg=self.fov_v_deg, max_range=max(base.max_range, round(far, 3)))

    def to_dict(self) -> dict:
        return {"name": self.name, "pos": list(self.pos), "target": list(self.target), "fov_v_deg": self.fov_v_deg}
