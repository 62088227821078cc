"""The robot's own exploration of objects (thesis 4.3.5, Fig. 4.24): approach, displace, withdraw.

As in the thesis, exploring an object repeats: (1) set the arm to a *starting configuration* whose hand is
close to the object; (2) move the arm to a *random configuration*; (3) return to the starting configuration
with the robot's own controller, the head gazing at the hand all along (it tracks the effector marker as in
babbling). The robot's controller is the servo model of every Nao session: the joints' setpoints move toward
the commanded configuration no faster than `speed`, and the segment lasts until they have arrived and the
arm has settled (`settle`), so every segment starts and ends at rest.

- *approach* is logged on the way back (3), *withdraw* on the way out (2);
- *displace*: the object is held in the hand (it follows the hand marker kinematically, kept level:
  `behaviour.Carry`) through a few iterations of (2) and a last move that puts it down on a free place of
  the table, where it stays; the segment covers all of them.

Configurations are planned at reset, each kept only when the arm (and a carried object) stays clear of the
table and the objects along the servo path, and both the hand's and the object's markers would be seen from
the head looking at the hand: a starting configuration by inverse kinematics (the hand point 3.5–5.5 cm from
the object's marker, above the box, beside or beyond it as the head sees it, its marker turned toward the
head), a random configuration by a
uniform draw around it (hand 8–20 cm from the object). An episode is one labelled action on one target
object; the unlabelled moves between them take the arm where the next one starts (e.g. out to a random
configuration before an approach). Each episode's action (`mixed`) and target object is the one recorded
least so far, in labelled frames (ties drawn at random), so that the three actions get about the same
amount of data, as in the thesis (12,951–15,679 samples per action), although a displacement (pick up,
move, put down) lasts several times as long as an approach. The session lasts `duration`; episodes that
would not end in it are not started.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import ClassVar

import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.actions import ACTIONS, check_action, check_objects, object_names
from sensorimotor.recorder.behaviour import Action, Carry, Event, Setup, StepDrive, check_clock
from sensorimotor.recorder.exploration_plan import ExploreParams, NoPlan, Planner
from sensorimotor.recorder.gaze import GazeConfig
from sensorimotor.recorder.nao import HAND_MARKERS, arm_parts, check_arm
from sensorimotor.recorder.objects import ObjectScene, Placement, Table, aim_head, box_objects
from sensorimotor.recorder.parts import Part
from sensorimotor.recorder.vision import Observation, VisionConfig
from sensorimotor.recorder.world import World

MAX_DURATION = 24 * 3600.0


@dataclass(frozen=True)
class ExploreConfig:
    """An object-exploration session (`sensorimotor record explore`).

    Attributes:
        action: approach, displace, withdraw, or mixed (drawn per episode).
        duration: simulated s; arm: the exploring arm (its objects are placed on its side of the table);
        objects: 1 or 2; seed: of every random choice.
    """

    kind: ClassVar[str] = "explore"
    action: str = "mixed"
    duration: float = 60.0
    arm: str = "left"
    objects: int = 1
    seed: int = 0
    fps: int = 25
    timestep: float = 0.002
    tool: bool = False
    explore: ExploreParams = field(default_factory=ExploreParams)
    placement: Placement = field(default_factory=Placement)
    table: Table = field(default_factory=Table)
    vision: VisionConfig = field(default_factory=VisionConfig)
    gaze: GazeConfig = field(default_factory=GazeConfig)

    def validate(self) -> ExploreConfig:
        check_action(self.action)
        check_arm(self.arm)
        check_objects(self.objects)
        d = self.duration
        if isinstance(d, bool) or not (isinstance(d, (int, float)) and math.isfinite(d) and 0 < d <= MAX_DURATION):
            raise UsageError(f"invalid duration {d!r}: it must be a positive number of seconds, at most 24 h")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise UsageError(f"invalid seed {self.seed!r}: use an integer >= 0")
        check_clock(self.fps, self.timestep)
        if not 0.05 <= self.explore.speed <= 4.0:
            raise UsageError(f"invalid exploration speed {self.explore.speed} rad/s: use 0.05 to 4")
        return self


@dataclass
class Leg:
    """One commanded move of the arm: from frame `start` for `frames` frames toward `goal` (4,) rad."""

    start: int
    frames: int
    goal: np.ndarray


@dataclass
class Window:
    """A labelled segment: frames [start, end), action on object `target` (index), episode."""

    start: int
    end: int
    action: str
    target: int
    episode: int


class ExplorationBehaviour:
    """The exploring robot (see the module docstring)."""

    #: Set by the frame loop to its stop flag: planning ends at once on Ctrl-C/SIGTERM (the session then ends too).
    stop: Callable[[], bool] | None = None

    def __init__(self, cfg: ExploreConfig):
        self.cfg = cfg
        self.names = object_names(cfg.objects)

    def parts(self) -> list[Part]:
        return [self.cfg.table, *box_objects(self.cfg.objects)]

    def _episode(self, rng: np.random.Generator, plan: Planner, action: str, k: int, q: np.ndarray,
                 where: tuple[str, int], frame: int) -> tuple[list[Leg], int, int, tuple[str, int], tuple | None]:
        """Plan one episode from configuration `q` at `frame`: (legs, labelled start frame, end frame, where the
        arm ends, (place, new starting configuration) of a displaced object or None). Raises `NoPlan`."""
        p, sc, n = self.cfg.explore, plan.scene, len(self.names)
        start, rest = self.start, self.rest
        legs: list[Leg] = []

        def move(q_to: np.ndarray, at: int) -> int:
            f = plan.frames(legs[-1].goal if legs else q, q_to)
            legs.append(Leg(at, f, q_to.copy()))
            return at + f

        def to_start(at: int) -> int:
            """Unlabelled moves to object k's starting configuration (via a random one if need be)."""
            if where == ("start", k):
                return at
            if not plan.path_clear(q, start[k]):
                at = move(plan.random_config(rng, k, start[k], q, start[k]), at)
            return move(start[k], at)

        f = frame
        if action == "approach":  # out (unlabelled) unless already out, then back to the start (labelled)
            if where != ("random", k):
                f = move(plan.random_config(rng, k, start[k], q, start[k]), f)
            w0 = f
            return legs, w0, move(start[k], f), ("start", k), None
        if action == "withdraw":  # from the starting configuration out to a random one (labelled)
            w0 = f = to_start(f)
            out = plan.random_config(rng, k, start[k], start[k], start[k], away=True)
            return legs, w0, move(out, f), ("random", k), None
        # displace: from the starting configuration, the object lifted in the hand, moved, put down
        w0 = f = to_start(f)
        offset = rest[k] - plan.hand(start[k])
        cur = plan.lift(rng, k, start[k], offset)
        f = move(cur, f)
        for _ in range(int(rng.integers(p.carry_moves[0], p.carry_moves[1] + 1))):
            cur = plan.random_config(rng, k, cur, cur, None, carry=(k, offset))
            f = move(cur, f)
        others = [rest[j] for j in range(n) if j != k]
        for _ in range(100):
            down = plan.put_down(rng, k, cur, rest[k], offset, others)
            if down is not None:
                break
        else:
            raise NoPlan(f"no free place to put {self.names[k]} down")
        f = move(down[0], f)
        f = move(down[1], f)
        sc.put(k, down[2])
        return legs, w0, f, ("put", k), (down[2], plan.start_config(rng, k))  # the object is elsewhere now

    def _plan(self, rng: np.random.Generator, plan: Planner) -> None:
        cfg, p, fps = self.cfg, self.cfg.explore, self.cfg.fps
        total = max(1, round(cfg.duration * fps))
        sc = plan.scene
        n = len(self.names)
        self.rest = [sc.pos(k) for k in range(n)]  # where each object rests now
        try:
            self.start = [plan.start_config(rng, k) for k in range(n)]
        except NoPlan as exc:
            raise UsageError(f"{exc} for the {cfg.arm} arm; try another seed") from None
        actions = ACTIONS if cfg.action == "mixed" else (cfg.action,)
        labelled = {(a, j): 0 for a in actions for j in range(n)}  # frames recorded so far per (action, target)

        def draw(exclude: set) -> tuple[str, int] | None:
            """The (action, target) with the fewest labelled frames so far; ties drawn at random."""
            left = {c: v for c, v in labelled.items() if c not in exclude}
            if not left:
                return None
            least = min(left.values())
            ties = [c for c, v in left.items() if v == least]
            return ties[int(rng.integers(len(ties)))]

        action, k = draw(set())
        self.first_target = self.names[k]
        q = self.start[k].copy()  # the session starts in the first episode's starting configuration
        self.q_first = q.copy()
        where = ("start", k)  # the arm is at a ("start" | "random" | "put") configuration of object k
        frame = round(p.start_hold * fps)
        self.legs: list[Leg] = []
        self.windows: list[Window] = []
        self.drops: dict[int, int] = {}  # frame -> the object put down then
        self.episodes = 0
        self.replanned = 0
        shortest = round(p.settle * fps) + 1  # frames of the shortest possible episode
        while frame + shortest <= total and not (self.stop is not None and self.stop()):  # Ctrl-C: plan so far
            failed: set = set()
            while True:  # an episode that cannot be planned from here gives way to another
                for j in range(n):
                    sc.put(j, self.rest[j])
                try:
                    legs, w0, f, end_where, moved = self._episode(rng, plan, action, k, q, where, frame)
                    break
                except NoPlan as exc:
                    self.replanned += 1
                    if (action, k) not in failed:
                        # first, once: another starting configuration for the object, in case it was the obstacle
                        try:
                            self.start[k] = plan.start_config(rng, k)
                            if where[1] == k:  # the arm is where the old one led
                                where = ("other", k)
                            failed.add((action, k))
                            continue
                        except NoPlan:
                            pass
                    failed.add((action, k))
                    nxt = draw(failed)
                    if nxt is None:
                        raise UsageError(f"the {cfg.arm} arm found no way to go on exploring at "
                                         f"{frame / fps:.1f} s ({exc}); try another seed") from None
                    action, k = nxt
            if f > total:  # an episode that would not end within the session is not started
                break
            self.legs += legs
            self.windows.append(Window(w0, f, action, k, self.episodes))
            labelled[action, k] += f - w0
            if moved is not None:
                self.drops[f] = k
                self.rest[k], self.start[k] = moved
            q = self.legs[-1].goal.copy()
            where = end_where
            frame = f
            self.episodes += 1
            action, k = draw(set())
        for j in range(n):
            sc.put(j, self.rest[j])
        self.frames = total

    def reset(self, world: World, rng: np.random.Generator) -> Setup:
        cfg = self.cfg
        self.world = world
        self.scene = ObjectScene(world.model, world.data, cfg.table, self.names)
        world.set_pose(world.rest_pose())
        side = 1.0 if cfg.arm == "left" else -1.0
        self.scene.place(rng, cfg.placement, side)
        placed = [self.scene.pos(k) for k in range(len(self.names))]
        plan = Planner(world, cfg, self.names)
        for k in range(len(self.names)):
            plan.scene.put(k, placed[k], world.data.mocap_quat[self.scene.mocap[k]])
        self._plan(rng, plan)
        self.arm_idx = plan.idx
        self.site = plan.site
        self.targets = plan.full(self.q_first)
        q0 = aim_head(plan.w, plan.camera, plan.hand(self.q_first), self.targets)
        self.goal_at = {leg.start: leg.goal for leg in self.legs}
        self.events_at: dict[int, list[Event]] = {}
        for w in self.windows:
            self.events_at.setdefault(w.start, []).append(Event("start", w.action, self.names[w.target], w.episode))
        for w in self.windows:  # an end comes before a start at the same frame
            self.events_at.setdefault(w.end, []).insert(0, Event("end", w.action, self.names[w.target], w.episode))
        self.carry_windows = [w for w in self.windows if w.action == "displace"]
        self._carry: Carry | None = None
        self.steps = round(1 / (cfg.fps * cfg.timestep))
        max_speed = world.max_speed()
        max_speed[self.arm_idx] = cfg.explore.speed
        counts = {a: sum(1 for w in self.windows if w.action == a) for a in ACTIONS}
        params = {"explore": asdict(cfg.explore), "placement": cfg.placement.to_dict(), "table": asdict(cfg.table),
                  "objects": {n: [round(float(v), 6) for v in placed[i]] for i, n in enumerate(self.names)},
                  "episodes": self.episodes, "actions": counts, "replanned": self.replanned}
        return Setup(label=cfg.action, robot="nao", effector=HAND_MARKERS[cfg.arm], arm=cfg.arm, q0=q0,
                     frames=self.frames, params=params, max_speed=max_speed, moving_bodies=arm_parts(cfg.arm),
                     duration_requested=float(cfg.duration),
                     intro=f"object exploration: {cfg.action} with the {cfg.arm} arm on {cfg.objects} object(s), "
                           f"{self.episodes} episodes ({', '.join(f'{a} {n}' for a, n in counts.items() if n)}), "
                           f"seed {cfg.seed}")

    def step(self, t: float, frame: int, obs: Observation) -> Action:
        goal = self.goal_at.get(frame)
        if goal is not None:
            self.targets[self.arm_idx] = goal
        events = self.events_at.get(frame, ())
        drive = None
        d = self.world.data
        if frame in self.drops:  # the carried object is put down where the hand brought it, on the table
            k = self.drops[frame]
            self._carry = None
            pos = d.mocap_pos[self.scene.mocap[k]].copy()
            pos[2] = self.scene.rest_z(k)
            drive = StepDrive(mocap_pos=np.broadcast_to(pos, (self.steps, 1, 3)), mocap=(self.scene.mocap[k],))
        for w in self.carry_windows:
            if w.start == frame:  # it is taken where the hand is now
                m = self.scene.mocap[w.target]
                self._carry = Carry(m, self.site, tuple(d.mocap_pos[m] - d.site_xpos[self.site]))
        return Action(self.targets, events, drive, (self._carry,) if self._carry is not None else ())
