"""The one frame loop that records every session kind: world, behaviour, vision, gaze and the log together.

Clocks: physics at `timestep` (2 ms); one frame every 1/fps s (25 fps = 20 physics steps). At each frame the
state is observed; the gaze and the behaviour decide; the frame is logged with the targets in force from this
frame on; then physics runs to the next frame (servo setpoints move toward the targets no faster than the
servos' speed limits; what the behaviour drives kinematically moves step by step).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import math
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from sensorimotor import __version__
from sensorimotor.errors import UsageError
from sensorimotor.recorder.behaviours.behaviour import (  # noqa: F401 - re-export
    Behaviour, SessionConfig, Setup, check_clock,
)
from sensorimotor.recorder.perception.gaze import GazeController
from sensorimotor.recorder.log.log_writer import SessionLog
from sensorimotor.recorder.log.metadata import SessionEnd, SessionMeta
from sensorimotor.recorder.world.nao import HEAD_MAX_SPEED, NAO
from sensorimotor.recorder.world.parts import Arena, RobotPart, compose
from sensorimotor.recorder.behaviours.registry import BEHAVIOURS
from sensorimotor.recorder.loop.stopping import StopFlag, stop_on_signals  # noqa: F401 - re-exported
from sensorimotor.recorder.world.urdf import body_names, urdf_from_model
from sensorimotor.recorder.perception.vision import Camera
from sensorimotor.recorder.world.world import World, _as_slice
from sensorimotor.recorder.perception.camera import ImageConfig, check_camera_rate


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


def build_world(behaviour: Behaviour, extra: tuple = ()) -> World:
    """The world of `behaviour`'s parts: on the arena among them (default: the Nao), the other parts added; its
    robots are the arena's first, then the robots among the parts. `extra` parts are added last (the ArUco
    plates, which go on every marker the other parts made)."""
    parts = tuple(behaviour.parts()) + tuple(extra)
    arenas = [p for p in parts if isinstance(p, Arena)]
    if len(arenas) > 1:
        raise UsageError(f"a world has one arena; got {', '.join(p.name for p in arenas)}")
    arena = arenas[0] if arenas else NAO
    others = tuple(p for p in parts if p is not arena)
    return World(compose(arena, others), [arena, *(p for p in others if isinstance(p, RobotPart))])


def head_joints(world: World) -> tuple[str, ...]:
    """The head joints the gaze turns: the first robot's with a head (the Nao's), or () when none has one."""
    return next((r.spec.head for r in world.robots if r.spec.head), ())


def wall_clock_start() -> str:
    """Now (UTC, ISO 8601, to the second), or `SOURCE_DATE_EPOCH` when set (reproducible builds' convention):
    with it, the same config gives byte-identical files wherever and whenever it runs."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None and epoch.isdigit():
        return _dt.datetime.fromtimestamp(int(epoch), _dt.timezone.utc).isoformat(timespec="seconds")
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _metadata(cfg: SessionConfig, setup: Setup, world: World, camera: Camera,
              images: ImageConfig | None = None) -> SessionMeta:
    k = camera.intrinsics
    vision = camera.config.to_dict() | {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy}
    if images is not None:
        vision["images"] = images.to_dict() | {"camera": world.model.camera(world.camera).name}
        if head_joints(world):
            from sensorimotor.recorder.perception.motion import MotionConfig

            vision["motion"] = MotionConfig().to_dict()
    params = setup.params | ({"gaze": cfg.gaze.to_dict(), "head_max_speed": HEAD_MAX_SPEED} if head_joints(world)
                             else {"camera": world.model.camera(world.camera).name})
    return SessionMeta(
        kind=cfg.kind, behaviour=setup.label, params=params, arm=setup.arm, robot=setup.robot,
        effector=setup.effector, tool=bool(getattr(cfg, "tool", False)), seed=cfg.seed, fps=cfg.fps,
        timestep=cfg.timestep,
        duration_requested=setup.duration_requested if setup.duration_requested is not None
        else setup.frames / cfg.fps,
        package_version=__version__, mjcf_sha256=hashlib.sha256(world.mjcf.encode()).hexdigest(),
        wall_clock_start=wall_clock_start(),
        markers=world.marker_ids, joints=world.joints, robots={r.name: r.joints for r in world.robots},
        vision=vision)


def record(cfg: SessionConfig, path: Path | str, *, registry: Mapping[str, Callable[[Any], Behaviour]] | None = None,
           progress: Callable[[Progress], None] | None = None, stop: Callable[[], bool] | None = None,
           progress_every: int = 25, images: ImageConfig | None = None,
           chunk_thread: bool | None = None) -> RecordSummary:
    """Record a session of kind `cfg.kind` to `path` (MCAP). Ends early, cleanly, when `stop()` returns True.

    Args:
        cfg: the session's config (its kind's dataclass: `BabbleConfig`, `TeachConfig`, `TrajectoryConfig`).
        registry: kind -> behaviour factory (default: `registry.BEHAVIOURS`, every kind the recorder knows).
        images: camera images on `/camera/image` at `images.rate` Hz (None: none; `camera` module).
        chunk_thread: encode and compress the log on a second thread (None: only when a core is free for it,
            `chunk_worker.use_thread`; the file is the same either way).

    Raises:
        UsageError: invalid config or an unknown kind (the message lists the kinds).
    """
    wall0 = time.perf_counter()  # x real-time counts the world's building and the behaviour's planning too
    if registry is None:
        registry = BEHAVIOURS
    cfg = cfg.validate()
    if cfg.kind not in registry:
        raise UsageError(f"unknown session kind {cfg.kind!r}: choose one of {', '.join(registry)}")
    steps = check_clock(cfg.fps, cfg.timestep)
    if images is not None:
        check_camera_rate(images.rate, cfg.fps)
    behaviour = registry[cfg.kind](cfg)
    if stop is not None and hasattr(behaviour, "stop"):  # a behaviour that plans at reset checks it while it plans
        behaviour.stop = stop
    aruco = getattr(cfg.vision, "mode", "geometric") == "aruco"
    if aruco:
        from sensorimotor.recorder.perception.aruco import ArucoCamera, ArucoMarkers
    world = build_world(behaviour, (ArucoMarkers(),) if aruco else ())
    m, d = world.model, world.data
    m.opt.timestep = cfg.timestep
    rng_behaviour, rng_vision = np.random.default_rng(cfg.seed).spawn(2)
    setup = behaviour.reset(world, rng_behaviour)
    q0 = np.asarray(setup.q0, float)
    world.set_pose(q0)
    camera = (ArucoCamera if aruco else Camera)(world, setup.vision or cfg.vision, noise_block=10 * cfg.fps)
    # (rng_vision is the camera's alone)
    head = head_joints(world)  # a robot without a head is watched by a fixed scene camera: no gaze
    head_idx = _as_slice(np.array([world.index(j) for j in head], dtype=int))  # a slice: a view, not a copy
    gaze = GazeController(camera.intrinsics, world.lower[head_idx], world.upper[head_idx], 1 / cfg.fps,
                          cfg.gaze) if head else None
    if setup.effector not in world.marker_ids:
        raise UsageError(f"the world has no marker {setup.effector!r}: markers are {', '.join(world.marker_ids)}")
    effector = world.marker_ids.index(setup.effector)
    moving = setup.moving_bodies if setup.moving_bodies is not None else \
        next(r.moving_bodies for r in world.robots if r.name == setup.robot)
    parts = _as_slice(np.array([world.body(b) for b in moving], dtype=int))  # a slice: a view, not a copy
    max_step = (setup.max_speed if setup.max_speed is not None else world.max_speed()) / cfg.fps
    min_step = -max_step
    delta = np.empty_like(max_step)

    names = body_names(m)
    frames = [(names[m.body_parentid[b]], names[b]) for b in range(1, m.nbody)]
    frame_ns = 10**9 // cfg.fps
    n_frames = setup.frames
    command = q0.copy()
    setpoint = q0.copy()
    detections = 0
    interrupted = False
    shoot = _Shooter(world, camera, images, cfg.fps, n_frames) if images is not None else None
    meta = _metadata(cfg, setup, world, camera, images)
    robot_name = "+".join(r.name for r in world.robots)
    # The /tf poses of a second of frames are computed together when the log flushes it, from each frame's joint
    # and mocap state (where that is exact; else from the world poses, frame by frame).
    batched_poses = world.local_poses_batched
    log = SessionLog(Path(path), metadata=meta.encode(), mjcf=world.mjcf, urdf=urdf_from_model(m, robot_name),
                     frames=frames, joints=world.joints, markers=world.marker_ids, flush_every=cfg.fps,
                     images=shoot is not None, poses=world.local_poses_many if batched_poses else None,
                     pose_state_size=len(world.local_pose_state()) if batched_poses else 0, thread=chunk_thread)
    if hasattr(behaviour, "attach_log"):  # a behaviour with topics of its own (attention: /attention/saliency)
        behaviour.attach_log(log)
    qpos_adr, dof_adr, actuator = world.joint_qpos, world.joint_dof, world.actuator
    # MjData's arrays as views taken once (each attribute access builds a new array object; the memory is the same)
    qpos, qvel, force, ctrl, xpos = d.qpos, d.qvel, d.actuator_force, d.ctrl, d.xpos
    # The setpoints live in ctrl itself when the actuators are a run of it (set_pose put them at q0): no copy
    # per frame.
    in_ctrl = isinstance(actuator, slice) and np.array_equal(ctrl[actuator], setpoint)
    if in_ctrl:
        setpoint = ctrl[actuator]
    track = setup.track_effector and gaze is not None
    try:
        log.log(0, setup.intro or f"{cfg.kind}: {setup.label}, seed {cfg.seed}, effector {setup.effector}")
        for frame in range(n_frames):
            if stop is not None and stop():
                interrupted = True
                break
            t_ns = frame * frame_ns
            obs = camera.observe(rng_vision)
            q = qpos[qpos_adr]
            seen = bool(obs.detected[effector])
            detections += seen
            if track:
                parts_uv, parts_visible = camera.pixels(xpos[parts])
                gaze_to = gaze.update(q[head_idx], obs.uv[effector] if seen else None, parts_uv, parts_visible,
                                      shoot.take_motion() if shoot is not None else None)
            action = behaviour.step(frame / cfg.fps, frame, obs)
            for ev in action.events:
                log.event(t_ns, frame, ev.event, ev.action, ev.target, ev.episode)
            if action.targets is not None:
                command[:] = action.targets
            if track:
                command[head_idx] = gaze_to
            if batched_poses:
                trans = quat = None
                pose_state = world.local_pose_state()
            else:
                trans, quat = world.local_poses()
                pose_state = None
            log.write_frame(frame, t_ns, trans=trans, quat=quat, q=q, qd=qvel[dof_adr],
                            effort=force[actuator], command=command if action.targets is not None else None,
                            detected=obs.detected, in_image=obs.in_image, uv=obs.uv, xyz=obs.xyz,
                            xyz_true=obs.xyz_true, pose_state=pose_state)
            if shoot is not None and shoot.due(frame):
                shoot.take(log, t_ns, q[head_idx] if track else None)
            # The servos move their setpoint toward the command no faster than their speed limit.
            np.subtract(command, setpoint, out=delta)
            np.minimum(delta, max_step, out=delta)
            np.maximum(delta, min_step, out=delta)
            setpoint += delta
            if not in_ctrl:
                ctrl[actuator] = setpoint
            if action.drive is None:
                mujoco.mj_step(m, d, nstep=steps)
            else:
                _drive_steps(world, action.drive, steps)
            # mj_step leaves body poses from before its last integration: recompute them for the new qpos,
            # so that vision, /tf and the joint states of the next frame describe one and the same state.
            mujoco.mj_kinematics(m, d)
            if action.carry:  # carried objects go where their hands went
                for c in action.carry:
                    d.mocap_pos[c.mocap] = d.site_xpos[c.site] + c.offset
                mujoco.mj_kinematics(m, d)
            if progress is not None and (frame + 1) % progress_every == 0:
                progress(Progress(frame + 1, n_frames, (frame + 1) / cfg.fps, detections,
                                  time.perf_counter() - wall0))
        if progress is not None and not interrupted and n_frames % progress_every:  # the last frames' report
            progress(Progress(n_frames, n_frames, n_frames / cfg.fps, detections, time.perf_counter() - wall0))
    except BaseException:
        interrupted = True
        raise
    finally:
        if shoot is not None:
            shoot.close()
        if aruco:
            camera.close()
        if hasattr(behaviour, "close"):
            behaviour.close()
        recorded = log.frames_written
        log.log(recorded * frame_ns, "session interrupted" if interrupted else "session complete")
        log.close(SessionEnd(interrupted, recorded, recorded / cfg.fps, detections))
    wall = time.perf_counter() - wall0
    return RecordSummary(Path(path), recorded, recorded / cfg.fps, detections, interrupted, wall,
                         Path(path).stat().st_size)


class _Shooter:
    """Takes the session's camera images at their frames (`camera.image_frames`) and logs them."""

    def __init__(self, world: World, camera: Camera, images: ImageConfig, fps: int, n_frames: int):
        from sensorimotor.recorder.perception.camera import CameraImager, calibration, image_frames

        k = camera.intrinsics
        self._imager = CameraImager(world, k.width, k.height, camera.config.fov_v_deg)
        self._cal = calibration(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
        self._frames = set(image_frames(images.rate, fps, n_frames).tolist())
        self._quality = images.quality
        self._motion: list = []
        self._detector = None
        if head_joints(world):  # motion detection from the images replaces the gaze's geometric stand-in
            from sensorimotor.recorder.perception.motion import MotionDetector

            self._detector = MotionDetector((k.width, k.height))

    def due(self, frame: int) -> bool:
        return frame in self._frames

    def take(self, log: SessionLog, t_ns: int, head: np.ndarray | None = None) -> None:
        from sensorimotor.recorder.perception.camera import encode_jpeg

        rgb = self._imager.render()
        log.image(t_ns, self._imager.name, encode_jpeg(rgb, self._quality), self._cal)
        if self._detector is not None and head is not None:
            self._motion = self._detector.update(rgb, head)

    def take_motion(self) -> list:
        """The motion seen in the latest image pair, once (then nothing until the next image)."""
        motion, self._motion = self._motion, []
        return motion

    def close(self) -> None:
        self._imager.close()


def _drive_steps(world: World, drive: Any, steps: int) -> None:
    """Physics one step at a time, the driven mocap bodies and joints set before each step."""
    m, d = world.model, world.data
    qpos_adr = dof_adr = None
    if drive.qpos is not None:
        qpos_adr = np.asarray(world.joint_qpos if isinstance(world.joint_qpos, np.ndarray)
                              else np.arange(world.joint_qpos.start, world.joint_qpos.stop))[list(drive.joints)]
        dof_adr = np.asarray(world.joint_dof if isinstance(world.joint_dof, np.ndarray)
                             else np.arange(world.joint_dof.start, world.joint_dof.stop))[list(drive.joints)]
    mocap = list(drive.mocap)
    for i in range(steps):
        if drive.mocap_pos is not None:
            d.mocap_pos[mocap] = drive.mocap_pos[i]
        if drive.mocap_quat is not None:
            d.mocap_quat[mocap] = drive.mocap_quat[i]
        if qpos_adr is not None:
            d.qpos[qpos_adr] = drive.qpos[i]
            d.qvel[dof_adr] = drive.qvel[i]
        mujoco.mj_step(m, d)
