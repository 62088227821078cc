"""Human demonstrations of actions on objects (thesis 4.3.5, Figs. 4.23 and 4.30): the robot watches.

A demonstrator's hand (a mocap body with a marker, `demonstrator_hand`) performs one action per episode on one
of the objects on the table, along minimum-jerk paths: x(t) = a + (b - a) σ(s) + w β(s), s = t / T, with the
minimum-jerk profile σ = 10 s^3 - 15 s^4 + 6 s^5 along the chord and, on a curved path, a sideways arc
β = 64 s^3 (1 - s)^3 peaking at w mid-way (both at rest, with zero acceleration, at either end). Each episode
draws its start point, speed (the duration is the path length over a mean speed) and curvature.

- *approach*: from a point in front of the robot (within `reach` of the object, coming from ahead of it) to
  the object: the hand ends resting on it (its centre `grasp_height` above the top face);
- *displace*: from the object, carrying it along an arc that lifts it, to a free place on the table, where
  it stays: the object follows the hand kinematically while carried (`behaviour.Carry`: a mocap object is
  put where the hand's marker went plus the grasp offset, after every frame). A weld would have pulled a
  free body after the hand through the contact solver, with a lag and a sag that depend on the solver's
  softness; a kinematic object is exactly where it was put, before, during and after;
- *withdraw*: from the object to a point like an approach's start.

Between episodes the hand moves (unlabelled, arching over the objects) to the next episode's start and
rests. `mixed` draws the action and the target of each episode (every combination once per shuffled round,
`actions.episode_plan`). The hand's marker is kept turned toward the robot's head, as a person showing a robot
its hand would. The robot does not move its arms; its head tracks the demonstrator's hand (the session's
effector), searching for it when it is lost. Every episode is a labelled segment (action, target object,
episode).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import ClassVar

import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.behaviour import Action, Carry, Event, Setup, StepDrive, check_clock
from sensorimotor.recorder.gaze import GazeConfig
from sensorimotor.recorder.actions import ACTIONS, check_action, check_episodes, check_objects, episode_plan, \
    object_names
from sensorimotor.recorder.objects import ObjectScene, Placement, Table, aim_head, box_objects, pose, quat_z_to
from sensorimotor.recorder.parts import MocapHand, Part
from sensorimotor.recorder.vision import Camera, Observation, VisionConfig
from sensorimotor.recorder.world import World

DEMONSTRATOR = "demonstrator_hand"


@dataclass(frozen=True)
class DemoParams:
    """Every parameter of the demonstrator (recorded in the session metadata). Lengths in m, angles in deg.

    Attributes:
        reach: (min, max) distance from the object's grasp point to an approach's start / a withdraw's end.
        azimuth, elevation: (min, max) direction of that point from the grasp point, about +x (ahead of the
            robot) and above the horizontal. Low and wide: the head centres the hand, and an object more than
            about 24° below it leaves the image (the camera's vertical half field of view), so hands coming
            from high above would be seen with their target only near the end.
        speed: (min, max) m/s, mean speed of a movement: its duration is its length over a speed drawn here.
        duration: (min, max) s of a movement.
        curved_fraction: share of approach / withdraw movements with a sideways arc of `bulge` m.
        lift: (min, max) how high a displaced object is lifted mid-way; displace: (min, max) how far it goes.
        grasp_height: the hand's centre above an object's top face when it is at the object.
        clearance: the hand's surface keeps this far from the objects it does not act on.
        transfer_speed, transfer_lift: the unlabelled moves between episodes (m/s, arch height m).
        pause: (min, max) s of rest after every movement; start_hold: s at rest before the first.
        home: where the hand starts, ahead of the robot.
        radius: the hand's size (a sphere).
    """

    reach: tuple[float, float] = (0.08, 0.15)
    azimuth: tuple[float, float] = (-90.0, 90.0)
    elevation: tuple[float, float] = (-5.0, 30.0)
    speed: tuple[float, float] = (0.10, 0.25)
    duration: tuple[float, float] = (0.6, 2.4)
    curved_fraction: float = 0.5
    bulge: tuple[float, float] = (0.015, 0.04)
    lift: tuple[float, float] = (0.02, 0.05)
    displace: tuple[float, float] = (0.04, 0.12)
    grasp_height: float = 0.02
    clearance: float = 0.01
    transfer_speed: float = 0.3
    transfer_lift: float = 0.04
    pause: tuple[float, float] = (0.3, 0.6)
    start_hold: float = 0.5
    home: tuple[float, float, float] = (0.30, 0.0, 0.06)
    radius: float = 0.018


def _demo_placement() -> Placement:
    return Placement(x=(0.12, 0.20), y=(0.0, 0.16), both_sides=True)


@dataclass(frozen=True)
class DemoConfig:
    """A demonstration session (`sensorimotor record demo`).

    Attributes:
        action: approach, displace, withdraw, or mixed (drawn per episode).
        objects: 1 or 2 objects on the table; episodes: demonstrations to record; seed: of every random choice.
    """

    kind: ClassVar[str] = "demo"
    action: str = "mixed"
    objects: int = 2
    episodes: int = 10
    seed: int = 0
    fps: int = 25
    timestep: float = 0.002
    tool: bool = False
    demo: DemoParams = field(default_factory=DemoParams)
    placement: Placement = field(default_factory=_demo_placement)
    table: Table = field(default_factory=Table)
    vision: VisionConfig = field(default_factory=VisionConfig)
    gaze: GazeConfig = field(default_factory=GazeConfig)

    def validate(self) -> DemoConfig:
        check_action(self.action)
        check_objects(self.objects)
        check_episodes(self.episodes)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise UsageError(f"invalid seed {self.seed!r}: use an integer >= 0")
        check_clock(self.fps, self.timestep)
        if not 0.0 <= self.demo.curved_fraction <= 1.0:
            raise UsageError(f"invalid curved fraction {self.demo.curved_fraction}: use 0 to 1")
        return self


@dataclass(frozen=True)
class Arc:
    """A minimum-jerk movement from `a` to `b` (3,) m in `duration` s with a sideways arc `bulge` (3,) m at
    mid-way (zero for a straight one); see the module docstring."""

    a: np.ndarray
    b: np.ndarray
    bulge: np.ndarray
    duration: float

    def position(self, t: np.ndarray) -> np.ndarray:
        """(n, 3) m at times t (n,) s, clipped to [0, duration]."""
        s = np.clip(np.asarray(t, float) / self.duration, 0.0, 1.0)[:, None]
        sigma = s**3 * (10 - 15 * s + 6 * s**2)
        beta = 64 * s**3 * (1 - s) ** 3
        return self.a + (self.b - self.a) * sigma + self.bulge * beta

    @property
    def length(self) -> float:
        p = self.position(np.linspace(0, self.duration, 65))
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


@dataclass(frozen=True)
class Movement:
    """One planned movement of the hand: frames [start, start + frames), its path, and when labelled, the
    action, its target object (index) and the episode; `carry`: the target object moves with the hand."""

    start: int
    frames: int
    path: Arc
    action: str | None = None
    target: int = -1
    episode: int = -1
    carry: bool = False


def _box_distance(points: np.ndarray, centre: np.ndarray, quat: np.ndarray, half: np.ndarray) -> np.ndarray:
    """(n,) m from points (n, 3) to a box yawed by `quat` (wxyz, about z) with half sizes `half` (3,)."""
    yaw = 2 * math.atan2(float(quat[3]), float(quat[0]))
    c, s = math.cos(yaw), math.sin(yaw)
    r = points - centre
    local = np.column_stack([c * r[:, 0] + s * r[:, 1], -s * r[:, 0] + c * r[:, 1], r[:, 2]])
    return np.linalg.norm(np.maximum(np.abs(local) - half, 0.0), axis=1)


def quats_z_to(u: np.ndarray) -> np.ndarray:
    """(n, 4) wxyz rotations taking +z onto each row of `u` (n, 3) (not necessarily unit)."""
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    q = np.column_stack([1.0 + u[:, 2], -u[:, 1], u[:, 0], np.zeros(len(u))])
    return q / np.linalg.norm(q, axis=1, keepdims=True)


class DemonstrationBehaviour:
    """The demonstrator (see the module docstring)."""

    def __init__(self, cfg: DemoConfig):
        self.cfg = cfg
        self.p = cfg.demo
        self.names = object_names(cfg.objects)

    def parts(self) -> list[Part]:
        return [self.cfg.table, *box_objects(self.cfg.objects),
                MocapHand(DEMONSTRATOR, pos=self.p.home, marker=DEMONSTRATOR, radius=self.p.radius)]

    # -- planning ---------------------------------------------------------------------------------
    def _grasp(self, pos: np.ndarray, k: int) -> np.ndarray:
        return pos + np.array([0.0, 0.0, self.scene.half[k][2] + self.p.grasp_height])

    def _clear(self, points: np.ndarray, skip: int = -1, carried: np.ndarray | None = None,
               carried_k: int = -1) -> bool:
        """Whether hand positions `points` (n, 3) keep clear of the robot, the table and the objects other than
        `skip` (the target, which the hand may touch but not enter); `carried`: (n, 3) positions of the carried
        object `carried_k`, which must stay on or above the table and clear of the others."""
        p, sc = self.p, self.scene
        table = self.cfg.table
        if (points[:, 0] < table.front - 0.01).any() or (points[:, 2] - p.radius < table.top - 1e-9).any():
            return False
        for k in range(len(self.names)):
            if k == carried_k:
                continue
            d = _box_distance(points, self.pos[k], self.quat[k], sc.half[k])
            if (d < (p.radius - 1e-3 if k == skip else p.radius + p.clearance)).any():
                return False
            if carried is not None:
                gap = np.linalg.norm(carried[:, :2] - self.pos[k][:2], axis=1)
                if (gap < self.cfg.placement.min_gap - 0.01).any():
                    return False
        if carried is not None and (carried[:, 2] - sc.half[carried_k][2] < table.top - 1e-9).any():
            return False
        return True

    def _timed(self, a: np.ndarray, b: np.ndarray, bulge: np.ndarray, speed: float) -> Arc:
        lo, hi = self.p.duration
        length = Arc(a, b, bulge, 1.0).length
        n = max(2, round(min(max(length / speed, lo), hi) * self.cfg.fps))
        return Arc(a, b, bulge, n / self.cfg.fps)

    def _sideways(self, rng: np.random.Generator, a: np.ndarray, b: np.ndarray, size: float,
                  up: bool = False) -> np.ndarray:
        """(3,) a random offset of `size` m across the chord a -> b (upward when `up`)."""
        chord = (b - a) / max(np.linalg.norm(b - a), 1e-9)
        for _ in range(20):
            v = rng.standard_normal(3)
            if up:
                v[2] = abs(v[2]) + 0.5
            v -= chord * (v @ chord)
            if np.linalg.norm(v) > 1e-6:
                return v / np.linalg.norm(v) * size
        return np.zeros(3)

    def _away(self, rng: np.random.Generator, g: np.ndarray, k: int) -> Arc | None:
        """A straight or curved path from a point ahead (an approach's start) to the grasp point `g` of object
        k, or None when the drawn one is not clear."""
        p = self.p
        r = rng.uniform(*p.reach)
        az, el = math.radians(rng.uniform(*p.azimuth)), math.radians(rng.uniform(*p.elevation))
        s = g + r * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        curved = bool(rng.random() < p.curved_fraction)
        bulge = self._sideways(rng, s, g, rng.uniform(*p.bulge)) if curved else np.zeros(3)
        arc = self._timed(s, g, bulge, rng.uniform(*p.speed))
        if s[0] > 0.45 or abs(s[1]) > 0.28:
            return None
        pts = arc.position(np.linspace(0, arc.duration, 40))
        return arc if self._clear(pts, skip=k) else None

    def _transfer(self, a: np.ndarray, b: np.ndarray, skip: int) -> Arc:
        p = self.p
        lift = np.array([0.0, 0.0, p.transfer_lift if np.linalg.norm(b - a) > 0.02 else 0.0])
        arc = self._timed(a, b, lift, p.transfer_speed)
        for extra in (0.0, 0.04, 0.08):  # arch higher until it clears every object
            arc = self._timed(a, b, lift + (0, 0, extra), p.transfer_speed)
            if self._clear(arc.position(np.linspace(0, arc.duration, 40)), skip=skip):
                return arc
        return arc  # the hand passes over an object it cannot clear: it cannot hit anything (nothing collides)

    def _displace(self, rng: np.random.Generator, k: int, g: np.ndarray) -> tuple[Arc, np.ndarray] | None:
        p, place = self.p, self.cfg.placement
        for _ in range(200):  # a free place of the table, `displace` from where it is
            xy = place.sample_xy(rng, 1.0)
            new = np.array([xy[0], xy[1], self.pos[k][2]])
            if p.displace[0] <= np.linalg.norm(new - self.pos[k]) <= p.displace[1] and all(
                    np.linalg.norm(new[:2] - self.pos[j][:2]) >= place.min_gap for j in range(len(self.names)) if j != k):
                break
        else:
            return None
        g2 = self._grasp(new, k)
        bulge = np.array([0.0, 0.0, rng.uniform(*p.lift)])
        if rng.random() < p.curved_fraction:
            bulge += self._sideways(rng, g, g2, rng.uniform(*p.bulge))
        chord = (g2 - g) / max(np.linalg.norm(g2 - g), 1e-9)
        bulge -= chord * (bulge @ chord)  # across the chord only: the arc's ends stay where they are
        arc = self._timed(g, g2, bulge, rng.uniform(*p.speed))
        pts = arc.position(np.linspace(0, arc.duration, 40))
        carried = pts - (g - self.pos[k])
        return (arc, new) if self._clear(pts, skip=-1, carried=carried, carried_k=k) else None

    def _plan(self, rng: np.random.Generator) -> list[Movement]:
        cfg, p, fps = self.cfg, self.p, self.cfg.fps
        stream = episode_plan(cfg.action, self.names, rng)
        plan = [next(stream) for _ in range(cfg.episodes)]
        hand = np.array(p.home, float)
        frame = round(p.start_hold * fps)
        moves: list[Movement] = []

        def add(path: Arc, **label) -> None:
            nonlocal frame, hand
            moves.append(Movement(frame, round(path.duration * fps), path, **label))
            frame += round(path.duration * fps) + round(rng.uniform(*p.pause) * fps)
            hand = path.b.copy()

        for episode, (action, target) in enumerate(plan):
            k = self.names.index(target)
            g = self._grasp(self.pos[k], k)
            for _ in range(500):
                if action == "approach":
                    arc = self._away(rng, g, k)
                    start = arc.a if arc is not None else None
                elif action == "withdraw":
                    back = self._away(rng, g, k)
                    arc = Arc(back.b, back.a, back.bulge, back.duration) if back is not None else None
                    start = g
                else:
                    out = self._displace(rng, k, g)
                    arc, start = (out[0], g) if out is not None else (None, None)
                if arc is not None:
                    break
            else:
                raise UsageError(f"the demonstrator found no clear path for {action} on {target} "
                                 f"(episode {episode}); try another seed")
            if np.linalg.norm(hand - start) > 1e-6:
                add(self._transfer(hand, start, skip=k))
            add(arc, action=action, target=k, episode=episode, carry=action == "displace")
            if action == "displace":
                self.pos[k] = out[1]
        self.frames = frame
        return moves

    def reset(self, world: World, rng: np.random.Generator) -> Setup:
        cfg = self.cfg
        self.world = world
        self.scene = ObjectScene(world.model, world.data, cfg.table, self.names)
        world.set_pose(world.rest_pose())
        self.scene.place(rng, cfg.placement, 1.0)
        start = [self.scene.pos(k) for k in range(len(self.names))]
        self.pos = [p.copy() for p in start]
        self.quat = [world.data.mocap_quat[m].copy() for m in self.scene.mocap]
        self.camera_at = world.data.cam_xpos[world.camera].copy()  # where the hand's marker looks (head at rest)
        self.moves = self._plan(rng)
        self.steps = round(1 / (cfg.fps * cfg.timestep))
        self.dt = cfg.timestep
        self.hand = world.mocap[DEMONSTRATOR]
        self.site = world.model.site(DEMONSTRATOR).id
        home = np.array(self.p.home, float)
        world.data.mocap_pos[self.hand] = home
        world.data.mocap_quat[self.hand] = quat_z_to(self.camera_at - home)
        self._hold = home
        self._next = 0
        self._current: Movement | None = None
        # the head starts looking at the hand (then tracks it)
        camera = Camera(world, cfg.vision)
        q0 = aim_head(world, camera, home, world.rest_pose())
        pose(world, q0)
        self.targets = world.rest_pose()
        counts = {a: sum(1 for m in self.moves if m.action == a) for a in ACTIONS}
        params = {"demo": asdict(self.p), "placement": cfg.placement.to_dict(), "table": asdict(cfg.table),
                  "objects": {n: [round(float(v), 6) for v in start[i]] for i, n in enumerate(self.names)},
                  "episodes": cfg.episodes, "actions": counts}
        return Setup(label=cfg.action, robot="human", effector=DEMONSTRATOR, arm=None, q0=q0, frames=self.frames,
                     params=params, moving_bodies=(DEMONSTRATOR,),
                     intro=f"demonstration: {cfg.action}, {cfg.episodes} episodes on {cfg.objects} object(s) "
                           f"({', '.join(f'{a} {n}' for a, n in counts.items() if n)}), seed {cfg.seed}")

    def step(self, t: float, frame: int, obs: Observation) -> Action:
        events = []
        cur = self._current
        if cur is not None and frame >= cur.start + cur.frames:
            if cur.action:
                events.append(Event("end", cur.action, self.names[cur.target], cur.episode))
            self._hold = cur.path.b
            self._current = cur = None
        if cur is None and self._next < len(self.moves) and frame >= self.moves[self._next].start:
            cur = self._current = self.moves[self._next]
            self._next += 1
            if cur.action:
                events.append(Event("start", cur.action, self.names[cur.target], cur.episode))
        if cur is None:
            pos = np.broadcast_to(self._hold, (self.steps, 3))
        else:
            local = (frame - cur.start) / self.cfg.fps + self.dt * np.arange(1, self.steps + 1)
            pos = cur.path.position(local)
        quat = quats_z_to(self.camera_at - pos)
        carry = ()
        if cur is not None and cur.carry:
            k = cur.target
            offset = -np.array([0.0, 0.0, self.scene.half[k][2] + self.p.grasp_height])
            carry = (Carry(self.scene.mocap[k], self.site, tuple(offset)),)
        return Action(self.targets, events, StepDrive(mocap_pos=pos[:, None, :], mocap_quat=quat[:, None, :],
                                                      mocap=(self.hand,)), carry)
