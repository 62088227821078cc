"""Motor babbling strategies PR, RW and IRW (thesis 3.1, appendix A; DESIGN §3).

Ranges are the thesis' (given for the right arm, mirrored for the left) clipped to the joint limits,
so the thesis' 665° "max jump" of PR becomes 640.5° here.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.behaviours.behaviour import Action, Setup
from sensorimotor.recorder.behaviours.goal import GoalBabbler
from sensorimotor.recorder.world.nao import HEAD_JOINTS, HEAD_MAX_SPEED, arm_joints, arm_parts
from sensorimotor.recorder.world.parts import ExtensionTool, Part
from sensorimotor.recorder.world.robot_file import FileRobot, watched_robot
from sensorimotor.recorder.world.scene import SceneCamera
from sensorimotor.recorder.robots import NAO_RIGHT_BABBLE_DEG, nao_babble_deg
from sensorimotor.recorder.perception.vision import Observation
from sensorimotor.recorder.world.world import World, _as_slice

STRATEGIES = ("pr", "rw", "irw", "goal")  # goal: goal babbling in hand space (`goal.GoalBabbler`)
#: Babbling ranges (deg) of the right arm, ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll (thesis App. A).
RIGHT_RANGES_DEG = NAO_RIGHT_BABBLE_DEG
DEFAULT_PERIOD_S = {"pr": 1.0, "rw": 0.1, "irw": 0.1, "goal": 0.1}


def check_strategy(strategy: str) -> str:
    if strategy not in STRATEGIES:
        raise UsageError(f"unknown strategy {strategy!r}: choose one of {', '.join(STRATEGIES)}")
    return strategy


def babbling_ranges(arm: str) -> tuple[tuple[float, float], ...]:
    """The thesis ranges (deg) mirrored for `arm` (roll joints change sign on the left; the Nao's `RobotSpec`)."""
    return nao_babble_deg(arm)


@dataclass(frozen=True)
class BabbleParams:
    """Every parameter of a babbling behaviour (recorded in the session metadata).

    Attributes:
        strategy: "pr" (pure random), "rw" (random walk), "irw" (inertial random walk) or "goal" (goal
            babbling: its own parameters are `goal.GoalParams`; period_s and step_deg apply to it too).
        period_s: time between new commands (s); None = the strategy's default (PR 1.0, RW/IRW 0.1).
        step_deg: largest RW/IRW step per joint (deg).
        inertia: IRW fraction of the previous step added to the new one.
        max_speed: servo speed limit (rad/s) of the arm joints.
        ranges_deg: babbling range per arm joint (deg) before clipping to the limits; None = thesis ranges.
        start: initial arm configuration (rad); None = the middle of the clipped ranges.
    """

    strategy: str = "rw"
    period_s: float | None = None
    step_deg: float = 10.0
    inertia: float = 0.5
    max_speed: float = 4.0
    ranges_deg: tuple[tuple[float, float], ...] | None = None
    start: tuple[float, ...] | None = None

    def resolved(self, arm: str | None, lower: np.ndarray, upper: np.ndarray,
                 ranges: np.ndarray | None = None) -> ResolvedBabble:
        """The ranges clipped to the limits `lower`, `upper` (rad): `ranges_deg`, else `ranges` (n, 2) rad, else
        the thesis ranges of the Nao's `arm`."""
        check_strategy(self.strategy)
        if self.ranges_deg:
            ranges = np.radians(np.array(self.ranges_deg, float))
        elif ranges is None:
            ranges = np.radians(np.array(babbling_ranges(arm or ""), float))
        if ranges.shape != (len(lower), 2):
            raise UsageError(f"babbling ranges for {len(ranges)} joints given to {len(lower)} joints")
        lo, hi = np.maximum(ranges[:, 0], lower), np.minimum(ranges[:, 1], upper)
        start = np.array(self.start, float) if self.start is not None else (lo + hi) / 2
        return ResolvedBabble(self, self.period_s or DEFAULT_PERIOD_S[self.strategy], lo, hi, np.clip(start, lo, hi))


@dataclass(frozen=True)
class ResolvedBabble:
    params: BabbleParams
    period_s: float
    lower: np.ndarray
    upper: np.ndarray
    start: np.ndarray = field(repr=False)

    def to_dict(self) -> dict:
        d = asdict(self.params)
        d.update(period_s=self.period_s, lower=self.lower.tolist(), upper=self.upper.tolist(),
                 start=self.start.tolist(), max_jump_deg=float(np.degrees(np.sum(self.upper - self.lower))))
        return d


class Babbler:
    """Produces the arm's position targets (n,) rad; a new one every `period_s` of simulated time."""

    def __init__(self, resolved: ResolvedBabble, rng: np.random.Generator):
        self.r = resolved
        self.rng = rng
        self.target = resolved.start.copy()
        self.prev_step = np.zeros(len(self.target))
        self.next_change = 0.0
        self.step = math.radians(resolved.params.step_deg)

    def update(self, t: float) -> np.ndarray:
        """The target in force at simulated time `t` (s)."""
        # Compare on a grid of periods to avoid drift from adding floats.
        while t + 1e-9 >= self.next_change:
            self.next_change += self.r.period_s
            self.target = self._next()
        return self.target

    def _next(self) -> np.ndarray:
        r, strategy = self.r, self.r.params.strategy
        if strategy == "pr":
            return self.rng.uniform(r.lower, r.upper)
        u = self.rng.uniform(-self.step, self.step, size=len(self.target))
        # np.minimum(np.maximum(...)): np.clip's values (no NaN here) at a fraction of its overhead
        if strategy == "irw":
            u = np.minimum(np.maximum(u + r.params.inertia * self.prev_step, -self.step), self.step)
        new = np.minimum(np.maximum(self.target + u, r.lower), r.upper)
        self.prev_step = new - self.target
        return new


class BabblingBehaviour:
    """Motor babbling PR/RW/IRW as a behaviour: one arm babbles, the other rests, the head tracks the effector.

    Args:
        cfg: a `session.BabbleConfig` (arm, strategy, duration, tool, babble params).
    """

    def __init__(self, cfg: Any):
        self.cfg = cfg
        self.params = BabbleParams(**{**asdict(cfg.babble), "strategy": cfg.strategy})
        self.robot: FileRobot | None = None
        self.camera: SceneCamera | None = None
        if cfg.robot_file is not None:  # a robot from a file, watched by a scene camera
            self.robot, self.camera = watched_robot(cfg)

    def parts(self) -> list[Part]:
        if self.robot is not None and self.camera is not None:
            return [self.robot, self.camera]
        return [ExtensionTool(self.cfg.tool_length)] if self.cfg.tool else []

    def reset(self, world: World, rng: np.random.Generator) -> Setup:
        cfg = self.cfg
        if self.robot is not None:
            return self._reset_file_robot(world, rng)
        arm_idx = np.array([world.index(j) for j in arm_joints(cfg.arm)])
        resolved = self.params.resolved(cfg.arm, world.lower[arm_idx], world.upper[arm_idx])
        self.babbler = self._babbler(resolved, rng, world, cfg.effector)
        self.arm_idx = arm_idx
        self._arm_slot = _as_slice(arm_idx)  # a slice when the joints are contiguous: a cheaper assignment per frame
        q0 = world.rest_pose()
        q0[arm_idx] = resolved.start
        self.targets = q0.copy()
        self._last, self._action = None, Action(self.targets)
        max_speed = np.full(len(world.joints), resolved.params.max_speed)
        max_speed[[world.index(j) for j in HEAD_JOINTS]] = HEAD_MAX_SPEED
        self.fps = cfg.fps
        return Setup(label=cfg.strategy, robot="nao", effector=cfg.effector, arm=cfg.arm, q0=q0,
                     frames=max(1, round(cfg.duration * cfg.fps)), duration_requested=float(cfg.duration),
                     params={"babble": resolved.to_dict(), "tool_length": cfg.tool_length if cfg.tool else None,
                             **self._goal_params()},
                     max_speed=max_speed, moving_bodies=arm_parts(cfg.arm),
                     intro=f"babbling: strategy {cfg.strategy}, {cfg.arm} arm, seed {cfg.seed}, "
                           f"effector {cfg.effector}")

    def _reset_file_robot(self, world: World, rng: np.random.Generator) -> Setup:
        """Every joint of the file's robot babbles over its ranges at its own speed limit."""
        cfg, robot = self.cfg, self.robot
        assert robot is not None and self.camera is not None
        span = world.robot_slice(robot.name)
        idx = np.arange(span.start, span.stop)
        resolved = self.params.resolved(None, world.lower[idx], world.upper[idx], np.array(robot.spec.babble_ranges))
        self.babbler = self._babbler(resolved, rng, world, robot.spec.markers[0])
        self.arm_idx = idx
        self._arm_slot = span
        q0 = world.rest_pose()
        q0[idx] = resolved.start
        self.targets = q0.copy()
        self._last, self._action = None, Action(self.targets)
        self.fps = cfg.fps
        marker = robot.spec.markers[0]
        babble = resolved.to_dict() | {"max_speed": list(robot.spec.max_speed)}
        return Setup(label=cfg.strategy, robot=robot.name, effector=marker, arm=None, q0=q0,
                     frames=max(1, round(cfg.duration * cfg.fps)), duration_requested=float(cfg.duration),
                     params={"babble": babble, "robot_file": robot.describe(), "scene_camera": self.camera.to_dict(),
                             **self._goal_params()},
                     max_speed=world.max_speed(), moving_bodies=(), track_effector=False,
                     vision=self.camera.vision(cfg.vision, robot.workspace),
                     intro=f"babbling: strategy {cfg.strategy}, robot {robot.name} from {robot.describe()['file']}, "
                           f"seed {cfg.seed}, effector {marker}")

    def _babbler(self, resolved: ResolvedBabble, rng: np.random.Generator, world: World,
                 effector: str) -> Babbler | GoalBabbler:
        self.effector_row: int | None = None
        if resolved.params.strategy != "goal":
            return Babbler(resolved, rng)
        self.effector_row = world.marker_ids.index(effector)
        return GoalBabbler(resolved.lower, resolved.upper, resolved.start, resolved.period_s,
                           resolved.params.step_deg, self.cfg.goal.check(), rng,
                           capacity=max(1, round(self.cfg.duration * self.cfg.fps)) + 1)

    def _goal_params(self) -> dict:
        return {"goal": self.cfg.goal.to_dict()} if self.cfg.strategy == "goal" else {}

    def step(self, t: float, frame: int, obs: Observation) -> Action:
        if self.effector_row is not None:  # goal babbling learns from every detection of the effector
            row = self.effector_row
            self.babbler.observe(obs.xyz[row] if obs.detected[row] else None)  # type: ignore[union-attr]
        # frame / fps, not t: the babbler's period grid is compared on the same floats as always.
        target = self.babbler.update(frame / self.fps)
        # A plain babbler's target is a new array when it changes (about once a second): copied into the
        # targets then, and the one Action (holding `targets` itself) returned every frame.
        if target is not self._last or self.effector_row is not None:
            self.targets[self._arm_slot] = target
            self._last = target
        return self._action
