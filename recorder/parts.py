"""A world is composed from parts with `mujoco.MjSpec` (dm_control's physics/task split: parts make the
physics, a `Behaviour` is the task).

A world's base is an `Arena`: the Nao (its MJCF holds the scene and the head camera its sessions look
through) or a robot loaded from a file (`robot_file.FileRobot`, watched by a `SceneCamera`). Other parts add
themselves to its spec: robots (`puma.Puma`), the extension tool, a mocap hand (the teacher's or a
demonstrator's), objects, a scene camera. `compose` returns the MJCF text of the whole world; a world of the
Nao alone is the Nao's own file, byte for byte (so its sha256, and every recording of it, stay what they were).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import mujoco

from sensorimotor.errors import UsageError
from sensorimotor.recorder.robots import RobotSpec

#: Geom group of parts that are drawn but never occlude a marker (the teacher's hand): vision's rays skip it.
INVISIBLE_GROUP = 3


@runtime_checkable
class Part(Protocol):
    """Something a world is made of."""

    name: str

    def add_to(self, spec: mujoco.MjSpec) -> None:
        """Add the part's bodies, joints, actuators, sites and constraints to the world's spec."""


@runtime_checkable
class Arena(Protocol):
    """The base of a world: the part whose MJCF holds the scene (floor, light) that the other parts are added to.

    The Nao is an arena (its file holds the scene and its head camera); a robot from a file is one too (its
    model with a floor and a light added), and is then watched by a `SceneCamera` part.
    """

    name: str

    def base_mjcf(self) -> str:
        """The arena's own MJCF text."""


@dataclass(frozen=True)
class RobotPart:
    """A robot in a world: its `RobotSpec` (the facts the frame loop and the log need) as a part.

    A robot that is an arena (the Nao, a robot from a file) is the world's base and cannot be added to another
    world; other robots (`puma.Puma`) add their bodies to the arena's spec.
    """

    spec: RobotSpec

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def joints(self) -> tuple[str, ...]:
        """Its joints, in the order of the joint vectors; each has a position actuator of the same name."""
        return self.spec.joint_names

    @property
    def markers(self) -> tuple[str, ...]:
        return self.spec.markers

    @property
    def camera(self) -> str | None:
        return self.spec.camera

    @property
    def rest(self) -> tuple[float, ...]:
        return self.spec.rest

    @property
    def max_speed(self) -> tuple[float, ...]:
        return self.spec.max_speed

    @property
    def moving_bodies(self) -> tuple[str, ...]:
        return self.spec.moving_bodies

    def add_to(self, spec: mujoco.MjSpec) -> None:
        raise UsageError(f"robot {self.name!r} is the world's base: it cannot be added to another world")


@dataclass(frozen=True)
class ExtensionTool:
    """A stick held by the left hand (thesis 4.3.2): along the hand's x axis from the hand point, with the marker
    `tool_tip` at its far end, a plate across the stick facing back along it towards the hand. (A plate facing
    the hand's +z like the hand marker is almost never seen: 20 cm further out, the ray from the head grazes
    it beyond the 75° facing limit.)"""

    length: float
    hand_body: str = "LHand"
    hand_point: tuple[float, float, float] = (0.05775, 0.0, -0.01231)
    marker: str = "tool_tip"
    marker_quat: tuple[float, float, float, float] = (0.5**0.5, 0.0, -(0.5**0.5), 0.0)  # +z onto -x
    name: str = "tool"

    def add_to(self, spec: mujoco.MjSpec) -> None:
        if not 0.02 <= self.length <= 1.0:
            raise UsageError(f"tool length {self.length} m is out of range: use 0.02 to 1.0 m")
        stick = spec.body(self.hand_body).add_body(name="LTool", pos=list(self.hand_point))
        stick.add_geom(name="LTool", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, self.length, 0, 0],
                       size=[0.006, 0, 0], rgba=[0.55, 0.35, 0.2, 1], mass=0.03)
        stick.add_site(name=self.marker, pos=[self.length, 0, 0], quat=list(self.marker_quat),
                       type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.012, 0.012, 0.001], rgba=[1, 0.2, 0.2, 1])


@dataclass(frozen=True)
class MocapHand:
    """A hand moved by the session, not by physics (a mocap body): the kinesthetic teacher's, a demonstrator's.

    When `weld_body` is given, a soft weld pulls that body's point `anchor` (in its frame) onto the mocap
    hand's origin: the teacher's grip. `torquescale` 0 welds the position only (a 4-joint arm cannot follow
    an arbitrary orientation); `solref` (time constant s, damping ratio) sets how firmly.
    """

    name: str
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    weld_body: str | None = None
    anchor: tuple[float, float, float] = (0.0, 0.0, 0.0)
    solref: tuple[float, float] = (0.02, 1.0)
    torquescale: float = 0.0
    marker: str | None = None
    radius: float = 0.018

    def add_to(self, spec: mujoco.MjSpec) -> None:
        hand = spec.worldbody.add_body(name=self.name, pos=list(self.pos), mocap=True)
        # Drawn (replay, URDF) but in a group vision's rays skip: the grip must not hide the hand marker.
        hand.add_geom(name=self.name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[self.radius, 0, 0],
                      rgba=[0.95, 0.75, 0.6, 0.5], contype=0, conaffinity=0, group=INVISIBLE_GROUP)
        if self.marker:
            hand.add_site(name=self.marker, type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.012, 0.012, 0.001],
                          rgba=[1, 0.2, 0.2, 1])
        if self.weld_body:
            # data: anchor (3, in body2), relpose pos (3) and quat (4): body2's anchor is pulled onto body1's origin.
            spec.add_equality(name=f"{self.name}_grip", type=mujoco.mjtEq.mjEQ_WELD, name1=self.name,
                              name2=self.weld_body, objtype=mujoco.mjtObj.mjOBJ_BODY,
                              data=[*self.anchor, 0, 0, 0, 1, 0, 0, 0, self.torquescale, 0],
                              solref=list(self.solref))


def compose(arena: Arena, parts: Sequence[Part] = ()) -> str:
    """MJCF text of `arena`'s world with `parts` added (the arena's own file when there are none)."""
    if not parts:
        return arena.base_mjcf()
    spec = mujoco.MjSpec.from_string(arena.base_mjcf())
    names = [p.name for p in parts]
    if len(set(names)) != len(names):
        raise UsageError(f"a world holds each part once; got {', '.join(names)}")
    for part in parts:
        part.add_to(spec)
    spec.compile()
    return spec.to_xml()
