"""Kinesthetic teaching (thesis 4.3.4, Fig. 4.19): the arm's servos are off and a simulated teacher moves the hand.

The teacher's hand is a mocap body welded (softly) to the Nao's hand point. It moves between random reachable
points, resting briefly between movements (`minjerk`): straight minimum-jerk movements with a bell-shaped speed
profile, and, with probability `curved_fraction`, curved ones through a via point timed by the two-thirds power
law, slowing where the path bends most (speed rising with the radius of curvature). Points and paths
are planned at reset: targets are the hand points of random arm configurations in a comfortable range, and a
path is kept only when inverse kinematics reaches every point of it within the joint limits, in front of the
body. Nothing is commanded to the arm (`/robot/joint_command` is empty); the other arm rests on its servos and
the head keeps the hand marker centred, as in babbling. Every movement is a labelled segment: action
"straight" or "curved", episode = the movement's index.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import ClassVar

import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.behaviour import Action, Event, Setup, StepDrive
from sensorimotor.recorder.gaze import GazeConfig
from sensorimotor.recorder.ik import SiteIK
from sensorimotor.recorder.minjerk import Path, SampledPath, straight
from sensorimotor.recorder.minjerk import curved as curved_path
from sensorimotor.recorder.nao import HAND_BODIES, HAND_MARKERS, HAND_POINT, arm_joints, arm_parts, check_arm
from sensorimotor.recorder.parts import MocapHand, Part
from sensorimotor.recorder.robot_file import FileRobot, check_robot_options, watched_robot
from sensorimotor.recorder.scene import SceneCamera
from sensorimotor.recorder.vision import Observation, VisionConfig
from sensorimotor.recorder.world import World

TEACHER = "teacher_hand"
#: Comfortable arm configurations the teacher's targets are drawn from (deg, right arm; mirrored for the left).
RIGHT_COMFORT_DEG = ((-25.0, 65.0), (-50.0, -3.0), (20.0, 100.0), (20.0, 80.0))


def comfort_ranges(arm: str) -> np.ndarray:
    """(4, 2) rad: the comfortable range of each arm joint (roll and yaw change sign on the left)."""
    r = np.radians(np.array(RIGHT_COMFORT_DEG))
    if arm == "left":
        r[1:] = -r[1:, ::-1]
    return r


@dataclass(frozen=True)
class TeachParams:
    """Every parameter of the simulated teacher (recorded in the session metadata).

    Attributes:
        curved_fraction: share of movements that pass through a via point.
        distance: (min, max) m between a movement's start and end.
        via_offset: (min, max) distance of the via point from the chord's midpoint, across the chord, as a share
            of the chord's length.
        speed: mean hand speed (m/s) that sets a movement's duration (path length / speed), within `duration`.
        duration: (min, max) s of one movement.
        pause: (min, max) s of rest between movements.
        start_hold: s at rest before the first movement.
        grip_solref: the weld's (time constant s, damping ratio).
        grip_torquescale: how firmly the grip also turns the hand (0: position only). The teacher holds the hand
            with its marker toward the Nao's head, as a person showing the robot its hand would.
        min_x: m, every path point stays this far in front of the torso origin.
        reach_tol: m, the largest IK error accepted on a path point.
        limit_margin: rad, every path point is reached this far inside the joint limits (a fully stretched
            elbow would jam against its stop and then snap).
    """

    curved_fraction: float = 0.4
    distance: tuple[float, float] = (0.05, 0.12)
    via_offset: tuple[float, float] = (0.25, 0.4)
    speed: float = 0.09
    duration: tuple[float, float] = (0.8, 1.8)
    pause: tuple[float, float] = (0.3, 0.6)
    start_hold: float = 0.6
    grip_solref: tuple[float, float] = (0.02, 1.0)
    grip_torquescale: float = 0.1
    min_x: float = 0.08
    reach_tol: float = 0.002
    limit_margin: float = 0.12


@dataclass(frozen=True)
class TeachConfig:
    """A kinesthetic-teaching session (`sensorimotor record teach`).

    Attributes:
        arm: the arm the teacher moves; duration: simulated s; seed: of every random choice.
        robot_file, effector_link, camera_pos, camera_target, camera_fov: a robot from a file instead of the
            Nao, as in `session.BabbleConfig`: the teacher moves its effector link, targets drawn from its
            babbling ranges, and a scene camera watches.
    """

    kind: ClassVar[str] = "teach"
    arm: str = "left"
    duration: float = 60.0
    seed: int = 0
    fps: int = 25
    timestep: float = 0.002
    tool: bool = False
    teach: TeachParams = field(default_factory=TeachParams)
    vision: VisionConfig = field(default_factory=VisionConfig)
    gaze: GazeConfig = field(default_factory=GazeConfig)
    robot_file: str | None = None
    effector_link: str | None = None
    camera_pos: tuple[float, float, float] | None = None
    camera_target: tuple[float, float, float] | None = None
    camera_fov: float | None = None

    def validate(self) -> TeachConfig:
        check_arm(self.arm)
        check_robot_options(self)
        if not (isinstance(self.duration, (int, float)) and math.isfinite(self.duration) and self.duration > 0):
            raise UsageError(f"invalid duration {self.duration!r}: it must be a positive number of seconds")
        if not 0.0 <= self.teach.curved_fraction <= 1.0:
            raise UsageError(f"invalid curved fraction {self.teach.curved_fraction}: use 0 to 1")
        return self


@dataclass(frozen=True)
class Movement:
    """One planned movement: frames [start, start + frames), its path, whether it is curved, and the hand's
    planned orientation at each of its frames ((frames + 1, 4) wxyz)."""

    start: int
    frames: int
    path: Path | SampledPath
    curved: bool
    quats: np.ndarray


class TeachingBehaviour:
    """The simulated teacher (see the module docstring)."""

    #: Set by the frame loop to its stop flag: planning ends at once on Ctrl-C/SIGTERM (the session then ends too).
    stop: Callable[[], bool] | None = None

    def __init__(self, cfg: TeachConfig):
        self.cfg = cfg
        self.p = cfg.teach
        self.robot: FileRobot | None = None
        self.camera: SceneCamera | None = None
        if cfg.robot_file is not None:
            self.robot, self.camera = watched_robot(cfg)

    def parts(self) -> list[Part]:
        if self.robot is not None and self.camera is not None:
            grip = MocapHand(TEACHER, weld_body=self.robot.spec.effector_links[0], anchor=self.robot.marker_pos,
                             solref=self.p.grip_solref, torquescale=self._file_torquescale())
            return [self.robot, self.camera, grip]
        return [MocapHand(TEACHER, weld_body=HAND_BODIES[self.cfg.arm], anchor=HAND_POINT,
                          solref=self.p.grip_solref, torquescale=self.p.grip_torquescale)]

    def _file_torquescale(self) -> float:
        """How firmly the teacher turns a file robot's link: fully when the arm has 6 joints or more (else its
        null space drifts, unheld, into the joint limits: a compliant arm has nothing else holding it)."""
        assert self.robot is not None
        return 1.0 if len(self.robot.spec.joints) >= 6 else self.p.grip_torquescale

    # -- planning ---------------------------------------------------------------------------------
    def _solve(self, ik: SiteIK, q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float]:
        """IK for the hand point `p`, the marker turned toward the camera as far as the arm allows."""
        toward = self._camera - p
        q, _ = ik.solve(p, q, axis=toward / np.linalg.norm(toward), iters=40)
        return ik.solve(p, q, iters=30)  # then the position exactly, from that orientation

    def _follow(self, ik: SiteIK, q: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Hand orientations (n, 4) along `points` (n, 3) and the last IK solution, or None when a point is out of
        reach or behind the limits of the workspace."""
        side = 1.0 if self.cfg.arm == "left" else -1.0
        quats = np.empty((len(points), 4))
        for i, p in enumerate(points):
            if self.robot is None and (p[0] < self.p.min_x or side * p[1] < 0.0):  # the Nao's: in front, its side
                return None
            q, err = self._solve(ik, q, p)
            margin = self.p.limit_margin
            if err > self.p.reach_tol or np.any(q < ik.lower + margin) or np.any(q > ik.upper - margin):
                return None
            quats[i] = ik.d.xquat[self._hand_body]
        return quats, q

    def _plan(self, ik: SiteIK, rng: np.random.Generator, frames: int) -> tuple[np.ndarray, np.ndarray, list]:
        p, fps = self.p, self.cfg.fps
        lo, hi = (comfort_ranges(self.cfg.arm) if self.robot is None else np.array(self.robot.spec.babble_ranges)).T
        for _ in range(1000):  # a start configuration whose hand is in front of the body
            q = rng.uniform(lo, hi)
            a = ik.forward(q)[0]
            if self.robot is not None or a[0] >= p.min_x + 0.02:
                break
        else:
            raise UsageError("no reachable start point for the teacher")
        q, _ = self._solve(ik, q, a)
        q_start, start = q.copy(), a.copy()
        self._start_quat = ik.d.xquat[self._hand_body].copy()
        movements: list[Movement] = []
        frame = round(p.start_hold * fps)
        while frame < frames and not (self.stop is not None and self.stop()):  # Ctrl-C: the plan so far
            for _ in range(200):
                b = ik.forward(rng.uniform(lo, hi))[0]
                dist = float(np.linalg.norm(b - a))
                if not p.distance[0] <= dist <= p.distance[1]:
                    continue
                is_curved = bool(rng.random() < p.curved_fraction)
                if is_curved:
                    chord = (b - a) / dist
                    across = np.cross(chord, rng.standard_normal(3))
                    across /= np.linalg.norm(across)
                    v = (a + b) / 2 + across * dist * rng.uniform(*p.via_offset)
                    length = np.linalg.norm(v - a) + np.linalg.norm(b - v)
                else:
                    length = dist
                n = max(2, round(min(max(length / p.speed, p.duration[0]), p.duration[1]) * fps))
                path = curved_path(a, v, b, n / fps) if is_curved else straight(a, b, n / fps)
                planned = self._follow(ik, q, path.position(np.arange(n + 1) / fps))
                if planned is not None:
                    break
            else:
                raise UsageError("the teacher found no reachable movement (try another seed)")
            quats, q = planned
            movements.append(Movement(frame, n, path, is_curved, quats))
            a = b
            frame += n + round(rng.uniform(*p.pause) * fps)
        return q_start, start, movements

    def reset(self, world: World, rng: np.random.Generator) -> Setup:
        cfg = self.cfg
        if self.robot is None:
            joints, marker, link = arm_joints(cfg.arm), HAND_MARKERS[cfg.arm], HAND_BODIES[cfg.arm]
        else:  # the file robot: all its joints are compliant, the teacher holds its effector link
            spec = self.robot.spec
            joints, marker, link = spec.joint_names, spec.markers[0], spec.effector_links[0]
        idx = np.array([world.index(j) for j in joints])
        base = world.model.qpos0.copy()
        base[np.asarray(range(world.model.nq))[world.joint_qpos]] = world.rest_pose()
        ik = SiteIK(world.model, marker, joints, base_q=base)
        self._hand_body = world.body(link)
        world.set_pose(world.rest_pose())
        self._camera = world.data.cam_xpos[world.camera].copy()  # where the head looks from, at rest
        frames = max(1, round(cfg.duration * cfg.fps))
        q_start, start, self.movements = self._plan(ik, rng, frames)
        self.steps = round(1 / (cfg.fps * cfg.timestep))
        self.dt = cfg.timestep
        self.mocap = world.mocap[TEACHER]
        world.data.mocap_pos[self.mocap] = start
        world.data.mocap_quat[self.mocap] = self._start_quat
        world.set_compliant(joints)
        self._hold = start
        self._hold_quat = self._start_quat
        self._next = 0  # index of the next movement to start
        self._current: Movement | None = None
        q0 = world.rest_pose()
        q0[idx] = q_start
        params = {"teach": asdict(self.p), "movements": len(self.movements),
                  "curved": sum(m.curved for m in self.movements)}
        if self.robot is not None and self.camera is not None:
            params |= {"robot_file": self.robot.describe(), "scene_camera": self.camera.to_dict(),
                       "grip_torquescale": self._file_torquescale()}
            return Setup(label="min-jerk", robot=self.robot.name, effector=marker, arm=None, q0=q0, frames=frames,
                         duration_requested=float(cfg.duration), params=params, moving_bodies=(),
                         track_effector=False, vision=self.camera.vision(cfg.vision, self.robot.workspace),
                         intro=f"kinesthetic teaching: robot {self.robot.name}, {len(self.movements)} movements "
                               f"({params['curved']} curved), seed {cfg.seed}")
        return Setup(label="min-jerk", robot="nao", effector=HAND_MARKERS[cfg.arm], arm=cfg.arm, q0=q0,
                     frames=frames, duration_requested=float(cfg.duration), params=params,
                     moving_bodies=arm_parts(cfg.arm),
                     intro=f"kinesthetic teaching: {cfg.arm} arm, {len(self.movements)} movements "
                           f"({params['curved']} curved), seed {cfg.seed}")

    def step(self, t: float, frame: int, obs: Observation) -> Action:
        events = []
        cur = self._current
        if cur is not None and frame >= cur.start + cur.frames:
            events.append(Event("end", "curved" if cur.curved else "straight", "", self.movements.index(cur)))
            self._hold = cur.path.position(np.array([cur.path.duration]))[0]
            self._hold_quat = cur.quats[-1]
            self._current = cur = None
        if cur is None and self._next < len(self.movements) and frame >= self.movements[self._next].start:
            cur = self._current = self.movements[self._next]
            events.append(Event("start", "curved" if cur.curved else "straight", "", self._next))
            self._next += 1
        if cur is None:
            pos = np.broadcast_to(self._hold, (self.steps, 3))
            quat = np.broadcast_to(self._hold_quat, (self.steps, 4))
        else:
            local = (frame - cur.start) / self.cfg.fps + self.dt * np.arange(1, self.steps + 1)
            pos = cur.path.position(local)
            # orientation: the planned one of the frame this step leads to (it turns slowly)
            quat = np.broadcast_to(cur.quats[min(frame - cur.start + 1, cur.frames)], (self.steps, 4))
        return Action(None, events, StepDrive(mocap_pos=pos[:, None, :], mocap_quat=quat[:, None, :],
                                              mocap=(self.mocap,)))
