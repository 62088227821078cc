"""The named feature sets of DESIGN §5, in one explicit registry (`FEATURE_SETS`).

Every set is computed per frame t of one session from its frames and markers, as a value F(t) with a
validity flag. Conventions (DESIGN §3): M(t-1) is what takes S(t-1) to S(t), so a transition ending at
frame t uses the motor value *at row t*:

- `joint_displacement` = q(t) - q(t-1) (rad/frame), `hand_displacement` = x(t) - x(t-1) (m/frame),
  `hand_velocity` = (x(t) - x(t-1)) * fps (m/s): differences ending at t;
- `joint_velocity` = the joint velocity measured at t (rad/s);
- `arm_targets` = the commanded absolute angles at t-1 (rad);
- a configuration set used as the motor (e.g. `arm_joints` for the body map) is taken at t: the
  configuration that produces S(t).

A value that needs frame t-1 is invalid on the first frame and after a gap. Arm sets use the session's
`arm`; hand sets use the session's `effector` marker; object sets need an `object` marker id.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from sensorimotor.errors import FeatureError

#: The Nao arm joints of the arm sets, per side (``L``/``R`` + suffix), as the Nao's joints are named.
ARM_JOINT_SUFFIXES = ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll")


@dataclass(frozen=True)
class SessionArrays:
    """One session's per-frame arrays (rows sorted by frame).

    Attributes:
        session: the session id.
        frame: (n,) int64 frame indices.
        q, qd, cmd: (n, len(nao_joints)) float64 the Nao's joint position (rad), velocity (rad/s), command (rad);
            NaN where null (width 0 when the dataset has no Nao).
        fps: frames per second.
        arm: "left" / "right" / None.
        markers: marker id -> (n, 3) float64 xyz estimate (torso frame, m), NaN where not detected.
        detected: marker id -> (n,) bool.
        detected_only: whether undetected markers make a row invalid.
        nao_joints: the Nao's joint names (the columns of q, qd, cmd), from dataset.json.
        robot: the session's moving robot (whose effector it follows), if the dataset names it.
        robot_joints: its joint names, from dataset.json; robot_q: (n, len(robot_joints)) its joint positions.
    """

    session: str
    frame: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    cmd: np.ndarray
    fps: float
    arm: str | None
    effector: str | None
    markers: dict[str, np.ndarray]
    detected: dict[str, np.ndarray]
    detected_only: bool = True
    nao_joints: tuple[str, ...] = ()
    robot: str | None = None
    robot_joints: tuple[str, ...] = ()
    robot_q: np.ndarray | None = None

    @property
    def prev_ok(self) -> np.ndarray:
        """(n,) bool: row t-1 is frame(t) - 1 (no gap)."""
        ok = np.zeros(len(self.frame), bool)
        ok[1:] = np.diff(self.frame) == 1
        return ok

    def arm_index(self) -> np.ndarray:
        if self.arm not in ("left", "right"):
            raise FeatureError(f"session {self.session} has no babbling arm (arm={self.arm!r}): the arm feature "
                               "sets need a session with arm 'left' or 'right'")
        side = "L" if self.arm == "left" else "R"
        names = [side + s for s in ARM_JOINT_SUFFIXES]
        missing = [n for n in names if n not in self.nao_joints]
        if missing:
            raise FeatureError(f"session {self.session} has no Nao {self.arm} arm joints ({', '.join(missing)} not "
                               "in the dataset's robots): the arm feature sets are the Nao's; use robot_joints")
        return np.array([self.nao_joints.index(n) for n in names])

    def marker(self, name: str | None, role: str) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) xyz and (n,) validity of marker `name`."""
        if name is None or name not in self.markers:
            raise FeatureError(f"session {self.session} has no {role} marker {name!r}; markers: "
                               f"{', '.join(sorted(self.markers)) or 'none'}")
        xyz = self.markers[name]
        if not self.detected_only:
            return xyz, np.ones(len(xyz), bool)
        return xyz, self.detected[name] & np.isfinite(xyz).all(axis=1)


def _shift(a: np.ndarray) -> np.ndarray:
    """a(t-1) aligned on row t (row 0 filled with NaN / False)."""
    out = np.empty_like(a)
    if a.dtype == bool:
        out[0] = False
    else:
        out[0] = np.nan
    out[1:] = a[:-1]
    return out


Value = tuple[np.ndarray, np.ndarray]


def _hand_xyz(s: SessionArrays, obj: str | None) -> Value:
    return s.marker(s.effector, "effector")


def _arm_joints(s: SessionArrays, obj: str | None) -> Value:
    q = s.q[:, s.arm_index()]
    return q, np.isfinite(q).all(axis=1)


def _robot_joints(s: SessionArrays, obj: str | None) -> Value:
    if s.robot is None or s.robot_q is None or not s.robot_joints:
        raise FeatureError(f"session {s.session} names no moving robot the dataset knows: robot_joints needs one")
    q = s.robot_q
    return q, np.isfinite(q).all(axis=1)


def _hand_xyz_arm_joints(s: SessionArrays, obj: str | None) -> Value:
    (x, vx), (q, vq) = _hand_xyz(s, obj), _arm_joints(s, obj)
    return np.hstack([x, q]), vx & vq


def _arm_targets(s: SessionArrays, obj: str | None) -> Value:
    c = _shift(s.cmd[:, s.arm_index()])
    return c, s.prev_ok & np.isfinite(c).all(axis=1)


def _joint_displacement(s: SessionArrays, obj: str | None) -> Value:
    q, ok = _arm_joints(s, obj)
    return q - _shift(q), ok & _shift(ok) & s.prev_ok


def _joint_velocity(s: SessionArrays, obj: str | None) -> Value:
    v = s.qd[:, s.arm_index()]
    return v, np.isfinite(v).all(axis=1)


def _hand_displacement(s: SessionArrays, obj: str | None) -> Value:
    x, ok = _hand_xyz(s, obj)
    return x - _shift(x), ok & _shift(ok) & s.prev_ok


def _hand_velocity(s: SessionArrays, obj: str | None) -> Value:
    dx, ok = _hand_displacement(s, obj)
    return dx * s.fps, ok


def _hand_object(s: SessionArrays, obj: str | None) -> Value:
    if obj is None:
        raise FeatureError("the hand_object feature sets need object=<marker id> (e.g. object_1)")
    h, vh = _hand_xyz(s, obj)
    o, vo = s.marker(obj, "object")
    r = o - h
    d = np.linalg.norm(r, axis=1)
    ok = vh & vo
    dd = d - _shift(d)
    theta = np.arctan2(r[:, 2], np.linalg.norm(r[:, :2], axis=1))  # latitude
    phi = np.arctan2(r[:, 1], r[:, 0])  # longitude
    return np.column_stack([d, dd, theta, phi]), ok & _shift(ok) & s.prev_ok


def _hand_object_d_arm_joints(s: SessionArrays, obj: str | None) -> Value:
    (ho, v1), (q, v2) = _hand_object(s, obj), _arm_joints(s, obj)
    return np.hstack([ho[:, :2], q]), v1 & v2


@dataclass(frozen=True)
class FeatureSet:
    """A named feature set: per-dimension names and units, and how to compute it per frame."""

    name: str
    names: tuple[str, ...]
    units: tuple[str, ...]
    compute: Callable[[SessionArrays, str | None], Value]
    needs_object: bool = False
    description: str = ""
    #: the names (and width) come from the session's robot in dataset.json, not from the set (`names_for`)
    per_robot: bool = False

    @property
    def dims(self) -> int:
        return len(self.names)

    def names_for(self, s: SessionArrays) -> tuple[str, ...]:
        """Per-dimension names for session `s` (a per-robot set: its robot's joint names)."""
        return s.robot_joints if self.per_robot else self.names


_J = ARM_JOINT_SUFFIXES
_XYZ = ("x", "y", "z")
_HO = ("d", "dd", "theta", "phi")

#: name -> FeatureSet. Read-only.
FEATURE_SETS: MappingProxyType[str, FeatureSet] = MappingProxyType({fs.name: fs for fs in (
    FeatureSet("hand_xyz", _XYZ, ("m",) * 3, _hand_xyz,
               description="effector marker position estimate, torso frame"),
    FeatureSet("arm_joints", _J, ("rad",) * 4, _arm_joints,
               description="the Nao babbling arm's 4 joints, measured"),
    FeatureSet("robot_joints", (), (), _robot_joints, per_robot=True,
               description="the moving robot's joints, measured (its own width and joint names)"),
    FeatureSet("hand_xyz+arm_joints", _XYZ + _J, ("m",) * 3 + ("rad",) * 4, _hand_xyz_arm_joints,
               description="hand_xyz and arm_joints"),
    FeatureSet("arm_targets", _J, ("rad",) * 4, _arm_targets,
               description="the arm's commanded absolute angles at t-1"),
    FeatureSet("joint_displacement", _J, ("rad/frame",) * 4, _joint_displacement,
               description="q(t) - q(t-1) of the arm's joints"),
    FeatureSet("joint_velocity", _J, ("rad/s",) * 4, _joint_velocity,
               description="the arm's joint velocity measured at t"),
    FeatureSet("hand_displacement", _XYZ, ("m/frame",) * 3, _hand_displacement,
               description="x(t) - x(t-1) of the effector"),
    FeatureSet("hand_velocity", _XYZ, ("m/s",) * 3, _hand_velocity,
               description="(x(t) - x(t-1)) * fps of the effector"),
    FeatureSet("hand_object", _HO, ("m", "m/frame", "rad", "rad"), _hand_object, needs_object=True,
               description="object in a hand-centred frame: distance, its change, latitude, longitude"),
    FeatureSet("hand_object_d+arm_joints", _HO[:2] + _J, ("m", "m/frame") + ("rad",) * 4,
               _hand_object_d_arm_joints, needs_object=True,
               description="d, dd and the arm's 4 joints"),
)})


def get_feature_set(name: str) -> FeatureSet:
    """The feature set called `name`.

    Raises:
        FeatureError: unknown name (the message lists the valid sets).
    """
    try:
        return FEATURE_SETS[name]
    except KeyError:
        raise FeatureError(f"unknown feature set {name!r}: valid sets are {', '.join(FEATURE_SETS)}") from None


def marker_ids_needed(names: list[str], effector: str | None, obj: str | None) -> set[str]:
    """The marker ids the given sets read."""
    out: set[str] = set()
    for n in names:
        if n.startswith("hand"):
            out.add(effector or "")
        if get_feature_set(n).needs_object and obj:
            out.add(obj)
    return out - {""}
