"""The Nao upper body as a robot part: its MJCF, joints, markers, camera, rest pose and servo speeds.

Units: metres, radians. The torso body sits at the world origin, so world coordinates are torso-frame
coordinates (x forward, y left, z up). The Nao is the world's base part: its MJCF also holds the scene
(floor, light) that the other parts are added to (`parts.compose`). Its facts (joints, limits, speeds, rest
pose, babbling ranges) are its `RobotSpec`, `robots.NAO`.
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder import robots
from sensorimotor.recorder.parts import RobotPart
from sensorimotor.recorder.robots import ARM_JOINT_SUFFIXES, HEAD_JOINTS, NAO_JOINTS  # noqa: F401 - re-exported

MJCF_RESOURCE = robots.NAO_MJCF
ARMS = ("left", "right")
HAND_MARKERS = robots.NAO_HAND_MARKERS
HAND_BODIES = robots.NAO_HAND_BODIES
TOOL_MARKER = "tool_tip"
CAMERA = robots.NAO_CAMERA
CAMERA_WIDTH, CAMERA_HEIGHT = 320, 240
CAMERA_FOV_H_DEG, CAMERA_FOV_V_DEG = 60.97, 47.64
DEFAULT_TOOL_LENGTH = 0.20
#: Orientation of the tool-tip marker in the tool's frame: a -90° turn about y takes +z to -x.
TOOL_MARKER_QUAT = (0.5**0.5, 0.0, -(0.5**0.5), 0.0)
# Where the hand marker sits in the hand body (DESIGN §3: hand offset x 57.75 mm, z -12.31 mm).
HAND_POINT = (0.05775, 0.0, -0.01231)
#: Rest pose of an arm that does not babble (rad): hanging along the body, slightly bent.
REST_POSE = robots.NAO_ARM_REST
HEAD_START = robots.HEAD_START
HEAD_MAX_SPEED = robots.HEAD_MAX_SPEED
ARM_MAX_SPEED = robots.ARM_MAX_SPEED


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
    return np.array(robots.NAO.rest)


class Nao(RobotPart):
    """The Nao as the world's base part (an `parts.Arena`): its packaged MJCF holds the scene and its camera."""

    def base_mjcf(self) -> str:
        return base_mjcf()


NAO = Nao(robots.NAO)
