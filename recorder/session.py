"""Recording a session: the frame loop that ties world, behaviour, vision, gaze and the log together.

Clocks: physics at `timestep` (2 ms); one frame every 1/fps s (25 fps = 20 physics steps). At each
frame the state is observed and logged, then the behaviour's command for the next frame is set and
logged (the target in force from this frame on), then physics runs to the next frame.
"""

from __future__ import annotations

import datetime as _dt
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from sensorimotor import __version__
from sensorimotor.errors import UsageError
from sensorimotor.recorder.babbling import Babbler, BabbleParams, check_strategy
from sensorimotor.recorder.gaze import GazeConfig, GazeController
from sensorimotor.recorder.log_writer import SessionLog
from sensorimotor.recorder.metadata import SessionMeta
from sensorimotor.recorder.model import (
    HAND_MARKERS, HEAD_JOINTS, NAO_JOINTS, REST_POSE, TOOL_MARKER, NaoWorld, arm_joints, build_mjcf,
    check_arm, mjcf_sha256,
)
from sensorimotor.recorder.stopping import StopFlag, stop_on_signals  # noqa: F401 - re-exported
from sensorimotor.recorder.transforms import relative_transforms
from sensorimotor.recorder.urdf import body_names, urdf_from_model
from sensorimotor.recorder.vision import Camera, VisionConfig

HEAD_START = (0.0, 0.25)  # rad: looking slightly down, towards the hands' workspace
HEAD_MAX_SPEED = 3.0      # rad/s


@dataclass(frozen=True)
class BabbleConfig:
    """A motor-babbling session.

    Attributes:
        arm: "left" or "right", the arm that babbles (the other rests).
        strategy: "pr", "rw" or "irw".
        duration: simulated seconds to record.
        seed: seed of the one generator all random choices come from.
        tool: attach the extension tool to the left hand (its tip is then the left arm's effector).
        tool_length: m.
        fps: frames per simulated second.
        timestep: physics step (s).
    """

    arm: str = "left"
    strategy: str = "rw"
    duration: float = 60.0
    seed: int = 0
    tool: bool = False
    tool_length: float = 0.20
    fps: int = 25
    timestep: float = 0.002
    babble: BabbleParams = field(default_factory=BabbleParams)
    vision: VisionConfig = field(default_factory=VisionConfig)
    gaze: GazeConfig = field(default_factory=GazeConfig)

    def validate(self) -> BabbleConfig:
        check_arm(self.arm)
        check_strategy(self.strategy)
        if self.tool and self.arm != "left":
            raise UsageError(f"the extension tool is on the left hand: --tool needs --arm left, got --arm {self.arm}")
        if not (isinstance(self.duration, (int, float)) and math.isfinite(self.duration) and self.duration > 0):
            raise UsageError(f"invalid duration {self.duration!r}: it must be a positive number of seconds")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise UsageError(f"invalid seed {self.seed!r}: use an integer >= 0")
        if not 1 <= self.fps <= 500:
            raise UsageError(f"invalid fps {self.fps}: use 1 to 500")
        steps = round(1 / (self.fps * self.timestep))
        if steps < 1 or abs(steps * self.fps * self.timestep - 1) > 1e-9:
            raise UsageError(f"fps {self.fps} does not divide into whole physics steps of {self.timestep} s")
        if self.vision.mode != "geometric":
            raise UsageError(f"unknown vision mode {self.vision.mode!r}: choose geometric")
        return self

    @property
    def effector(self) -> str:
        return TOOL_MARKER if (self.tool and self.arm == "left") else HAND_MARKERS[self.arm]


@dataclass(frozen=True)
class Progress:
    frame: int
    frames: int
    sim_time: float
    detections: int
    wall_time: float


@dataclass(frozen=True)
class RecordSummary:
    """What a recording produced."""

    path: Path
    frames: int
    duration: float
    detections: int
    interrupted: bool
    wall_time: float
    size: int

    @property
    def detections_per_s(self) -> float:
        return self.detections / self.duration if self.duration else 0.0

    @property
    def realtime_factor(self) -> float:
        return self.duration / self.wall_time if self.wall_time else math.inf


def _metadata(cfg: BabbleConfig, world: NaoWorld, resolved: dict, camera: Camera) -> SessionMeta:
    k = camera.intrinsics
    vision = cfg.vision.to_dict() | {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy}
    params = {"babble": resolved, "gaze": cfg.gaze.to_dict(), "head_max_speed": HEAD_MAX_SPEED,
              "tool_length": cfg.tool_length if cfg.tool else None}
    return SessionMeta(
        kind="babble", behaviour=cfg.strategy, params=params, arm=cfg.arm, robot="nao", effector=cfg.effector,
        tool=cfg.tool, seed=cfg.seed, fps=cfg.fps, timestep=cfg.timestep, duration_requested=float(cfg.duration),
        package_version=__version__, mjcf_sha256=mjcf_sha256(world.mjcf),
        wall_clock_start=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        markers=world.marker_ids, joints=NAO_JOINTS, robots={"nao": NAO_JOINTS}, vision=vision)


def record_session(cfg: BabbleConfig, path: Path | str, *, progress: Callable[[Progress], None] | None = None,
                   stop: Callable[[], bool] | None = None, progress_every: int = 25) -> RecordSummary:
    """Record a babbling session to `path` (MCAP). Ends early, cleanly, when `stop()` returns True."""
    cfg = cfg.validate()
    babble = BabbleParams(**{**asdict(cfg.babble), "strategy": cfg.strategy})
    world = NaoWorld(build_mjcf(tool=cfg.tool, tool_length=cfg.tool_length))
    m, d = world.model, world.data
    m.opt.timestep = cfg.timestep
    steps = round(1 / (cfg.fps * cfg.timestep))
    rng_behaviour, rng_vision = np.random.default_rng(cfg.seed).spawn(2)

    arm_idx = np.array([world.index(j) for j in arm_joints(cfg.arm)])
    other = "right" if cfg.arm == "left" else "left"
    other_idx = np.array([world.index(j) for j in arm_joints(other)])
    head_idx = np.array([world.index(j) for j in HEAD_JOINTS])
    resolved = babble.resolved(cfg.arm, world.lower[arm_idx], world.upper[arm_idx])
    babbler = Babbler(resolved, rng_behaviour)

    q0 = np.zeros(len(NAO_JOINTS))
    q0[head_idx] = HEAD_START
    q0[other_idx] = REST_POSE[other]
    q0[arm_idx] = resolved.start
    world.set_pose(q0)
    camera = Camera(world, cfg.vision)
    gaze = GazeController(camera.intrinsics, world.lower[head_idx], world.upper[head_idx], 1 / cfg.fps, cfg.gaze)
    effector = world.marker_ids.index(cfg.effector)
    prefix = "L" if cfg.arm == "left" else "R"
    parts = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, prefix + b)
                      for b in ("Elbow", "ForeArm", "Hand")])
    max_step = np.full(len(NAO_JOINTS), resolved.params.max_speed / cfg.fps)
    max_step[head_idx] = HEAD_MAX_SPEED / cfg.fps

    names = body_names(m)
    frames = [(names[m.body_parentid[b]], names[b]) for b in range(1, m.nbody)]
    frame_ns = 10**9 // cfg.fps
    n_frames = max(1, round(cfg.duration * cfg.fps))
    command = q0.copy()
    setpoint = q0.copy()
    detections = 0
    interrupted = False
    frame = 0
    wall0 = time.perf_counter()
    log = SessionLog(Path(path), metadata=_metadata(cfg, world, resolved.to_dict(), camera).encode(), mjcf=world.mjcf,
                     urdf=urdf_from_model(m), frames=frames, joints=NAO_JOINTS, markers=world.marker_ids,
                     flush_every=cfg.fps)
    try:
        log.log(0, f"babbling: strategy {cfg.strategy}, {cfg.arm} arm, seed {cfg.seed}, effector {cfg.effector}")
        for frame in range(n_frames):
            if stop is not None and stop():
                interrupted = True
                break
            t_ns = frame * frame_ns
            obs = camera.observe(rng_vision)
            q = d.qpos[world.joint_qpos]
            seen = bool(obs.detected[effector])
            detections += seen
            parts_uv, parts_visible = camera.pixels(d.xpos[parts])
            command[head_idx] = gaze.update(q[head_idx], obs.uv[effector] if seen else None, parts_uv, parts_visible)
            command[arm_idx] = babbler.update(frame / cfg.fps)
            trans, quat = relative_transforms(m.body_parentid, d.xpos, d.xquat, d.xmat)
            log.write_frame(frame, t_ns, trans=trans, quat=quat, q=q, qd=d.qvel[world.joint_dof],
                            effort=d.actuator_force[world.actuator], command=command, detected=obs.detected,
                            in_image=obs.in_image, uv=obs.uv, xyz=obs.xyz, xyz_true=obs.xyz_true)
            # The servos move their setpoint toward the command no faster than their speed limit.
            setpoint += np.clip(command - setpoint, -max_step, max_step)
            d.ctrl[world.actuator] = setpoint
            mujoco.mj_step(m, d, nstep=steps)
            # mj_step leaves body poses from before its last integration: recompute them for the new qpos,
            # so that vision, /tf and the joint states of the next frame describe one and the same state.
            mujoco.mj_kinematics(m, d)
            if progress is not None and (frame + 1) % progress_every == 0:
                progress(Progress(frame + 1, n_frames, (frame + 1) / cfg.fps, detections,
                                  time.perf_counter() - wall0))
        else:
            frame = n_frames
    except BaseException:
        interrupted = True
        raise
    finally:
        recorded = log.frames_written
        log.log(recorded * frame_ns, "session interrupted" if interrupted else "session complete")
        log.close({"interrupted": interrupted, "frames": recorded, "duration_recorded": recorded / cfg.fps,
                   "detections": detections})
    wall = time.perf_counter() - wall0
    return RecordSummary(Path(path), recorded, recorded / cfg.fps, detections, interrupted, wall,
                         Path(path).stat().st_size)
