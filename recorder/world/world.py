"""A compiled world: the MuJoCo model and data of composed parts, with index tables for every robot's joints,
actuators and markers, the camera and the mocap bodies.

The joint vector of a world (`World.joints`) is every robot's joints in robot order (the Nao's first): the
order of `/robot/joint_states`, `/robot/joint_command` and the session's `joints` metadata.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.world.nao import NAO
from sensorimotor.recorder.world.parts import RobotPart
from sensorimotor.recorder.world.transforms import relative_transforms


def _runs(index: np.ndarray) -> list[tuple[slice, slice]]:
    """`index` (k,) int as runs of consecutive values: (slice of the values, slice of their positions in `index`)."""
    runs, start = [], 0
    for i in range(1, len(index) + 1):
        if i == len(index) or index[i] != index[i - 1] + 1:
            runs.append((slice(int(index[start]), int(index[i - 1]) + 1), slice(start, i)))
            start = i
    return runs


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """A contiguous index array as a slice: a view instead of a copy, several times cheaper per frame."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


@dataclass(frozen=True)
class Marker:
    """A fiducial marker: a site whose +z axis is its normal."""

    id: str
    site: int
    body: int


class World:
    """A compiled MuJoCo world with index tables.

    Args:
        mjcf: the world's MJCF text (`parts.compose`).
        robots: the robots in it, the arena's first (default: the Nao alone).
        camera: the camera the session sees through (default: the first robot's own camera, else the world's
            first camera, e.g. a `SceneCamera` part's).

    Attributes:
        model, data: the MuJoCo model and data.
        joints: (J,) names of every robot's joints, in robot order.
        joint_qpos, joint_dof, actuator: qpos / dof addresses and actuator ids of `joints` (slices when
            contiguous, else (J,) int).
        lower, upper: (J,) float, joint limits (rad).
        markers: the markers present (robots' in robot order, then other parts' sites such as the tool tip).
        camera, camera_body: the camera id and its body.
        mocap: mocap body name -> its mocap index (row of `data.mocap_pos`).
    """

    def __init__(self, mjcf: str, robots: Sequence[RobotPart] = (NAO,), camera: str | None = None):
        self.mjcf = mjcf
        self.robots = tuple(robots)
        if not self.robots:
            raise UsageError("a world holds at least one robot")
        names = [r.name for r in self.robots]
        if len(set(names)) != len(names):
            raise UsageError(f"a world holds each robot once; got {', '.join(names)}")
        self.model = mujoco.MjModel.from_xml_string(mjcf)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.joints = tuple(j for r in self.robots for j in r.joints)
        jids = [self._id(mujoco.mjtObj.mjOBJ_JOINT, n, "joint") for n in self.joints]
        self.joint_qpos = _as_slice(np.array([m.jnt_qposadr[j] for j in jids]))
        self.joint_dof = _as_slice(np.array([m.jnt_dofadr[j] for j in jids]))
        self.actuator = _as_slice(np.array([self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, n, "actuator")
                                            for n in self.joints]))
        self.lower = np.array([m.jnt_range[j][0] for j in jids])
        self.upper = np.array([m.jnt_range[j][1] for j in jids])
        self._index = {n: i for i, n in enumerate(self.joints)}
        ids = [mk for r in self.robots for mk in r.markers]
        robot_sites = set(ids)
        # Other parts' markers (the tool tip, a demonstrator's hand): every other box site, in model order.
        for s in range(m.nsite):
            name = m.site(s).name
            if name and name not in robot_sites and m.site_type[s] == mujoco.mjtGeom.mjGEOM_BOX:
                ids.append(name)
        self.markers = tuple(self._marker(i) for i in ids)
        camera = camera or next((r.camera for r in self.robots if r.camera), None)
        if camera is None:
            if not m.ncam:
                raise UsageError("the world has no camera: a robot without a head needs a scene camera part")
            camera = m.camera(0).name
        self.camera = self._id(mujoco.mjtObj.mjOBJ_CAMERA, camera, "camera")
        self.camera_body = int(m.cam_bodyid[self.camera])
        self.mocap = {m.body(b).name: int(m.body_mocapid[b]) for b in range(m.nbody) if m.body_mocapid[b] >= 0}
        self._local: _LocalPoses | None = None

    def _id(self, kind: mujoco.mjtObj, name: str, what: str) -> int:
        i = mujoco.mj_name2id(self.model, kind, name)
        if i < 0:
            raise UsageError(f"the world has no {what} {name!r}")
        return i

    def _marker(self, marker_id: str) -> Marker:
        sid = self._id(mujoco.mjtObj.mjOBJ_SITE, marker_id, "marker site")
        return Marker(marker_id, sid, int(self.model.site_bodyid[sid]))

    @property
    def marker_ids(self) -> tuple[str, ...]:
        return tuple(mk.id for mk in self.markers)

    def index(self, joint: str) -> int:
        """Position of `joint` in `joints`."""
        return self._index[joint]

    def robot_slice(self, robot: str) -> slice:
        """The positions of `robot`'s joints in `joints`."""
        start = 0
        for r in self.robots:
            if r.name == robot:
                return slice(start, start + len(r.joints))
            start += len(r.joints)
        raise UsageError(f"the world has no robot {robot!r}: it has {', '.join(r.name for r in self.robots)}")

    def rest_pose(self) -> np.ndarray:
        """(J,) rad, every robot at rest."""
        return np.concatenate([np.asarray(r.rest, float) for r in self.robots])

    def max_speed(self) -> np.ndarray:
        """(J,) rad/s, every joint's servo speed limit."""
        return np.concatenate([np.asarray(r.max_speed, float) for r in self.robots])

    def body(self, name: str) -> int:
        return self._id(mujoco.mjtObj.mjOBJ_BODY, name, "body")

    def set_pose(self, q: np.ndarray) -> None:
        """Put the joints at `q` (J,) rad with zero velocity, setpoints on it, and recompute kinematics."""
        self.data.qpos[self.joint_qpos] = q
        self.data.qvel[:] = 0
        self.data.ctrl[self.actuator] = q
        mujoco.mj_forward(self.model, self.data)

    def local_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every body's pose in its parent's frame (bodies 1..nbody-1): (nbody-1, 3) m and (nbody-1, 4) wxyz.

        From the joint positions directly where that is exact (a body with one hinge at its origin turns by its
        angle about the axis: rotation body_quat ⊗ (cos θ/2, sin θ/2 · axis), translation body_pos; a body without
        joints keeps its model pose; a mocap body's is the mocap pose): a few array operations instead of
        undoing the world poses. Other bodies (free joints, offset or several joints) fall back to
        `transforms.relative_transforms` of the world poses.
        """
        if self._local is None:
            self._local = _LocalPoses(self.model)
        return self._local(self.data)

    @property
    def local_poses_batched(self) -> bool:
        """Whether `local_pose_state` and `local_poses_many` can stand in for `local_poses` (the poses follow from
        the joint positions and mocap poses alone: no free joint, no body with several joints)."""
        if self._local is None:
            self._local = _LocalPoses(self.model)
        return self._local.exact

    def local_pose_state(self) -> np.ndarray:
        """What `local_poses` is computed from, as one flat float64 array (the hinge joints' positions, then the
        mocap bodies' positions and quaternions): `local_poses_many` of such arrays gives `local_poses` of each
        state, bit for bit. Only when `local_poses_batched`. A buffer reused by the next call, or a view of
        `qpos` when the state is a run of it: copy it to keep."""
        if self._local is None:
            self._local = _LocalPoses(self.model)
        return self._local.state(self.data)

    def local_poses_many(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`local_poses` of n states (n, size) from `local_pose_state`: (n, nbody-1, 3) m and (n, nbody-1, 4) wxyz,
        computed in one vectorised pass (a second of frames at a time: `log_writer.SessionLog`'s `poses`)."""
        if self._local is None:
            self._local = _LocalPoses(self.model)
        return self._local.many(states)

    def set_compliant(self, joints: Sequence[str]) -> None:
        """Switch the servos of `joints` off: their actuators exert no force (kinesthetic teaching)."""
        m = self.model
        for j in joints:
            a = self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, j, "actuator")
            m.actuator_gainprm[a, 0] = 0.0
            m.actuator_biasprm[a, 1:3] = 0.0

    def q(self) -> np.ndarray:
        return self.data.qpos[self.joint_qpos].copy()


class _LocalPoses:
    """The per-frame computation behind `World.local_poses` (index tables built once per model)."""

    def __init__(self, m: mujoco.MjModel):
        self.m = m
        n = m.nbody - 1
        self.trans = np.array(m.body_pos[1:], float)
        self.quat = np.array(m.body_quat[1:], float)
        hinge, qadr, axes, mocap, mocap_id = [], [], [], [], []
        self.exact = True
        for b in range(1, m.nbody):
            k = int(m.body_jntnum[b])
            if m.body_mocapid[b] >= 0:
                mocap.append(b - 1)
                mocap_id.append(int(m.body_mocapid[b]))
            elif k == 1 and m.jnt_type[m.body_jntadr[b]] == mujoco.mjtJoint.mjJNT_HINGE \
                    and not np.any(m.jnt_pos[m.body_jntadr[b]]):
                j = m.body_jntadr[b]
                hinge.append(b - 1)
                qadr.append(int(m.jnt_qposadr[j]))
                axes.append(m.jnt_axis[j])
            elif k != 0:
                self.exact = False
        self.hinge, self.qadr = np.array(hinge, int), np.array(qadr, int)
        self.half_axes = np.array(axes, float).reshape(-1, 3)
        self.qpos0 = m.qpos0[self.qadr].copy()  # the model's pose holds at qpos0 (MuJoCo's convention)
        # body_quat ⊗ r as a matrix product: L(body_quat) (k, 4, 4)
        a = self.quat[self.hinge]
        w, x, y, z = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
        self.left = np.stack([np.stack([w, -x, -y, -z], 1), np.stack([x, w, -z, y], 1),
                              np.stack([y, z, w, -x], 1), np.stack([z, -y, x, w], 1)], 1)
        self.mocap, self.mocap_id = np.array(mocap, int), np.array(mocap_id, int)
        self.n = n
        self.trans.flags.writeable = False  # returned as is when nothing moves it (no mocap body)
        k = len(self.hinge)
        # Per-frame buffers and index forms that avoid copies (slices where the indices are contiguous).
        self._r, self._rotated = np.empty((k, 4, 1)), np.empty((k, 4, 1))
        self._half, self._sin = np.empty(k), np.empty((k, 1))
        self._qadr = _as_slice(self.qadr)
        self._hinge_runs = _runs(self.hinge)
        self._d: mujoco.MjData | None = None
        self._state = np.empty(k + 7 * len(self.mocap))
        self._state_parts = (self._state[:k], self._state[k:k + 3 * len(self.mocap)].reshape(-1, 3),
                             self._state[k + 3 * len(self.mocap):].reshape(-1, 4))

    def __call__(self, d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        if not self.exact:
            return relative_transforms(self.m.body_parentid, d.xpos, d.xquat, d.xmat)
        if d is not self._d:
            self._d, self._qpos = d, d.qpos  # a view of MjData's memory, taken once
        trans, quat = self.trans, self.quat.copy()
        if len(self.hinge):
            half, r = self._half, self._r
            np.subtract(self._qpos[self._qadr], self.qpos0, out=half)
            half *= 0.5
            np.cos(half, out=r[:, 0, 0])
            np.sin(half, out=self._sin[:, 0])
            np.multiply(self.half_axes, self._sin, out=r[:, 1:, 0])
            rotated = np.matmul(self.left, r, out=self._rotated)[:, :, 0]
            for dst, src in self._hinge_runs:
                quat[dst] = rotated[src]
        if len(self.mocap):
            trans = trans.copy()
            trans[self.mocap] = d.mocap_pos[self.mocap_id]
            quat[self.mocap] = d.mocap_quat[self.mocap_id]
        return trans, quat

    def state(self, d: mujoco.MjData) -> np.ndarray:
        """The hinge positions (k,), the mocap positions (m, 3) and quaternions (m, 4), flat in one buffer."""
        if d is not self._d:
            self._d, self._qpos = d, d.qpos
        if not len(self.mocap) and isinstance(self._qadr, slice):  # the state is a run of qpos: a view of it
            return self._qpos[self._qadr]
        q, pos, quat = self._state_parts
        np.copyto(q, self._qpos[self._qadr])
        if len(self.mocap):
            np.copyto(pos, d.mocap_pos[self.mocap_id])
            np.copyto(quat, d.mocap_quat[self.mocap_id])
        return self._state

    def many(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`__call__` of each of n states (n, size) of `state`, the same operations on arrays with a frame axis in
        front (elementwise, and the same matrix product per body): the same bits."""
        states = np.asarray(states, float)
        n, k, nm = len(states), len(self.hinge), len(self.mocap)
        trans = np.repeat(self.trans[None], n, axis=0)
        quat = np.repeat(self.quat[None], n, axis=0)
        if k:
            half = states[:, :k] - self.qpos0
            half *= 0.5
            r = np.empty((n, k, 4, 1))
            r[:, :, 0, 0] = np.cos(half)
            r[:, :, 1:, 0] = self.half_axes * np.sin(half)[:, :, None]
            rotated = np.matmul(self.left, r)[:, :, :, 0]
            for dst, src in self._hinge_runs:
                quat[:, dst] = rotated[:, src]
        if nm:
            trans[:, self.mocap] = states[:, k:k + 3 * nm].reshape(n, nm, 3)
            quat[:, self.mocap] = states[:, k + 3 * nm:].reshape(n, nm, 4)
        return trans, quat
