"""The simulated Nao upper body: MJCF loading, the optional extension tool, joint and marker tables.

Units: metres, radians. The torso body sits at the world origin, so world coordinates are torso-frame
coordinates (x forward, y left, z up).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from importlib import resources

import mujoco
import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.schemas import ARM_JOINT_SUFFIXES, HEAD_JOINTS, NAO_JOINTS

MJCF_RESOURCE = "nao_upper_body.xml"
ARMS = ("left", "right")
HAND_MARKERS = {"left": "hand_left", "right": "hand_right"}
TOOL_MARKER = "tool_tip"
CAMERA = "bottom_camera"
CAMERA_WIDTH, CAMERA_HEIGHT = 320, 240
CAMERA_FOV_H_DEG, CAMERA_FOV_V_DEG = 60.97, 47.64
DEFAULT_TOOL_LENGTH = 0.20
#: Orientation of the tool-tip marker in the tool's frame: a -90° turn about y takes +z to -x.
TOOL_MARKER_QUAT = (0.5**0.5, 0.0, -(0.5**0.5), 0.0)
# Where the hand marker sits in the hand body (DESIGN §3: hand offset x 57.75 mm, z -12.31 mm).
HAND_POINT = (0.05775, 0.0, -0.01231)
#: Rest pose of an arm that does not babble (rad): hanging along the body, slightly bent.
REST_POSE = {"left": (1.40, 0.20, -1.20, -0.50), "right": (1.40, -0.20, 1.20, 0.50)}


def check_arm(arm: str) -> str:
    if arm not in ARMS:
        raise UsageError(f"unknown arm {arm!r}: choose one of {', '.join(ARMS)}")
    return arm


def arm_joints(arm: str) -> tuple[str, ...]:
    """The 4 joints of `arm` in the order ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll."""
    prefix = "L" if check_arm(arm) == "left" else "R"
    return tuple(prefix + s for s in ARM_JOINT_SUFFIXES)


def base_mjcf() -> str:
    """The packaged MJCF text of the Nao upper body."""
    return resources.files("sensorimotor.recorder").joinpath("models", MJCF_RESOURCE).read_text()


def build_mjcf(*, tool: bool = False, tool_length: float = DEFAULT_TOOL_LENGTH) -> str:
    """MJCF text of the world: the Nao, plus the extension tool on the left hand when `tool`.

    The tool is a stick along the hand's x axis starting at the hand point, with the marker
    `tool_tip` at its far end (thesis 4.3.2): a plate across the stick, facing back along it towards
    the hand. A plate facing the hand's +z like the hand marker is almost never seen: 20 cm further
    out, the ray from the head grazes it beyond the 75° facing limit (0 detections/s in RW/IRW sessions).
    """
    if not tool:
        return base_mjcf()
    if not 0.02 <= tool_length <= 1.0:
        raise UsageError(f"tool length {tool_length} m is out of range: use 0.02 to 1.0 m")
    spec = mujoco.MjSpec.from_string(base_mjcf())
    hand = spec.body("LHand")
    stick = hand.add_body(name="LTool", pos=list(HAND_POINT))
    stick.add_geom(name="LTool", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, tool_length, 0, 0],
                   size=[0.006, 0, 0], rgba=[0.55, 0.35, 0.2, 1], mass=0.03)
    # quat: the site's +z (the marker's normal) onto the stick's -x, i.e. facing back towards the hand.
    stick.add_site(name=TOOL_MARKER, pos=[tool_length, 0, 0], quat=TOOL_MARKER_QUAT, type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[0.012, 0.012, 0.001], rgba=[1, 0.2, 0.2, 1])
    spec.compile()
    return spec.to_xml()


def mjcf_sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """A contiguous index array as a slice: a view instead of a copy, several times cheaper per frame."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


@dataclass(frozen=True)
class Marker:
    """A fiducial marker: a site whose +z axis is its normal."""

    id: str
    site: int
    body: int


class NaoWorld:
    """A compiled MuJoCo world with index tables for joints, actuators, markers and the camera.

    Attributes:
        model, data: the MuJoCo model and data.
        joint_qpos: qpos addresses of the joints of `NAO_JOINTS` (a slice when contiguous, else (10,) int).
        joint_dof: dof addresses of each joint (likewise).
        actuator: actuator id of each joint (likewise).
        lower, upper: (10,) float, joint limits (rad).
        markers: the markers present, in a fixed order.
    """

    def __init__(self, mjcf: str):
        self.mjcf = mjcf
        self.model = mujoco.MjModel.from_xml_string(mjcf)
        self.data = mujoco.MjData(self.model)
        m = self.model
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in NAO_JOINTS]
        self.joint_qpos = _as_slice(np.array([m.jnt_qposadr[j] for j in jids]))
        self.joint_dof = _as_slice(np.array([m.jnt_dofadr[j] for j in jids]))
        self.actuator = _as_slice(np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
                                            for n in NAO_JOINTS]))
        self.lower = np.array([m.jnt_range[j][0] for j in jids])
        self.upper = np.array([m.jnt_range[j][1] for j in jids])
        ids = [HAND_MARKERS["left"], HAND_MARKERS["right"]]
        if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, TOOL_MARKER) >= 0:
            ids.append(TOOL_MARKER)
        self.markers = tuple(self._marker(i) for i in ids)
        self.camera = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA)
        self.camera_body = int(m.cam_bodyid[self.camera])

    def _marker(self, marker_id: str) -> Marker:
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, marker_id)
        return Marker(marker_id, sid, int(self.model.site_bodyid[sid]))

    @property
    def marker_ids(self) -> tuple[str, ...]:
        return tuple(mk.id for mk in self.markers)

    def index(self, joint: str) -> int:
        """Position of `joint` in `NAO_JOINTS`."""
        return NAO_JOINTS.index(joint)

    def set_pose(self, q: np.ndarray) -> None:
        """Put the joints at `q` (10,) rad with zero velocity, setpoints on it, and recompute kinematics."""
        self.data.qpos[self.joint_qpos] = q
        self.data.qvel[:] = 0
        self.data.ctrl[self.actuator] = q
        mujoco.mj_forward(self.model, self.data)

    def q(self) -> np.ndarray:
        return self.data.qpos[self.joint_qpos].copy()
