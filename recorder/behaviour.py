"""What a session does, frame by frame: the `Behaviour` protocol and the values it exchanges with the frame loop.

A behaviour is the task in dm_control's physics/task split. It names the parts its world needs, is reset with
the compiled world and the session's seeded generator (returning its `Setup`: start pose, frame count,
effector, parameters), and then, at each frame, from the simulated time and what the Nao's camera observes,
returns an `Action`: the joint targets it sends to the servos (or None: it commands nothing, e.g. the arm is
compliant during kinesthetic teaching), segment events, and optionally what moves kinematically during the
next frame's physics steps (a mocap hand, a kinematically driven robot) and what is carried (`Carry`: an
object held by a hand).

Behaviours never read ground truth to decide (the observation's `xyz_true` is for evaluation only).
Kinds are registered in `registry.BEHAVIOURS` (one explicit dict).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.gaze import GazeConfig
from sensorimotor.recorder.parts import Part
from sensorimotor.recorder.vision import Observation, VisionConfig
from sensorimotor.recorder.world import World


@dataclass(frozen=True)
class Event:
    """A segment boundary on `/session/events`: "start" or "end" of an action (on a target, in an episode)."""

    event: str
    action: str
    target: str = ""
    episode: int = 0


@dataclass
class StepDrive:
    """What moves kinematically during the next frame's physics steps (one row per step).

    Attributes:
        mocap_pos: (steps, k, 3) m, positions of the mocap bodies `mocap` (world frame); mocap_quat:
            (steps, k, 4) wxyz, their orientations (None: unchanged).
        mocap: indices of those bodies (rows of `data.mocap_pos`).
        qpos, qvel: (steps, n) rad and rad/s of the joints at world joint positions `joints`, set before each step.
        joints: (n,) positions in `World.joints`.
    """

    mocap_pos: np.ndarray | None = None
    mocap_quat: np.ndarray | None = None
    mocap: Sequence[int] = ()
    qpos: np.ndarray | None = None
    qvel: np.ndarray | None = None
    joints: Sequence[int] = ()


@dataclass(frozen=True)
class Carry:
    """A mocap body held by a hand: after the frame's physics it is put at the site's position plus `offset`
    (world frame; its orientation is kept, as a carried object is held level), so the next frame observes it
    where the hand took it.

    Attributes:
        mocap: the body's row of `data.mocap_pos`; site: the id of the site that carries it (a hand marker);
        offset: (3,) m, body position minus site position, fixed while carried.
    """

    mocap: int
    site: int
    offset: tuple[float, float, float]


@dataclass
class Action:
    """A behaviour's output for one frame.

    Attributes:
        targets: (J,) rad, position targets for every joint of the world (logged on `/robot/joint_command`),
            or None when the behaviour commands nothing (the servos hold their last setpoints; the command
            topic is empty).
        events: segment events at this frame (logged before the frame).
        drive: kinematic motion during the next frame's physics steps, or None.
        carry: bodies carried by a hand through the next frame's physics.
    """

    targets: np.ndarray | None
    events: Sequence[Event] = ()
    drive: StepDrive | None = None
    carry: Sequence[Carry] = ()


@dataclass(frozen=True)
class Setup:
    """What a behaviour decides at reset.

    Attributes:
        label: the behaviour within its kind (metadata `behaviour`, e.g. the babbling strategy).
        robot: the robot whose effector the session follows; effector: its marker id; arm: the Nao arm or None.
        q0: (J,) rad, the start pose.
        frames: frames to record.
        params: every parameter that shaped the session (metadata `params`, JSON).
        max_speed: (J,) rad/s, the servos' speed limits (None: each robot's own).
        moving_bodies: bodies whose motion the gaze's search may see (None: the effector robot's).
        track_effector: the head keeps the effector marker centred (thesis 3.1).
        duration_requested: simulated s asked for (None: frames / fps).
        intro: the first `/log` line.
        vision: the detector's parameters when the behaviour's camera needs its own (a scene camera's field of
            view and range; None: the config's).
    """

    label: str
    robot: str
    effector: str
    arm: str | None
    q0: np.ndarray
    frames: int
    params: dict[str, Any] = field(default_factory=dict)
    max_speed: np.ndarray | None = None
    moving_bodies: tuple[str, ...] | None = None
    track_effector: bool = True
    duration_requested: float | None = None
    intro: str = ""
    vision: VisionConfig | None = None


def check_clock(fps: int, timestep: float) -> int:
    """Physics steps per frame; raises UsageError when `fps` does not divide into whole steps."""
    if not 1 <= fps <= 500:
        raise UsageError(f"invalid fps {fps}: use 1 to 500")
    steps = round(1 / (fps * timestep))
    if steps < 1 or abs(steps * fps * timestep - 1) > 1e-9:
        raise UsageError(f"fps {fps} does not divide into whole physics steps of {timestep} s")
    return steps


class SessionConfig(Protocol):
    """What every session kind's config has (each kind's config dataclass adds its own fields)."""

    kind: ClassVar[str]
    seed: int
    fps: int
    timestep: float
    tool: bool
    vision: VisionConfig
    gaze: GazeConfig

    def validate(self) -> SessionConfig: ...


class Behaviour(Protocol):
    """A session kind's behaviour (see the module docstring)."""

    def parts(self) -> Sequence[Part]:
        """The parts its world needs besides the Nao (robots, tool, mocap hands, objects)."""

    def reset(self, world: World, rng: np.random.Generator) -> Setup:
        """Prepare for a session in `world`; every random choice from `rng`."""

    def step(self, t: float, frame: int, obs: Observation) -> Action:
        """The action at simulated time `t` (s) of frame `frame`, from what the camera observes."""
