"""Test trajectories for self-other distinction (thesis 4.3.4, Figs. 4.16-4.18): back-and-forth hand movements
along x, with the same amplitude and centre in the Nao's torso frame, by the Nao itself or by a PUMA 560.

- `nao`: the Nao's own servo controller moves its arm: at each stroke the servos get the arm configuration of
  the other end of the path and move there no faster than their speed limit (the same servo model its
  babbling data came from), then hold it until the next stroke. Its own speed profile.
- `puma`: a PUMA 560-like arm (`puma.Puma`, published DH parameters, full size) stands in front of the Nao;
  its effector marker moves along the same path in constant-velocity strokes (thesis Fig. 4.17), its
  controller tracking the straight line exactly (the arm is driven kinematically along inverse-kinematics
  solutions computed at reset), the marker turned toward the Nao's head.

The end points are centre ± amplitude along x. For the Nao they are reached by calibration: inverse kinematics,
then a few rounds of letting the servos settle (gravity sags the arm) and correcting the target by the error,
so the settled hand is within 1 mm of each end. In both cases the head tracks the effector. Every stroke is a
labelled segment: action "forward" (+x) or "back", episode = the cycle.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import ClassVar

import mujoco
import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.behaviours.behaviour import Action, Event, Setup, StepDrive
from sensorimotor.recorder.perception.gaze import GazeConfig
from sensorimotor.recorder.world.ik import SiteIK
from sensorimotor.recorder.world.nao import HAND_MARKERS, HEAD_JOINTS, HEAD_MAX_SPEED, arm_joints, arm_parts, check_arm
from sensorimotor.recorder.world.parts import Part
from sensorimotor.recorder.world.puma import MARKER as PUMA_MARKER
from sensorimotor.recorder.world.puma import Puma
from sensorimotor.recorder.world.robot_file import FileRobot, check_robot_options, watched_robot
from sensorimotor.recorder.robots import builtin
from sensorimotor.recorder.world.scene import SceneCamera
from sensorimotor.recorder.perception.vision import Camera, Observation, VisionConfig
from sensorimotor.recorder.world.world import World

PATTERNS = ("back-and-forth",)


@dataclass(frozen=True)
class TrajectoryParams:
    """Every parameter of the test trajectories (recorded in the session metadata).

    Attributes:
        centre: (3,) m, the path's centre in the torso frame, for the left arm (y mirrored for the right).
        amplitude: m, half the stroke: the ends are centre ± amplitude along x.
        stroke: s per stroke (half a cycle).
        settle: s at the back end before the first stroke.
        nao_max_speed: rad/s, the Nao servos' speed limit in its own back and forth.
        puma_base: (3,) m, the PUMA's shoulder (DH frame 0) in the torso frame, for the left arm (y mirrored).
        puma_scale: the PUMA's length scale (1 = published size: its path fits the Nao's at full size).
        puma_move: the share of each stroke the PUMA moves (then it holds the end until the next stroke).
        puma_ramp: the share of that motion it accelerates, and again decelerates (a trapezoidal speed profile;
            0 = constant velocity, at most 0.5 = triangular). With `puma_move` it sets the mean and the peak
            speed apart (`sensorimotor.experiments.self_other` matches both to the Nao's).
    """

    centre: tuple[float, float, float] = (0.15, 0.11, 0.0)
    amplitude: float = 0.03
    stroke: float = 1.2
    settle: float = 0.8
    nao_max_speed: float = 1.0
    puma_base: tuple[float, float, float] = (0.75, 0.6, -0.1)
    puma_scale: float = 1.0
    puma_move: float = 1.0
    puma_ramp: float = 0.0


@dataclass(frozen=True)
class TrajectoryConfig:
    """A test-trajectory session (`sensorimotor record trajectory`).

    Attributes:
        robot: "nao" or "puma", who moves; pattern: "back-and-forth"; cycles: back-and-forth cycles (>= 1);
        arm: the Nao arm whose path it is (and that moves when robot is "nao").
        robot_file, effector_link, camera_pos, camera_target, camera_fov: a robot from a file moves instead, as
            in `session.BabbleConfig`: its own servos take its effector back and forth along x (amplitude and
            stroke as for the Nao) around a centre found in its workspace (`TrajectoryBehaviour._file_centre`),
            watched by a scene camera.
    """

    kind: ClassVar[str] = "trajectory"
    robot: str = "nao"
    pattern: str = "back-and-forth"
    cycles: int = 3
    arm: str = "left"
    seed: int = 0
    fps: int = 25
    timestep: float = 0.002
    tool: bool = False
    trajectory: TrajectoryParams = field(default_factory=TrajectoryParams)
    vision: VisionConfig = field(default_factory=VisionConfig)
    gaze: GazeConfig = field(default_factory=GazeConfig)
    robot_file: str | None = None
    effector_link: str | None = None
    camera_pos: tuple[float, float, float] | None = None
    camera_target: tuple[float, float, float] | None = None
    camera_fov: float | None = None

    def validate(self) -> TrajectoryConfig:
        builtin(self.robot)  # one of the registry's robots (the message lists them)
        check_robot_options(self)
        if self.robot_file is not None and self.robot != "nao":
            raise UsageError(f"--robot {self.robot} and --robot-file: give one of them (the robot that moves)")
        if self.pattern not in PATTERNS:
            raise UsageError(f"unknown pattern {self.pattern!r}: choose one of {', '.join(PATTERNS)}")
        if isinstance(self.cycles, bool) or not isinstance(self.cycles, int) or self.cycles < 1:
            raise UsageError(f"invalid cycles {self.cycles!r}: it must be a whole number of at least 1")
        check_arm(self.arm)
        p = self.trajectory
        if not (0.005 <= p.amplitude <= 0.1 and p.stroke > 0 and p.settle >= 0):
            raise UsageError(f"invalid trajectory: amplitude {p.amplitude} m (use 0.005 to 0.1), stroke {p.stroke} s")
        if not (0.05 <= p.puma_move <= 1.0 and 0.0 <= p.puma_ramp <= 0.5):
            raise UsageError(f"invalid trajectory: puma_move {p.puma_move} (use 0.05 to 1), puma_ramp {p.puma_ramp} "
                             "(use 0 to 0.5)")
        return self

    @property
    def frames(self) -> int:
        """Frames recorded: the settling, every stroke, and the last stroke's arrival."""
        p = self.trajectory
        return round(p.settle * self.fps) + 2 * self.cycles * max(1, round(p.stroke * self.fps)) + 1


def stroke_profile(tau: float, move: float = 1.0, ramp: float = 0.0) -> float:
    """The share (0..1) of a stroke's path covered at `tau` (0..1) of the stroke time: moving for the first
    `move` of it with a trapezoidal speed profile (accelerating for `ramp` of the motion, cruising, decelerating
    for `ramp`), then holding. The cruise (peak) speed is 1 / (move (1 - ramp)) path per stroke time, the mean
    over the motion 1 / move."""
    t = min(max(tau / move, 0.0), 1.0)
    if ramp <= 0:
        return t
    vmax = 1.0 / (1.0 - ramp)
    if t < ramp:
        return vmax * t * t / (2 * ramp)
    if t <= 1 - ramp:
        return vmax * (t - ramp / 2)
    return 1.0 - vmax * (1 - t) ** 2 / (2 * ramp)


def _mirror(v: tuple[float, float, float], arm: str) -> np.ndarray:
    out = np.array(v, float)
    if arm == "right":
        out[1] = -out[1]
    return out


class TrajectoryBehaviour:
    """The back-and-forth test trajectories (see the module docstring)."""

    def __init__(self, cfg: TrajectoryConfig):
        self.cfg = cfg
        self.p = cfg.trajectory
        base = _mirror(self.p.puma_base, cfg.arm)
        aim = _mirror(self.p.centre, cfg.arm) - base
        self.puma = Puma(base=tuple(base), yaw=math.atan2(aim[1], aim[0]), scale=self.p.puma_scale)
        self.robot: FileRobot | None = None
        self.camera: SceneCamera | None = None
        if cfg.robot_file is not None:
            self.robot, self.camera = watched_robot(cfg)

    def parts(self) -> list[Part]:
        if self.robot is not None and self.camera is not None:
            return [self.robot, self.camera]
        return [self.puma] if self.cfg.robot == "puma" else []

    # -- timeline -----------------------------------------------------------------------------------
    def _timeline(self) -> None:
        fps = self.cfg.fps
        self.settle_frames = round(self.p.settle * fps)
        self.stroke_frames = max(1, round(self.p.stroke * fps))
        self.frames = self.cfg.frames  # the last frame shows the arrival of the last stroke

    def _stroke(self, frame: int) -> tuple[int, int] | None:
        """(stroke index, frame within it) or None before the first / after the last stroke."""
        k, r = divmod(frame - self.settle_frames, self.stroke_frames)
        if frame < self.settle_frames or k >= 2 * self.cfg.cycles:
            return None
        return k, r

    def reset(self, world: World, rng: np.random.Generator) -> Setup:
        cfg, p = self.cfg, self.p
        self._timeline()
        if self.robot is not None:
            return self._reset_file_robot(world, rng)
        centre = _mirror(p.centre, cfg.arm)
        self.back = centre - [p.amplitude, 0, 0]
        self.front = centre + [p.amplitude, 0, 0]
        world.set_pose(world.rest_pose())
        self._camera = world.data.cam_xpos[world.camera].copy()
        q0 = world.rest_pose()
        params = {"trajectory": asdict(p), "pattern": cfg.pattern, "cycles": cfg.cycles, "path_arm": cfg.arm,
                  "ends": {"back": self.back.tolist(), "front": self.front.tolist()}}
        if cfg.robot == "nao":
            self.arm_idx = np.array([world.index(j) for j in arm_joints(cfg.arm)])
            start = np.array([0.3, 0.3, -1.2, -1.0]) * (1.0 if cfg.arm == "left" else np.array([1, -1, -1, -1]))
            q_back, q_front, settled = self._calibrate(world, HAND_MARKERS[cfg.arm], arm_joints(cfg.arm), start,
                                                       centre)
            self.q_ends = (q_back, q_front)
            q0[self.arm_idx] = q_back
            params["settled_ends"] = {"back": settled[0].tolist(), "front": settled[1].tolist()}
            max_speed = world.max_speed()
            max_speed[self.arm_idx] = p.nao_max_speed
            max_speed[[world.index(j) for j in HEAD_JOINTS]] = HEAD_MAX_SPEED
            effector, moving, arm = HAND_MARKERS[cfg.arm], arm_parts(cfg.arm), cfg.arm
        else:
            self.puma_idx = np.arange(len(world.joints))[world.robot_slice("puma")]
            self.puma_q = self._plan_puma(world)
            q0[self.puma_idx] = self.puma_q[0]
            max_speed = None
            effector, moving, arm = PUMA_MARKER, None, None
            params["puma"] = {"base": list(self.puma.base), "yaw": self.puma.yaw, "scale": self.puma.scale,
                              # m/s while moving: the mean, and the cruise (peak) of the trapezoid
                              "speed": 2 * p.amplitude / (p.puma_move * self.stroke_frames / cfg.fps),
                              "peak_speed": 2 * p.amplitude / (p.puma_move * (1 - p.puma_ramp)
                                                               * self.stroke_frames / cfg.fps)}
        self.targets = q0.copy()
        self.steps = round(1 / (cfg.fps * cfg.timestep))
        return Setup(label="back-and-forth", robot=cfg.robot, effector=effector, arm=arm, q0=q0,
                     frames=self.frames, params=params, max_speed=max_speed, moving_bodies=moving,
                     intro=f"test trajectory: {cfg.robot}, back and forth along x, {cfg.cycles} cycles, "
                           f"amplitude {p.amplitude * 1000:.0f} mm, seed {cfg.seed}")

    def _solve_facing(self, ik: SiteIK, target: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, float]:
        toward = self._camera - target
        q, _ = ik.solve(target, q, axis=toward / np.linalg.norm(toward), iters=80)
        return ik.solve(target, q, iters=60)

    def _reset_file_robot(self, world: World, rng: np.random.Generator) -> Setup:
        """The file robot's own back and forth: its servos, its effector, a centre in its workspace."""
        cfg, p, robot = self.cfg, self.p, self.robot
        assert robot is not None and self.camera is not None
        spec = robot.spec
        marker = spec.markers[0]
        world.set_pose(world.rest_pose())
        self._camera = world.data.cam_xpos[world.camera].copy()
        self.arm_idx = np.array([world.index(j) for j in spec.joint_names])
        start, centre = self._file_centre(world, marker, spec.joint_names, np.array(spec.babble_ranges), rng)
        self.back, self.front = centre - [p.amplitude, 0, 0], centre + [p.amplitude, 0, 0]
        q_back, q_front, settled = self._calibrate(world, marker, spec.joint_names, start, centre)
        self.q_ends = (q_back, q_front)
        q0 = world.rest_pose()
        q0[self.arm_idx] = q_back
        max_speed = np.minimum(world.max_speed(), p.nao_max_speed)
        params = {"trajectory": asdict(p), "pattern": cfg.pattern, "cycles": cfg.cycles, "centre": centre.tolist(),
                  "ends": {"back": self.back.tolist(), "front": self.front.tolist()},
                  "settled_ends": {"back": settled[0].tolist(), "front": settled[1].tolist()},
                  "robot_file": robot.describe(), "scene_camera": self.camera.to_dict()}
        self.targets = q0.copy()
        self.steps = round(1 / (cfg.fps * cfg.timestep))
        return Setup(label="back-and-forth", robot=robot.name, effector=marker, arm=None, q0=q0, frames=self.frames,
                     params=params, max_speed=max_speed, moving_bodies=(), track_effector=False,
                     vision=self.camera.vision(cfg.vision, robot.workspace),
                     intro=f"test trajectory: {robot.name}, back and forth along x, {cfg.cycles} cycles, "
                           f"amplitude {p.amplitude * 1000:.0f} mm, seed {cfg.seed}")

    def _file_centre(self, world: World, marker: str, joints: tuple[str, ...], ranges: np.ndarray,
                     rng: np.random.Generator, candidates: int = 48) -> tuple[np.ndarray, np.ndarray]:
        """A start configuration and the path centre (3,) m for a file robot: of `candidates` configurations drawn
        in its babbling ranges, the one whose effector lies nearest the workspace centre with both path ends
        reachable (within 1 mm) and its marker seen by the scene camera there."""
        assert self.robot is not None and self.camera is not None
        camera = Camera(world, self.camera.vision(self.cfg.vision, self.robot.workspace))
        which = world.marker_ids.index(marker)

        def seen(q: np.ndarray) -> bool:
            full = world.rest_pose()
            full[self.arm_idx] = q
            world.set_pose(full)
            return bool(camera.observe(np.random.default_rng(0)).detected[which])

        m = world.model
        base = m.qpos0.copy()
        base[np.arange(m.nq)[world.joint_qpos]] = world.rest_pose()
        ik = SiteIK(m, marker, joints, base_q=base)
        middle = np.asarray(self.robot.workspace[0], float)
        qs = np.vstack([ranges.mean(axis=1), rng.uniform(ranges[:, 0], ranges[:, 1], (candidates, len(joints)))])
        points = np.array([ik.forward(q)[0] for q in qs])
        amp = np.array([self.p.amplitude, 0.0, 0.0])
        for i in np.argsort(np.linalg.norm(points - middle, axis=1), kind="stable"):
            q, c = qs[i], points[i]
            ends = [self._solve_facing(ik, c + sign * amp, q) for sign in (-1.0, 1.0)]
            if all(err < 1e-3 and seen(qe) for qe, err in ends):
                world.set_pose(world.rest_pose())
                return q, c
        raise UsageError(f"the robot's effector cannot go ±{self.p.amplitude * 1000:.0f} mm along x in view of the "
                         f"scene camera from any of {candidates + 1} configurations: try another --effector, "
                         f"--camera-pos or --seed")

    def _calibrate(self, world: World, marker: str, joints: tuple[str, ...], start: np.ndarray,
                   centre: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """Servo targets of `joints` whose settled positions of `marker` are the two ends (within 1 mm), from the
        configuration `start` near the path's `centre`."""
        m = world.model
        d = mujoco.MjData(m)
        rest = world.rest_pose()
        qadr = np.arange(m.nq)[world.joint_qpos]
        base = m.qpos0.copy()
        base[qadr] = rest
        ik = SiteIK(m, marker, joints, base_q=base)
        site = m.site(marker).id
        q, _ = self._solve_facing(ik, centre, start)
        out, settled = [], []
        for end in (self.back, self.front):
            q_end, err = self._solve_facing(ik, end, q)
            if err > 1e-3:
                who = f"the Nao's {self.cfg.arm} hand" if self.robot is None else f"{self.robot.name}'s {marker}"
                raise UsageError(f"{who} cannot reach the path end {np.round(end, 3)} m")
            target = q_end.copy()
            for _ in range(6):
                full = rest.copy()
                full[self.arm_idx] = target
                d.qpos[:] = base
                d.qpos[qadr] = full
                d.qvel[:] = 0
                d.ctrl[world.actuator] = full
                mujoco.mj_step(m, d, nstep=round(1.0 / m.opt.timestep))
                mujoco.mj_kinematics(m, d)
                miss = end - d.site_xpos[site]
                if np.linalg.norm(miss) < 2e-4:
                    break
                # the servos settle short of their target by the sag: aim that much beyond the exact solution
                q_settled = d.qpos[qadr][self.arm_idx]
                exact, _ = ik.solve(end, q_settled, iters=60)
                target = np.clip(target + (exact - q_settled), ik.lower, ik.upper)
            out.append(target)
            settled.append(d.site_xpos[site].copy())
            q = q_end
        return out[0], out[1], (settled[0], settled[1])

    def _plan_puma(self, world: World) -> np.ndarray:
        """(frames, 6) PUMA joint positions: at rest at the back end, then constant-velocity strokes."""
        m = world.model
        base = m.qpos0.copy()
        base[np.arange(m.nq)[world.joint_qpos]] = world.rest_pose()
        ik = SiteIK(m, PUMA_MARKER, self.puma.joints, base_q=base)
        positions = np.empty((self.frames, 3))
        for f in range(self.frames):
            s = self._stroke(f)
            if s is None:  # before the first stroke, and at the arrival of the last (a whole cycle ends back)
                positions[f] = self.back
                continue
            k, r = s
            u = stroke_profile(r / self.stroke_frames, self.p.puma_move, self.p.puma_ramp)
            a, b = (self.back, self.front) if k % 2 == 0 else (self.front, self.back)
            positions[f] = a + (b - a) * u
        # the best of a few starts for the first point, then each point from the previous solution
        starts = [np.array(self.puma.rest), np.array([0.2, 0.7, -2.7, 0.0, 1.2, 0.0])]
        best = min((self._solve_facing_puma(ik, positions[0], s) for s in starts), key=lambda r: r[1])
        q, err = best
        out = np.empty((self.frames, 6))
        for f in range(self.frames):
            q, err = self._solve_facing_puma(ik, positions[f], q)
            if err > 1e-4:
                raise UsageError(f"the PUMA cannot reach the path point {np.round(positions[f], 3)} m "
                                 f"(error {err * 1000:.1f} mm): move its base")
            out[f] = q
        return out

    def _solve_facing_puma(self, ik: SiteIK, target: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, float]:
        toward = self._camera - target
        return ik.solve(target, q, axis=toward / np.linalg.norm(toward), axis_weight=0.5, iters=300, tol=1e-8)

    def step(self, t: float, frame: int, obs: Observation) -> Action:
        events = []
        s = self._stroke(frame)
        if s is not None and s[1] == 0:
            k = s[0]
            if k > 0:
                prev = "forward" if (k - 1) % 2 == 0 else "back"
                events.append(Event("end", prev, "", (k - 1) // 2))
            events.append(Event("start", "forward" if k % 2 == 0 else "back", "", k // 2))
        elif s is None and frame == self.frames - 1:
            k = 2 * self.cfg.cycles - 1
            events.append(Event("end", "forward" if k % 2 == 0 else "back", "", k // 2))
        if self.cfg.robot == "nao":
            if s is not None and s[1] == 0:
                self.targets[self.arm_idx] = self.q_ends[1 if s[0] % 2 == 0 else 0]
            return Action(self.targets, events)
        # the PUMA: targets in force = where its controller is taking it next; driven along the line
        nxt = min(frame + 1, self.frames - 1)
        q_now, q_next = self.puma_q[frame], self.puma_q[nxt]
        self.targets[self.puma_idx] = q_next
        # set before each step; the step itself then moves on by one step's worth, so the frame ends at q_next
        u = np.arange(self.steps)[:, None] / self.steps
        qpos = q_now + (q_next - q_now) * u
        qvel = np.broadcast_to((q_next - q_now) * self.cfg.fps, qpos.shape)
        return Action(self.targets, events, StepDrive(qpos=qpos, qvel=qvel, joints=tuple(self.puma_idx)))
