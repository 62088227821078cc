"""Planning the robot's exploration of objects (`exploration`), on a scratch copy of its world: starting and
random configurations, lifting and putting down, each checked along the servo path for clearance (the board, the
objects, the rest of the robot), visibility (both markers from the head looking at the hand) and, for approach and
withdraw, a distance to the object that falls or rises all the way. Lengths in m, angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from sensorimotor.recorder.world.ik import SiteIK
from sensorimotor.recorder.world.nao import HAND_MARKERS, arm_joints
from sensorimotor.recorder.behaviours.objects import ObjectScene, aim_head, pose, seen
from sensorimotor.recorder.behaviours.teaching import comfort_ranges
from sensorimotor.recorder.perception.vision import Camera
from sensorimotor.recorder.world.world import World


@dataclass(frozen=True)
class ExploreParams:
    """Every parameter of the exploration (recorded in the session metadata). Lengths in m.

    Attributes:
        speed: rad/s, the exploring arm's servo speed limit (its own controller).
        settle: s after the setpoints arrive before a segment ends (the arm comes to rest).
        near: (min, max) horizontal distance from the object's marker to the hand point in a starting
            configuration; near_height: (min, max) of the hand point above the object's top face.
        spread: rad, a random configuration is the starting one plus U(-spread, spread) per joint;
        far: (min, max) distance from its hand point to the object's centre.
        carry_moves: (min, max) random moves with the object in the hand before it is put down.
        lift: (min, max) how high the hand lifts the object before moving it, and lowers it to put it down.
        displace: (min, max) how far the object is put from where it was.
        table_margin: the arm's geoms (and a carried object) stay this far above the table.
        clearance: the arm's geoms stay this far from the objects.
        facing_deg: the hand marker's angle to the camera at a planned configuration stays below this.
        seen_share: a planned move is kept when both markers would be seen on this share of its way.
        slack: rad; a starting configuration is kept when both markers are also seen 4 times with every joint
            off by up to this much.
        monotone: an approach (withdraw) is kept when the hand–object distance falls (rises) on this share of
            the steps of its way.
        start_hold: s at rest in the first starting configuration before the first move.
    """

    speed: float = 0.8
    settle: float = 0.32
    near: tuple[float, float] = (0.035, 0.055)
    near_height: tuple[float, float] = (0.01, 0.03)
    spread: float = 1.0
    far: tuple[float, float] = (0.08, 0.20)
    carry_moves: tuple[int, int] = (1, 2)
    lift: tuple[float, float] = (0.03, 0.05)
    displace: tuple[float, float] = (0.04, 0.10)
    table_margin: float = 0.01
    clearance: float = 0.004
    facing_deg: float = 65.0
    seen_share: float = 0.8
    monotone: float = 0.9
    slack: float = 0.05
    start_hold: float = 0.4


class NoPlan(Exception):
    """A configuration or move the planner could not find (the episode gives way to another)."""


class Planner:
    """Configurations and their checks on a scratch copy of the world (the session's data is not touched)."""

    def __init__(self, world: World, cfg: Any, names: tuple[str, ...]):
        self.cfg, self.p = cfg, cfg.explore
        self.w = World(world.mjcf, world.robots)
        self.camera = Camera(self.w, cfg.vision)
        self.scene = ObjectScene(self.w.model, self.w.data, cfg.table, names)
        m = self.w.model
        self.joints = arm_joints(cfg.arm)
        self.idx = np.array([self.w.index(j) for j in self.joints])
        self.rest = self.w.rest_pose()
        base = m.qpos0.copy()
        base[np.arange(m.nq)[self.w.joint_qpos]] = self.rest
        self.marker = HAND_MARKERS[cfg.arm]
        self.ik = SiteIK(m, self.marker, self.joints, base_q=base)
        self.site = m.site(self.marker).id
        side = "L" if cfg.arm == "left" else "R"
        bodies = {m.body(side + b).id for b in ("Biceps", "ForeArm", "Hand")}
        self.arm_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in bodies]
        # the rest of the robot (torso, neck, head, the other arm), which the arm collides with
        self.body_geoms = [g for g in self.scene.robot_geoms if g not in self.arm_geoms
                           and m.geom_contype[g] | m.geom_conaffinity[g]]
        sc, p = self.scene, self.p

        def pairs(skip: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            rows = [(g, sc.table_geom, p.table_margin) for g in self.arm_geoms]
            rows += [(g, o, p.clearance) for g in self.arm_geoms
                     for o in self.body_geoms + [sc.geom[j] for j in range(len(names)) if j != skip]]
            a, b, margin = zip(*rows)
            return np.array(a), np.array(b), np.array(margin)

        self._pairs = pairs(-1)
        self._pairs_skip = [pairs(j) for j in range(len(names))]
        self.lower, self.upper = self.ik.lower, self.ik.upper
        pose(self.w, self.rest)
        self.camera_at = self.w.data.cam_xpos[self.w.camera].copy()
        self.cos_facing = math.cos(math.radians(self.p.facing_deg))
        self.step = self.p.speed / cfg.fps

    def full(self, q_arm: np.ndarray) -> np.ndarray:
        q = self.rest.copy()
        q[self.idx] = q_arm
        return q

    def kinematics(self, q_arm: np.ndarray) -> None:
        """Body and site poses (not the camera's) with the arm at `q_arm`, the rest of the robot at rest."""
        self.w.data.qpos[self.w.joint_qpos] = self.full(q_arm)
        mujoco.mj_kinematics(self.w.model, self.w.data)

    def hand(self, q_arm: np.ndarray) -> np.ndarray:
        self.kinematics(q_arm)
        return self.w.data.site_xpos[self.site].copy()

    def servo_path(self, a: np.ndarray, b: np.ndarray) -> tuple[int, np.ndarray]:
        """Frames the setpoints take from `a` to `b` (4,) and the setpoints (n + 1, 4) on the way."""
        n = max(1, math.ceil(float(np.max(np.abs(b - a))) / self.step - 1e-9))
        i = np.arange(n + 1)[:, None] * self.step
        return n, a + np.clip(b - a, -i, i)

    def frames(self, a: np.ndarray, b: np.ndarray) -> int:
        return self.servo_path(a, b)[0] + round(self.p.settle * self.cfg.fps)

    def clear(self, q_arm: np.ndarray, carry: tuple[int, np.ndarray] | None = None) -> bool:
        """Whether the arm at `q_arm` stays clear of the table, the objects and the rest of the robot (it would
        collide with the torso and be stopped short of the plan), and a carried object k (at the hand + offset)
        clear of the others and not below the table's top."""
        sc, p = self.scene, self.p
        self.kinematics(q_arm)
        if carry is not None:
            k, offset = carry
            sc.put(k, self.w.data.site_xpos[self.site] + offset)
            mujoco.mj_kinematics(self.w.model, self.w.data)
            if sc.gap_to_table(k) < -1e-3:  # it may slide on the table, never sink into it
                return False
            if not all(sc.apart(sc.geom[k], sc.geom[j], p.clearance) for j in range(len(sc.names)) if j != k):
                return False
        return self._pairs_apart(carry[0] if carry is not None else -1)

    def _pairs_apart(self, skip: int) -> bool:
        """The arm's geoms against the table, the rest of the robot and the objects but `skip`, each pair at
        least its margin apart: bounding spheres for all pairs at once, exact distances for the near ones."""
        a, b, margin = self._pairs if skip < 0 else self._pairs_skip[skip]
        m, d = self.w.model, self.w.data
        gap = np.linalg.norm(d.geom_xpos[a] - d.geom_xpos[b], axis=1) - m.geom_rbound[a] - m.geom_rbound[b]
        for i in np.flatnonzero(gap < margin):
            if self.scene.distance(int(a[i]), int(b[i]), float(margin[i]) + 0.01) < margin[i]:
                return False
        return True

    def path_clear(self, a: np.ndarray, b: np.ndarray, carry: tuple[int, np.ndarray] | None = None) -> bool:
        n, path = self.servo_path(a, b)
        for i in range(1, n + 1, 2):
            if not self.clear(path[i], carry):
                return False
        return self.clear(path[-1], carry)

    def monotone(self, a: np.ndarray, b: np.ndarray, k: int, sign: int) -> bool:
        """Whether the hand's distance to object k's marker changes with `sign` (+1 rising, -1 falling) on a share
        `monotone` of the servo path's steps from `a` to `b`, and by `far[0] / 2` in all."""
        n, path = self.servo_path(a, b)
        self.kinematics(path[0])
        marker = self.w.data.site_xpos[self.w.model.site(self.scene.names[k]).id].copy()
        d = np.linalg.norm(np.array([self.hand(q) for q in path[::2]]) - marker, axis=1)
        step = np.diff(d) * sign
        moving = np.abs(step) > 1e-4
        return bool(step.sum() > self.p.far[0] / 2 and (step[moving] > 0).mean() >= self.p.monotone)

    def path_visible(self, a: np.ndarray, b: np.ndarray, k: int, offset: np.ndarray | None = None) -> bool:
        """Whether the hand's and object k's markers would be seen (the head following the hand) at a share
        `seen_share` of the points along the servo path from `a` to `b` (the arm hides the object from the
        head in many configurations); `offset`: object k is carried at hand + offset."""
        n, path = self.servo_path(a, b)
        points = path[1::3]
        ok = sum(self.visible(q, k) if offset is None else self.visible_carrying(q, k, offset) for q in points)
        return ok >= self.p.seen_share * len(points)

    def visible(self, q_arm: np.ndarray, k: int) -> bool:
        """The hand's and object k's markers are seen with the head looking at the hand, the hand's marker
        facing the camera within `facing_deg`."""
        q = self.full(q_arm)
        hand = self.hand(q_arm)
        aim_head(self.w, self.camera, hand, q)
        d = self.w.data
        n = d.site_xmat[self.site].reshape(3, 3)[:, 2]
        r = d.cam_xpos[self.w.camera] - hand
        if n @ r < self.cos_facing * np.linalg.norm(r):
            return False
        return seen(self.w, self.camera, (self.marker, self.scene.names[k]))

    def start_config(self, rng: np.random.Generator, k: int) -> np.ndarray:
        """A starting configuration: the hand close to object k, its marker toward the head (IK)."""
        sc, p = self.scene, self.p
        pose(self.w, self.rest)  # the object's marker where the object is now
        marker = self.w.data.site_xpos[self.w.model.site(sc.names[k]).id].copy()
        top = sc.pos(k)[2] + sc.half[k][2]
        lo, hi = comfort_ranges(self.cfg.arm).T
        ahead = math.atan2(marker[1] - self.camera_at[1], marker[0] - self.camera_at[0])
        for _ in range(400):
            # beside or beyond the object as the head sees it, never between them
            r, a = rng.uniform(*p.near), ahead + rng.uniform(-0.6, 0.6) * math.pi
            target = np.array([marker[0] + r * math.cos(a), marker[1] + r * math.sin(a),
                               top + rng.uniform(*p.near_height)])
            q = self.reach(rng, target, rng.uniform(lo, hi), fallback=False)
            # kept when the arm can also lift the object from there (not folded against its limits), and
            # when both markers stay in view if the servos hold the arm a little off (they sag, they lag)
            if q is not None and self.clear(q) and self.visible(q, k) and \
                    all(self.visible(q + rng.uniform(-p.slack, p.slack, 4), k) for _ in range(4)) and \
                    self.liftable(rng, k, q):
                return q
        raise NoPlan(f"no starting configuration near {sc.names[k]} at {np.round(sc.pos(k), 3).tolist()} m")

    def random_config(self, rng: np.random.Generator, k: int, around: np.ndarray, frm: np.ndarray,
                      back: np.ndarray | None, carry: tuple[int, np.ndarray] | None = None, *,
                      away: bool = False) -> np.ndarray:
        """A random configuration around `around` whose hand is `far` from object k (when not carrying it),
        reachable from `frm` and (when given) back to `back` along clear servo paths. The way back (an
        approach) closes in on the object, and with `away` the way there (a withdraw) moves away from it, on
        a share `monotone` of the way: a joint-space move can first go round the object."""
        p, sc = self.p, self.scene
        centre = sc.pos(k)
        for _ in range(600):
            q = np.clip(around + rng.uniform(-p.spread, p.spread, 4), self.lower, self.upper)
            if carry is None and not p.far[0] <= np.linalg.norm(self.hand(q) - centre) <= p.far[1]:
                continue
            if away and not self.monotone(frm, q, k, +1):
                continue
            if back is not None and carry is None and not self.monotone(q, back, k, -1):
                continue
            if not self.path_clear(frm, q, carry):
                continue
            if back is not None and not self.path_clear(q, back):
                continue
            offset = None if carry is None else carry[1]
            if not (self.visible(q, k) if offset is None else self.visible_carrying(q, k, offset)):
                continue
            if self.path_visible(frm, q, k, offset) and (back is None or self.path_visible(q, back, k)):
                return q
        raise NoPlan(f"no random configuration around {sc.names[k]}")

    def reach(self, rng: np.random.Generator, target: np.ndarray, frm: np.ndarray, *,
              fallback: bool = True) -> np.ndarray | None:
        """A configuration putting the hand point at `target` (3,), its marker turned toward the head, from
        `frm` (and, with `fallback`, a comfortable guess, then the position alone); None when out of reach."""
        toward = self.camera_at - target
        toward /= np.linalg.norm(toward)
        lo, hi = comfort_ranges(self.cfg.arm).T
        for guess in (frm, rng.uniform(lo, hi)) if fallback else (frm,):
            q, _ = self.ik.solve(target, guess, axis=toward, iters=30)
            q, err = self.ik.solve(target, q, iters=20)
            if err < 2e-3:
                return q
        if not fallback:
            return None
        q, err = self.ik.solve(target, frm, iters=60)  # the position alone, as near `frm` as it gets
        return q if err < 2e-3 else None

    def lift(self, rng: np.random.Generator, k: int, frm: np.ndarray, offset: np.ndarray,
             tries: int = 20) -> np.ndarray:
        """A configuration `lift` above `frm` with object k in the hand (a joint-space move from the table
        would drag it into the board)."""
        for _ in range(tries):
            up = self.hand(frm) + (0.0, 0.0, rng.uniform(*self.p.lift))
            q = self.reach(rng, up, frm)
            if q is not None and self.path_clear(frm, q, (k, offset)) and self.visible_carrying(q, k, offset):
                return q
        raise NoPlan(f"the arm cannot lift {self.scene.names[k]}")

    def liftable(self, rng: np.random.Generator, k: int, q: np.ndarray) -> bool:
        """Whether the arm could pick object k up from configuration `q` (the object back where it rests)."""
        rest = self.scene.pos(k)
        try:
            self.lift(rng, k, q, rest - self.hand(q), tries=2)
            return True
        except NoPlan:
            return False
        finally:
            self.scene.put(k, rest)

    def visible_carrying(self, q: np.ndarray, k: int, offset: np.ndarray) -> bool:
        self.scene.put(k, self.hand(q) + offset)
        mujoco.mj_kinematics(self.w.model, self.w.data)
        return self.visible(q, k)

    def put_down(self, rng: np.random.Generator, k: int, frm: np.ndarray, old: np.ndarray, offset: np.ndarray,
                 others: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Configurations above and at a free place of the table `displace` from `old` where object k (held
        at hand + offset) is put down, and that place; None when the place drawn cannot be reached."""
        p, place, sc = self.p, self.cfg.placement, self.scene
        side = 1.0 if self.cfg.arm == "left" else -1.0
        for _ in range(200):
            xy = place.sample_xy(rng, side)
            if p.displace[0] <= np.linalg.norm(xy - old[:2]) <= p.displace[1] and \
                    all(np.linalg.norm(xy - o[:2]) >= place.min_gap for o in others):
                break
        else:
            return None
        new = np.array([xy[0], xy[1], sc.rest_z(k)])
        down = self.reach(rng, new - offset, frm)
        if down is None:
            return None
        above = self.reach(rng, new - offset + (0.0, 0.0, rng.uniform(*p.lift)), down)
        if above is None or not self.path_clear(frm, above, (k, offset)) or \
                not self.path_clear(above, down, (k, offset)) or not self.path_visible(frm, above, k, offset):
            return None
        sc.put(k, new)
        mujoco.mj_kinematics(self.w.model, self.w.data)
        return (above, down, new) if self.visible(down, k) else None
