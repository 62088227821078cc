"""Objects on a table in front of the Nao (thesis 4.3.5): the parts, their seeded placement, and what the two
object session kinds (`demonstration`, `exploration`) share.

- `Table`: a static board in front of the robot (body `table`, in `/tf` and the URDF). It collides with
  nothing (the arms never push against it: plans keep them above it) but, like every visible geom, it can
  hide a marker from the camera.
- `BoxObject`: a small box (`object_1`, `object_2`) that is a mocap body, so only the session moves it: it
  rests where it was put, follows a hand while carried (`behaviour.Carry`), and is logged in `/tf` (hence
  in the dataset's `mocap_pos` and in replay) like the teacher's hand. Its marker (a site of the same name,
  seen by the same vision as the hands) is a plate on its top face tilted 45° toward the robot: a plate lying
  flat would face the camera at 30–60° on the table but beyond the 75° facing limit once the object is lifted
  to the hand's height in front of the head (the tool tip's lesson).

Units: m, rad; positions in the torso frame (= world frame).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.behaviours.actions import object_names

TABLE = "table"


@dataclass(frozen=True)
class Table:
    """A board in front of the robot: its near edge `front` m ahead of the torso origin, top at `top` m.

    The resting arms hang at x < 0.1 m, below the top, so the board starts beyond them.
    """

    front: float = 0.10
    depth: float = 0.32
    width: float = 0.60
    top: float = -0.03
    thickness: float = 0.02
    name: str = TABLE

    def add_to(self, spec: mujoco.MjSpec) -> None:
        board = spec.worldbody.add_body(name=self.name, pos=[self.front + self.depth / 2, 0.0,
                                                             self.top - self.thickness / 2])
        board.add_geom(name=self.name, type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[self.depth / 2, self.width / 2, self.thickness / 2], rgba=[0.55, 0.42, 0.3, 1],
                       contype=0, conaffinity=0)

    def contains_xy(self, p: np.ndarray) -> bool:
        return self.front <= p[0] <= self.front + self.depth and abs(p[1]) <= self.width / 2


#: Marker plate orientation in the box's frame: +z turned 45° toward the box's -x face (rotation about y).
MARKER_TILT = math.radians(45.0)
OBJECT_COLORS = ((0.2, 0.45, 0.9, 1.0), (0.2, 0.75, 0.35, 1.0))


@dataclass(frozen=True)
class BoxObject:
    """A small box with a marker, moved only by the session (a mocap body; see the module docstring).

    Its -x face is turned toward the robot when placed (`facing_quat`), so the tilted marker faces the head.
    """

    name: str
    half: tuple[float, float, float] = (0.02, 0.02, 0.015)
    rgba: tuple[float, float, float, float] = OBJECT_COLORS[0]
    pos: tuple[float, float, float] = (0.15, 0.0, 0.0)

    def add_to(self, spec: mujoco.MjSpec) -> None:
        body = spec.worldbody.add_body(name=self.name, pos=list(self.pos), mocap=True)
        # contype 0: nothing collides with it (grasping is not modelled: the hands touch, they do not push)
        body.add_geom(name=self.name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(self.half), rgba=list(self.rgba),
                      contype=0, conaffinity=0)
        a = -MARKER_TILT / 2
        body.add_site(name=self.name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0.0, 0.0, self.half[2] + 0.001],
                      quat=[math.cos(a), 0.0, math.sin(a), 0.0], size=[0.012, 0.012, 0.001], rgba=[1, 0.2, 0.2, 1])


def box_objects(n: int, half: tuple[float, float, float] = (0.02, 0.02, 0.015)) -> list[BoxObject]:
    return [BoxObject(name, half, OBJECT_COLORS[i % len(OBJECT_COLORS)]) for i, name in enumerate(object_names(n))]


def facing_quat(p: np.ndarray) -> np.ndarray:
    """(4,) wxyz: a yaw that turns a box at `p` so that its -x face looks at the torso's z axis."""
    yaw = math.atan2(float(p[1]), float(p[0]))
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def quat_z_to(u: np.ndarray) -> np.ndarray:
    """(4,) wxyz, the shortest rotation taking +z onto the unit vector `u` (3,)."""
    u = np.asarray(u, float) / np.linalg.norm(u)
    w = 1.0 + u[2]
    if w < 1e-9:
        return np.array([0.0, 1.0, 0.0, 0.0])
    q = np.array([w, -u[1], u[0], 0.0])
    return q / np.linalg.norm(q)


@dataclass(frozen=True)
class Placement:
    """Where objects may be put at the start (and where a displaced one may be put down).

    Attributes:
        x: (min, max) m of a box centre ahead of the torso origin; y: (min, max) m of |y| on the side of the
            arm that explores, or of y itself when `both_sides` (demonstrations: anywhere in front).
        min_gap: m between two box centres (4 cm boxes, 5.7 cm across the diagonal, never touch).
        clearance: m, the least distance between a box and any geom of the robot at its start pose.
    """

    x: tuple[float, float] = (0.12, 0.20)
    y: tuple[float, float] = (0.02, 0.17)
    both_sides: bool = False
    min_gap: float = 0.065
    clearance: float = 0.01

    def to_dict(self) -> dict:
        return asdict(self)

    def sample_xy(self, rng: np.random.Generator, side: float) -> np.ndarray:
        """(2,) m, a uniform point of the region (side +1: left, -1: right; ignored when `both_sides`)."""
        x = rng.uniform(*self.x)
        if self.both_sides:
            y = rng.uniform(-self.y[1], self.y[1])
        else:
            y = side * rng.uniform(*self.y)
        return np.array([x, y])


class ObjectScene:
    """The table and the objects of a compiled world: rest heights, poses, and geometric checks.

    Args:
        model, data: a compiled world with a `Table` and `BoxObject` parts (the session's, or a scratch copy).
        table: the table part; names: the objects' names.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, table: Table, names: Sequence[str]):
        self.m, self.d, self.table, self.names = model, data, table, tuple(names)
        self.mocap = [int(model.body_mocapid[model.body(n).id]) for n in self.names]
        self.geom = [model.geom(n).id for n in self.names]
        self.half = [model.geom_size[g].copy() for g in self.geom]
        self.table_geom = model.geom(table.name).id
        torso = model.body("torso").id
        self.robot_geoms = [g for g in range(model.ngeom) if model.body_rootid[model.geom_bodyid[g]] == torso]

    def rest_z(self, k: int) -> float:
        """m, the centre height of object k resting on the table."""
        return self.table.top + float(self.half[k][2])

    def put(self, k: int, pos: np.ndarray, quat: np.ndarray | None = None) -> None:
        self.d.mocap_pos[self.mocap[k]] = pos
        if quat is not None:
            self.d.mocap_quat[self.mocap[k]] = quat

    def pos(self, k: int) -> np.ndarray:
        return self.d.mocap_pos[self.mocap[k]].copy()

    def distance(self, g1: int, g2: int, distmax: float = 0.2) -> float:
        """m, the signed distance between two geoms (negative: they interpenetrate), capped at `distmax`.

        Needs the data's kinematics to be current."""
        return float(mujoco.mj_geomDistance(self.m, self.d, g1, g2, distmax, None))

    def apart(self, g1: int, g2: int, margin: float) -> bool:
        """Whether two geoms are at least `margin` apart (their bounding spheres first: most pairs are far)."""
        gap = float(np.linalg.norm(self.d.geom_xpos[g1] - self.d.geom_xpos[g2])) - self.m.geom_rbound[g1] \
            - self.m.geom_rbound[g2]
        return gap >= margin or self.distance(g1, g2, margin + 0.01) >= margin

    def gap_to_robot(self, k: int) -> float:
        """m, the least distance from object k to any geom of the robot."""
        return min(self.distance(self.geom[k], g) for g in self.robot_geoms)

    def gap_to_table(self, k: int) -> float:
        return self.distance(self.geom[k], self.table_geom)

    def place(self, rng: np.random.Generator, placement: Placement, side: float, *, tries: int = 2000) -> None:
        """Put every object at a seeded random position of `placement` on the table, turned to the robot,
        each `min_gap` from the others and `clearance` from the robot in its current pose.

        Raises:
            UsageError: no such placement was found (a region too small for the objects).
        """
        placed: list[np.ndarray] = []
        for k in range(len(self.names)):
            for _ in range(tries):
                xy = placement.sample_xy(rng, side)
                if any(np.linalg.norm(xy - p[:2]) < placement.min_gap for p in placed):
                    continue
                p = np.array([xy[0], xy[1], self.rest_z(k)])
                self.put(k, p, facing_quat(p))
                mujoco.mj_kinematics(self.m, self.d)
                if self.gap_to_robot(k) >= placement.clearance:
                    placed.append(p)
                    break
            else:
                raise UsageError(f"no place on the table for {self.names[k]} (region x {placement.x} m, "
                                 f"|y| {placement.y} m, gap {placement.min_gap} m)")


def aim_head(world, camera, point: np.ndarray, q: np.ndarray, *, iters: int = 8) -> np.ndarray:
    """(J,) rad: `q` with the head turned so that `point` (3,) m projects onto the image centre (within the
    head's limits). Moves `world`'s data (planning only)."""
    from sensorimotor.recorder.world.nao import HEAD_JOINTS

    idx = [world.index(j) for j in HEAD_JOINTS]
    q = np.array(q, float)
    k = camera.intrinsics
    for _ in range(iters):
        pose(world, q)
        uv, depth = camera.project(np.asarray(point, float)[None])
        if not depth[0] > 0:
            break
        dyaw = -math.atan((uv[0, 0] - k.cx) / k.fx)
        dpitch = math.atan((uv[0, 1] - k.cy) / k.fy)
        q[idx] = np.clip(q[idx] + (dyaw, dpitch), world.lower[idx], world.upper[idx])
        if abs(dyaw) + abs(dpitch) < 1e-4:
            break
    pose(world, q)
    return q


def pose(world, q: np.ndarray) -> None:
    """Put `world`'s joints at `q` (J,) rad and update body, site and camera poses (no dynamics: planning)."""
    world.data.qpos[world.joint_qpos] = q
    mujoco.mj_kinematics(world.model, world.data)
    mujoco.mj_camlight(world.model, world.data)  # the camera's pose is not part of mj_kinematics


def seen(world, camera, markers: Sequence[str]) -> bool:
    """Whether every marker of `markers` is detected in the current state (noise from a throwaway generator:
    the session's generators are never drawn from while planning)."""
    obs = camera.observe(np.random.default_rng(0))
    ids = world.marker_ids
    return all(bool(obs.detected[ids.index(mk)]) for mk in markers)
