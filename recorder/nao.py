"""The Nao upper body as a robot part: its MJCF, joints, markers, camera, rest pose and servo speeds.

Units: metres, radians. The torso body sits at the world origin, so world coordinates are torso-frame
coordinates (x forward, y left, z up). The Nao is the world's base part: its MJCF also holds the scene
(floor, light) that the other parts are added to (`parts.compose`).
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.parts import RobotPart
from sensorimotor.recorder.schemas import ARM_JOINT_SUFFIXES, HEAD_JOINTS, NAO_JOINTS

MJCF_RESOURCE = "nao_upper_body.xml"
ARMS = ("left", "right")
HAND_MARKERS = {"left": "hand_left", "right": "hand_right"}
HAND_BODIES = {"left": "LHand", "right": "RHand"}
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
HEAD_START = (0.0, 0.25)  # rad: looking slightly down, towards the hands' workspace
HEAD_MAX_SPEED = 3.0      # rad/s
ARM_MAX_SPEED = 4.0       # rad/s, the servos' speed limit (babbling's default)


def check_arm(arm: str) -> str:
    if arm not in ARMS:
        raise UsageError(f"unknown arm {arm!r}: choose one of {', '.join(ARMS)}")
    return arm


def arm_joints(arm: str) -> tuple[str, ...]:
    """The 4 joints of `arm` in the order ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll."""
    prefix = "L" if check_arm(arm) == "left" else "R"
    return tuple(prefix + s for s in ARM_JOINT_SUFFIXES)


def arm_parts(arm: str) -> tuple[str, ...]:
    """The bodies of `arm` that move when it does (the gaze's motion cue)."""
    prefix = "L" if check_arm(arm) == "left" else "R"
    return tuple(prefix + b for b in ("Elbow", "ForeArm", "Hand"))


def base_mjcf() -> str:
    """The packaged MJCF text of the Nao upper body (and the scene: floor, light)."""
    return resources.files("sensorimotor.recorder").joinpath("models", MJCF_RESOURCE).read_text()


def rest_pose() -> np.ndarray:
    """(10,) rad in `NAO_JOINTS` order: head looking at the hands' workspace, both arms resting."""
    q = dict(zip(HEAD_JOINTS, HEAD_START))
    for arm in ARMS:
        q.update(zip(arm_joints(arm), REST_POSE[arm]))
    return np.array([q[j] for j in NAO_JOINTS])


NAO = RobotPart(
    name="nao", joints=NAO_JOINTS, markers=(HAND_MARKERS["left"], HAND_MARKERS["right"]), camera=CAMERA,
    rest=tuple(rest_pose()), max_speed=tuple(HEAD_MAX_SPEED if j in HEAD_JOINTS else ARM_MAX_SPEED
                                             for j in NAO_JOINTS),
    moving_bodies=("LElbow", "LForeArm", "LHand", "RElbow", "RForeArm", "RHand"),
)
