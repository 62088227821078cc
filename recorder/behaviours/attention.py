"""Attention (thesis 3.4; `sensorimotor record attend`): moving objects and a demonstrator's hand appear around
the Nao; motion saliency from the camera's optical flow goes onto the tessellated ego-sphere at the neck, with
habituation, inhibition of return and forgetting; the head attends the most salient node.

A robot from a file (`--robot-file`, an arm without a head) is watched by its fixed scene camera: the ego-sphere
is centred at that camera, the stimuli appear in its field of view (azimuth and elevation about its axis, 80% of
the half field of view: `camera_params`), and attention moves over the nodes with no head to turn (the camera
never moves, so every image pair gives flow). The metadata says which (`params.egosphere_centre`, `params.neck`:
the Nao's neck body, or null for a scene camera; `params.scene_camera`).

The scene: `objects` checker-textured boxes (Farnebäck flow needs texture) and a hand (palm and four fingers),
all mocap bodies. Each stimulus has its own sector of azimuth around the robot (so two never overlap) and
alternates, on a seeded schedule, between moving (a sinusoidal oscillation across the line of sight) and
resting, each time at a new place of its sector (distance, azimuth, elevation drawn from the ranges of
`AttendParams`); a stimulus at rest gives no flow, so its saliency is forgotten.

Each attention iteration (`SaliencyConfig.rate` per simulated second, at frames where the head is still since
the previous image): the camera is rendered, Farnebäck flow on the 80×60 image gives the moving blobs
(`motion.MotionDetector`), each blob's pixel becomes a direction from the neck (`saliency.pixel_rays`) with a
saliency from its area, the ego-sphere is updated (`egosphere.EgoSphere.update`: forgetting, habituation,
inhibition) and the head turns toward the attended node (`saliency.HeadAim`). Every iteration logs the
nodes' reported saliency on `/attention/saliency` (JSON). All parameters are in the metadata (`params`).

Units: m, s, rad; positions in the torso frame (= world frame).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import ClassVar

import mujoco
import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.behaviours.behaviour import Action, Setup, StepDrive, check_clock
from sensorimotor.recorder.perception.egosphere import AttentionConfig, EgoSphere
from sensorimotor.recorder.perception.gaze import GazeConfig
from sensorimotor.recorder.perception.motion import MotionConfig
from sensorimotor.recorder.perception.saliency import NECK_BODY, HeadAim, SaliencyConfig, blob_saliency, pixel_rays
from sensorimotor.recorder.perception.vision import Observation, VisionConfig
from sensorimotor.recorder.world.nao import HEAD_JOINTS
from sensorimotor.recorder.world.parts import Part
from sensorimotor.recorder.world.robot_file import FileRobot, check_robot_options, watched_robot
from sensorimotor.recorder.world.scene import SceneCamera
from sensorimotor.recorder.world.world import World

TOPIC_SALIENCY = "/attention/saliency"
SCHEMA_SALIENCY = "sensorimotor.NodeSaliency"
#: JSON schema of `/attention/saliency`: the nodes whose reported saliency is above 1e-3, and the attended node.
SALIENCY_JSON_SCHEMA = {
    "type": "object", "title": SCHEMA_SALIENCY,
    "properties": {"frame": {"type": "integer"}, "depth": {"type": "integer"}, "attended": {"type": "integer"},
                   "blobs": {"type": "integer"}, "nodes": {"type": "array", "items": {"type": "integer"}},
                   "saliency": {"type": "array", "items": {"type": "number"}}},
}
HAND = "demonstrator"
START_HEAD = (0.0, -0.2)  # rad, yaw and pitch
#: Flow thresholds of the attention session: 3 px and 30 px, not the thesis' 7 px and 50 px (used by babbling's
#: gaze): between images 0.2 s apart Farnebäck (OpenCV's defaults here) finds at most ~8-10 px for a box passing
#: at 0.6 m/s, and only on a few pixels, so 7 px missed almost every movement (6 s, seed 1: 0 blobs).
ATTEND_MOTION = MotionConfig(min_magnitude=3.0, min_blob=30)
MAX_OBJECTS = 4
#: the azimuth (deg) between the stimuli's sectors left empty, so two stimuli never share a node
SECTOR_GAP = 10.0


@dataclass(frozen=True)
class AttendParams:
    """The stimuli (recorded in the metadata under `params.attend`). Ranges are (low, high), drawn uniformly."""

    objects: int = 2
    size: float = 0.15  # m, a box's edge
    distance: tuple[float, float] = (0.45, 0.7)  # m from the neck
    azimuth_deg: tuple[float, float] = (-100.0, 100.0)  # left positive; split into one sector per stimulus
    # below the neck: the Nao's bottom camera looks 39.7° below its head's axis, and the head pitches up to
    # 38.5°, so it sees from about 2° below the horizon down
    elevation_deg: tuple[float, float] = (-45.0, -10.0)
    move_s: tuple[float, float] = (2.0, 4.0)
    rest_s: tuple[float, float] = (1.0, 4.0)
    # fast enough for the thesis' 7 px of flow (80×60) between images 0.2 s apart at 0.5 m
    amplitude: tuple[float, float] = (0.08, 0.14)  # m
    frequency_hz: tuple[float, float] = (0.6, 1.0)

    def validate(self) -> AttendParams:
        if not 0 <= self.objects <= MAX_OBJECTS:
            raise UsageError(f"invalid --objects {self.objects}: use 0 to {MAX_OBJECTS}")
        for name in ("distance", "azimuth_deg", "elevation_deg", "move_s", "rest_s", "amplitude", "frequency_hz"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise UsageError(f"invalid attend {name} ({lo}, {hi}): give a range low <= high")
        return self


@dataclass(frozen=True)
class AttendConfig:
    """An attention session (`sensorimotor record attend`): duration simulated s, seed of every random choice."""

    kind: ClassVar[str] = "attend"
    duration: float = 30.0
    seed: int = 0
    fps: int = 25
    timestep: float = 0.002
    tool: bool = False
    attend: AttendParams = field(default_factory=AttendParams)
    attention: AttentionConfig = field(default_factory=AttentionConfig)
    saliency: SaliencyConfig = field(default_factory=SaliencyConfig)
    motion: MotionConfig = field(default_factory=lambda: ATTEND_MOTION)
    vision: VisionConfig = field(default_factory=VisionConfig)
    gaze: GazeConfig = field(default_factory=GazeConfig)
    robot_file: str | None = None
    effector_link: str | None = None
    camera_pos: tuple[float, float, float] | None = None
    camera_target: tuple[float, float, float] | None = None
    camera_fov: float | None = None

    def validate(self) -> AttendConfig:
        check_robot_options(self)
        if not (isinstance(self.duration, (int, float)) and math.isfinite(self.duration) and self.duration > 0):
            raise UsageError(f"invalid duration {self.duration!r}: it must be a positive number of seconds")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise UsageError(f"invalid seed {self.seed!r}: use an integer >= 0")
        check_clock(self.fps, self.timestep)
        r = self.saliency.rate
        if not (math.isfinite(r) and 0 < r <= self.fps):
            raise UsageError(f"invalid attention rate {r:g}: use a rate above 0 and at most {self.fps} Hz "
                             f"(the frame rate)")
        self.attend.validate()
        self.attention.validate()
        return self


@dataclass(frozen=True)
class Stimulus:
    """A mocap body drawn with a checker texture: a box (`hand` False) or a hand (palm and four fingers)."""

    name: str
    size: float
    rgb: tuple[float, float, float]
    hand: bool = False

    def add_to(self, spec: mujoco.MjSpec) -> None:
        tex = f"{self.name}_checker"
        spec.add_texture(name=tex, type=mujoco.mjtTexture.mjTEXTURE_CUBE, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                         width=32, height=32, rgb1=[1.0, 1.0, 1.0], rgb2=list(self.rgb))
        mat = spec.add_material(name=tex)
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex
        mat.texrepeat = [3, 3]
        body = spec.worldbody.add_body(name=self.name, pos=[0.0, 0.0, -5.0], mocap=True)
        box = mujoco.mjtGeom.mjGEOM_BOX
        if not self.hand:
            s = self.size / 2
            body.add_geom(name=self.name, type=box, size=[s, s, s], material=tex, contype=0, conaffinity=0)
            return
        # A palm facing the robot (-x) with four fingers above it; the marker is on the palm.
        body.add_geom(name=self.name, type=box, size=[0.012, 0.045, 0.05], material=tex, contype=0, conaffinity=0)
        for i, y in enumerate((-0.033, -0.011, 0.011, 0.033)):
            body.add_geom(name=f"{self.name}_finger{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.009, 0.03, 0],
                          pos=[0.0, y, 0.085], material=tex, contype=0, conaffinity=0)
        body.add_site(name=self.name, type=box, pos=[-0.0135, 0.0, 0.0], size=[0.012, 0.012, 0.001],
                      quat=[math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0], rgba=[1, 0.2, 0.2, 1])  # normal: -x


@dataclass(frozen=True)
class Episode:
    """One stimulus at one place: oscillating from `start` to `start + move` s, then at rest until `end`."""

    start: float
    move: float
    end: float
    centre: tuple[float, float, float]
    axis: tuple[float, float, float]
    amplitude: float
    frequency: float


def _uniform(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(r[0], r[1]))


def camera_params(p: AttendParams, fov_h_deg: float, fov_v_deg: float) -> AttendParams:
    """The stimuli's directions for a fixed camera: within 80% of its half fields of view about its axis."""
    return replace(p, azimuth_deg=(-0.4 * fov_h_deg, 0.4 * fov_h_deg), elevation_deg=(-0.4 * fov_v_deg,
                                                                                          0.4 * fov_v_deg))


def view_frame(cam_xmat: np.ndarray) -> np.ndarray:
    """(3, 3) rotation whose columns are a camera's forward, left and up (world frame): the axes `plan` draws
    azimuth (about up, left positive) and elevation in. MuJoCo cameras look along their -z, image up is +y."""
    r = np.asarray(cam_xmat, float).reshape(3, 3)
    forward, up = -r[:, 2], r[:, 1]
    return np.column_stack([forward, np.cross(up, forward), up])


def plan(rng: np.random.Generator, p: AttendParams, n: int, neck: np.ndarray, duration: float,
         frame: np.ndarray | None = None) -> list[list[Episode]]:
    """Each of `n` stimuli's episodes covering [0, duration] s, in its own azimuth sector (see the module);
    azimuth and elevation in the axes of `frame` (3, 3) (columns forward, left, up; default the torso's)."""
    lo, hi = p.azimuth_deg
    width = (hi - lo) / n
    out = []
    for k in range(n):
        sector = (lo + k * width + SECTOR_GAP / 2, lo + (k + 1) * width - SECTOR_GAP / 2)
        if sector[0] > sector[1]:
            sector = (lo + (k + 0.5) * width,) * 2
        t, eps = _uniform(rng, (0.0, min(p.rest_s[1], duration / 2))), []  # stimuli start at different times
        while t < duration or not eps:
            az, el = math.radians(_uniform(rng, sector)), math.radians(_uniform(rng, p.elevation_deg))
            ray = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
            if frame is not None:
                ray = frame @ ray
            centre = neck + _uniform(rng, p.distance) * ray
            side = np.cross([0.0, 0.0, 1.0], ray)  # across the line of sight: horizontal, or up and down
            up = np.cross(ray, side)
            a = rng.uniform(0, math.pi)
            axis = math.cos(a) * side / np.linalg.norm(side) + math.sin(a) * up / np.linalg.norm(up)
            move, rest = _uniform(rng, p.move_s), _uniform(rng, p.rest_s)
            eps.append(Episode(t, move, t + move + rest, tuple(centre.tolist()), tuple(axis.tolist()),
                               _uniform(rng, p.amplitude), _uniform(rng, p.frequency_hz)))
            t += move + rest
        out.append(eps)
    return out


def positions(episodes: Sequence[Episode], t: np.ndarray) -> np.ndarray:
    """(len(t), 3) m: a stimulus' position at times `t` (s) (before its first episode: at the first's centre)."""
    t = np.asarray(t, float)
    out = np.empty((len(t), 3))
    starts = np.array([e.start for e in episodes])
    which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(episodes) - 1)
    for i, (ti, k) in enumerate(zip(t.tolist(), which.tolist())):
        e = episodes[k]
        local = min(max(ti - e.start, 0.0), e.move)  # at rest after the movement, where it ended
        out[i] = np.add(e.centre, e.amplitude * math.sin(2 * math.pi * e.frequency * local) * np.array(e.axis))
    return out


class AttentionBehaviour:
    """The attention session (see the module docstring)."""

    def __init__(self, cfg: AttendConfig):
        self.cfg = cfg
        p = cfg.attend
        colours = ((0.1, 0.3, 0.9), (0.1, 0.6, 0.2), (0.8, 0.5, 0.0), (0.6, 0.1, 0.6))
        self.stimuli = [Stimulus(f"stimulus_{k + 1}", p.size, colours[k]) for k in range(p.objects)]
        self.stimuli.append(Stimulus(HAND, p.size, (0.75, 0.45, 0.3), hand=True))
        self._log = None
        self.robot: FileRobot | None = None
        self.camera: SceneCamera | None = None
        if cfg.robot_file is not None:  # a robot from a file, watched by a scene camera
            self.robot, self.camera = watched_robot(cfg)

    def parts(self) -> list[Part]:
        robot = [self.robot, self.camera] if self.robot is not None and self.camera is not None else []
        return [*robot, *self.stimuli]

    def attach_log(self, log: object) -> None:
        """Called by the frame loop with the session's log: registers `/attention/saliency`."""
        self._log = log
        log.add_json_topic(TOPIC_SALIENCY, SCHEMA_SALIENCY, json.dumps(SALIENCY_JSON_SCHEMA))  # type: ignore[attr-defined]

    def reset(self, world: World, rng: np.random.Generator) -> Setup:
        from sensorimotor.recorder.perception.camera import CameraImager
        from sensorimotor.recorder.perception.motion import MotionDetector
        from sensorimotor.recorder.perception.vision import Intrinsics

        cfg = self.cfg
        self.world = world
        q0 = world.rest_pose()
        heads = next((r.spec.head for r in world.robots if r.spec.head), ())
        if heads and tuple(heads) != tuple(HEAD_JOINTS):
            raise UsageError(f"attention turns the Nao's head ({', '.join(HEAD_JOINTS)}); this world's head has "
                             f"{', '.join(heads)}")
        self.head = [world.index(j) for j in heads]
        v = cfg.vision
        attend, frame = cfg.attend, None
        if self.head:
            q0[self.head] = START_HEAD  # the camera 28° below the horizon: the middle of the stimuli's elevations
            world.set_pose(q0)
            neck = self.neck = world.data.xpos[world.body(NECK_BODY)].copy()
        else:  # a fixed camera (a robot without a head): the sphere at the camera, the stimuli in its view
            assert self.robot is not None and self.camera is not None, "a world without a head is a file robot's"
            v = self.camera.vision(cfg.vision, self.robot.workspace)
            world.set_pose(q0)
            neck = self.neck = world.data.cam_xpos[world.camera].copy()
            fov_h = math.degrees(2 * math.atan(math.tan(math.radians(v.fov_v_deg) / 2) * v.width / v.height))
            attend = camera_params(cfg.attend, fov_h, v.fov_v_deg)
            frame = view_frame(world.data.cam_xmat[world.camera])
        self.vision = v
        self.duration = cfg.duration
        self.frames = round(cfg.duration * cfg.fps)
        self.episodes = plan(rng, attend, len(self.stimuli), neck, cfg.duration, frame)
        self.mocap = tuple(world.mocap[s.name] for s in self.stimuli)
        self.steps = round(1 / (cfg.fps * cfg.timestep))
        self.dt = cfg.timestep
        for k, m in enumerate(self.mocap):
            world.data.mocap_pos[m] = positions(self.episodes[k], np.zeros(1))[0]
        mujoco.mj_kinematics(world.model, world.data)
        k = Intrinsics.from_fov(v.width, v.height, v.fov_v_deg)
        self.k = k
        self.imager = CameraImager(world, k.width, k.height, v.fov_v_deg)
        self.detector = MotionDetector((k.width, k.height), cfg.motion)
        self.scale = (k.width / cfg.motion.width, k.height / cfg.motion.height)
        self.sphere = EgoSphere(cfg.attention)
        self.aim = HeadAim(world, k.fx, k.fy, k.cx, k.cy, self.head) if self.head else None
        self.every = max(1, round(cfg.fps / cfg.saliency.rate))
        self.targets = q0.copy()
        self._prev_head: np.ndarray | None = None
        self.iterations = 0
        self.shifts = 0
        params = {"attend": asdict(attend), "attention": cfg.attention.to_dict(),
                  "saliency": cfg.saliency.to_dict(), "motion": cfg.motion.to_dict(),
                  "neck": NECK_BODY if self.head else None, "egosphere_centre": [round(float(x), 9) for x in neck],
                  "saliency_topic": TOPIC_SALIENCY,
                  "stimuli": {s.name: [asdict(e) for e in self.episodes[i]] for i, s in enumerate(self.stimuli)}}
        if self.robot is not None and self.camera is not None:
            params |= {"robot_file": self.robot.describe(), "scene_camera": self.camera.to_dict()}
        where = "" if self.robot is None else f", robot {self.robot.name} watched by its scene camera"
        return Setup(label="motion", robot="human", effector=HAND, arm=None, q0=q0, frames=self.frames,
                     params=params, track_effector=False, moving_bodies=tuple(s.name for s in self.stimuli),
                     max_speed=None if self.head else world.max_speed(), vision=None if self.head else v,
                     intro=f"attend: {cfg.attend.objects} object(s) and a hand, ego-sphere depth "
                           f"{cfg.attention.depth}, seed {cfg.seed}{where}")

    def _attend(self, frame: int) -> None:
        """One attention iteration on the current state (see the module docstring)."""
        import cv2

        w, c = self.world, self.cfg.motion
        rgb = self.imager.render()
        small = cv2.cvtColor(cv2.resize(rgb, (c.width, c.height), interpolation=cv2.INTER_AREA), cv2.COLOR_RGB2GRAY)
        q = w.data.qpos[w.joint_qpos].copy()
        head = q[self.head]
        still = self._prev_head is not None and bool(np.all(np.abs(head - self._prev_head) < c.still_rad))
        self._prev_head = head
        found = self.detector.blobs(small)  # always: the next pair's first image
        blobs = found if still else []  # the head's own motion moves the whole image
        uv, values = blob_saliency(blobs, self.scale, self.cfg.saliency)
        rot = w.data.cam_xmat[w.camera].reshape(3, 3)
        dirs = pixel_rays(uv, self.k.fx, self.k.fy, self.k.cx, self.k.cy, rot)
        before = self.sphere.attended
        attended = self.sphere.update(dirs, values)
        self.iterations += 1
        if attended >= 0 and attended != before:
            self.shifts += 1
            if self.aim is not None:  # a fixed camera has no head to turn
                self.targets[self.head] = self.aim.angles(self.sphere.nodes[attended], q)
        if self._log is not None:
            rep = self.sphere.decided
            nodes = np.flatnonzero(rep > 1e-3)
            msg = {"frame": frame, "depth": self.cfg.attention.depth, "attended": attended, "blobs": len(blobs),
                   "nodes": nodes.tolist(), "saliency": np.round(rep[nodes], 4).tolist()}
            self._log.json(round(frame * 1e9 / self.cfg.fps), TOPIC_SALIENCY, msg)  # type: ignore[attr-defined]

    def step(self, t: float, frame: int, obs: Observation) -> Action:
        if frame % self.every == 0:
            self._attend(frame)
        local = t + self.dt * np.arange(1, self.steps + 1)
        pos = np.stack([positions(e, local) for e in self.episodes], axis=1)
        # every stimulus turned to face the neck (the palm's front is its -x face)
        yaw = np.arctan2(pos[..., 1] - self.neck[1], pos[..., 0] - self.neck[0])
        quat = np.stack([np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)], axis=-1)
        return Action(self.targets.copy(), drive=StepDrive(mocap_pos=pos, mocap_quat=quat, mocap=self.mocap))

    def close(self) -> None:
        """Free the renderer (the frame loop calls it when the session ends, interrupted or not)."""
        self.imager.close()
