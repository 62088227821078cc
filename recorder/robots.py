"""Robots as data: a `RobotSpec` per robot, and the one registry of the built-in robots (`ROBOTS`).

A spec holds what the recorder, the log and the datasets need to know about a body: its joints (names, axes,
limits, servo speeds), the position actuators that drive them, its effector links and their markers, the pose it
rests in, the ranges it babbles over and the model it comes from. The Nao and the PUMA are the two built-in specs;
any other arm is loaded from its URDF or MJCF file (`robot_file.load_robot_file`) into a spec of the same kind.
No other module lists robot names.

This module imports neither MuJoCo nor NumPy: the log contract (`schemas`) derives its joint lists from it.
Units: radians, rad/s, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

from sensorimotor.errors import UsageError


@dataclass(frozen=True)
class JointSpec:
    """One actuated joint (a hinge).

    Attributes:
        name: the joint's name in the model (and in `/robot/joint_states`).
        axis: (3,) unit axis in its body's frame.
        lower, upper: its limits (rad).
        max_speed: its servo's speed limit (rad/s).
    """

    name: str
    axis: tuple[float, float, float]
    lower: float
    upper: float
    max_speed: float


@dataclass(frozen=True)
class RobotSpec:
    """Everything the project knows about one robot.

    Attributes:
        name: the robot's key in session metadata and datasets ("nao", "puma", or a file robot's name).
        joints: its actuated joints, in the order of the joint vectors (logs and datasets).
        actuators: (len(joints),) the position actuator of each joint (named after the joint).
        effector_links: the bodies that carry its effector markers.
        markers: (len(effector_links),) the marker sites (effector candidates), in a fixed order.
        rest: (len(joints),) rad, the pose it starts in and holds when not moved.
        babble_ranges: (len(joints),) (low, high) rad it babbles over before clipping to the limits.
        source: the model it is built from: `package:<file>` for a packaged MJCF, `dh:<table>` for a model built
            from parameters, else the path of the URDF/MJCF file it was loaded from.
        camera: the camera on the robot that the session sees through (the Nao's head camera), or None.
        head: its head joints (yaw, pitch) that the gaze turns, or () when it has no head.
        moving_bodies: bodies whose motion the gaze can see when the effector marker is lost.
    """

    name: str
    joints: tuple[JointSpec, ...]
    actuators: tuple[str, ...]
    effector_links: tuple[str, ...]
    markers: tuple[str, ...]
    rest: tuple[float, ...]
    babble_ranges: tuple[tuple[float, float], ...]
    source: str
    camera: str | None = None
    head: tuple[str, ...] = ()
    moving_bodies: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.joints)
        for what, value in (("actuators", self.actuators), ("rest", self.rest),
                            ("babble_ranges", self.babble_ranges)):
            if len(value) != n:
                raise UsageError(f"robot {self.name!r}: {len(value)} {what} for {n} joints")
        if len(self.markers) != len(self.effector_links):
            raise UsageError(f"robot {self.name!r}: {len(self.markers)} markers for "
                             f"{len(self.effector_links)} effector links")

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def max_speed(self) -> tuple[float, ...]:
        """(len(joints),) rad/s."""
        return tuple(j.max_speed for j in self.joints)

    @property
    def limits(self) -> tuple[tuple[float, float], ...]:
        """(len(joints),) (lower, upper) rad."""
        return tuple((j.lower, j.upper) for j in self.joints)


# -- the Nao (DESIGN §3; its model: recorder/models/nao_upper_body.xml) --------------------------------
HEAD_JOINTS = ("HeadYaw", "HeadPitch")
ARM_JOINT_SUFFIXES = ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll")
#: Every Nao joint in the fixed order of `/robot/joint_states` and `/robot/joint_command`.
NAO_JOINTS = HEAD_JOINTS + tuple(f"L{s}" for s in ARM_JOINT_SUFFIXES) + tuple(f"R{s}" for s in ARM_JOINT_SUFFIXES)
NAO_MJCF = "nao_upper_body.xml"
NAO_CAMERA = "bottom_camera"
NAO_HAND_MARKERS = {"left": "hand_left", "right": "hand_right"}
NAO_HAND_BODIES = {"left": "LHand", "right": "RHand"}
HEAD_START = (0.0, 0.25)  # rad: looking slightly down, towards the hands' workspace
HEAD_MAX_SPEED = 3.0      # rad/s
ARM_MAX_SPEED = 4.0       # rad/s, the servos' speed limit (babbling's default)
#: Rest pose of an arm that does not babble (rad): hanging along the body, slightly bent.
NAO_ARM_REST = {"left": (1.40, 0.20, -1.20, -0.50), "right": (1.40, -0.20, 1.20, 0.50)}
#: Babbling ranges (deg) of the right arm, ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll (thesis App. A);
#: the left arm's mirror the roll joints.
NAO_RIGHT_BABBLE_DEG = ((-120.0, 120.0), (-95.0, 0.0), (-120.0, 120.0), (0.0, 90.0))
# (axis, lower, upper) per joint in NAO_JOINTS order, as in the MJCF (a test checks that they agree).
_NAO_LIMITS = (
    ((0, 0, 1), -2.0857, 2.0857), ((0, 1, 0), -0.6720, 0.5149),
    ((0, 1, 0), -2.0857, 2.0857), ((0, 0, 1), -0.3142, 1.3265), ((1, 0, 0), -2.0857, 2.0857),
    ((0, 0, 1), -1.5446, -0.0349),
    ((0, 1, 0), -2.0857, 2.0857), ((0, 0, 1), -1.3265, 0.3142), ((1, 0, 0), -2.0857, 2.0857),
    ((0, 0, 1), 0.0349, 1.5446),
)


def nao_babble_deg(arm: str) -> tuple[tuple[float, float], ...]:
    """The thesis' babbling ranges (deg) of `arm`'s 4 joints (roll joints change sign on the left)."""
    if arm == "right":
        return NAO_RIGHT_BABBLE_DEG
    mirror = (False, True, False, True)
    return tuple((-hi, -lo) if m else (lo, hi) for (lo, hi), m in zip(NAO_RIGHT_BABBLE_DEG, mirror))


def _nao() -> RobotSpec:
    joints = tuple(JointSpec(n, tuple(float(a) for a in axis), lo, hi,  # type: ignore[arg-type]
                             HEAD_MAX_SPEED if n in HEAD_JOINTS else ARM_MAX_SPEED)
                   for n, (axis, lo, hi) in zip(NAO_JOINTS, _NAO_LIMITS))
    rest = dict(zip(HEAD_JOINTS, HEAD_START))
    ranges: dict[str, tuple[float, float]] = {j.name: (j.lower, j.upper) for j in joints[:2]}  # the head: limits
    for arm, prefix in (("left", "L"), ("right", "R")):
        rest.update(zip((prefix + s for s in ARM_JOINT_SUFFIXES), NAO_ARM_REST[arm]))
        ranges.update((prefix + s, (math.radians(lo), math.radians(hi)))
                      for s, (lo, hi) in zip(ARM_JOINT_SUFFIXES, nao_babble_deg(arm)))
    return RobotSpec(
        name="nao", joints=joints, actuators=NAO_JOINTS, effector_links=(NAO_HAND_BODIES["left"],
                                                                         NAO_HAND_BODIES["right"]),
        markers=(NAO_HAND_MARKERS["left"], NAO_HAND_MARKERS["right"]), rest=tuple(rest[j] for j in NAO_JOINTS),
        babble_ranges=tuple(ranges[j] for j in NAO_JOINTS), source=f"package:{NAO_MJCF}", camera=NAO_CAMERA,
        head=HEAD_JOINTS, moving_bodies=("LElbow", "LForeArm", "LHand", "RElbow", "RForeArm", "RHand"))


# -- the PUMA 560-like arm (its model: `puma.Puma`, built from the DH table) ---------------------------
#: The PUMA 560-like arm's 6 joints, base to flange (DH joints 1-6).
PUMA_JOINTS = ("PumaWaist", "PumaShoulder", "PumaElbow", "PumaWristRoll", "PumaWristPitch", "PumaFlange")
PUMA_LIMITS_DEG = ((-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266))
PUMA_MARKER = "puma_effector"
PUMA_FLANGE = "PumaFlange"


def _puma() -> RobotSpec:
    joints = tuple(JointSpec(n, (0.0, 0.0, 1.0), math.radians(lo), math.radians(hi), 3.0)
                   for n, (lo, hi) in zip(PUMA_JOINTS, PUMA_LIMITS_DEG))
    return RobotSpec(
        name="puma", joints=joints, actuators=PUMA_JOINTS, effector_links=(PUMA_FLANGE,), markers=(PUMA_MARKER,),
        rest=(0.0, 0.8, -2.4, 0.0, 0.6, 0.0), babble_ranges=tuple((j.lower, j.upper) for j in joints),
        source="dh:puma560 (Corke, mdl_puma560)", moving_bodies=("PumaLink4", "PumaLink6", PUMA_FLANGE))


NAO = _nao()
PUMA = _puma()
#: The built-in robots, by name. A robot loaded from a file is a spec of the same kind, not an entry here.
ROBOTS: MappingProxyType[str, RobotSpec] = MappingProxyType({NAO.name: NAO, PUMA.name: PUMA})


def builtin(name: str) -> RobotSpec:
    """The built-in robot `name` (raises `UsageError` naming the choices)."""
    try:
        return ROBOTS[name]
    except KeyError:
        raise UsageError(f"unknown robot {name!r}: choose one of {', '.join(ROBOTS)}") from None
