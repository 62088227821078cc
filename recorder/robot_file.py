"""A robot from someone else's URDF or MJCF file (`--robot-file ARM.urdf|ARM.xml`, `--effector LINK`).

MuJoCo compiles both formats. The file is data: its size is bounded, every mesh it names is resolved relative to
the file's folder (`package://PKG/` and `file://$(find PKG)/` prefixes are read as that folder) and must exist
inside it as STL or OBJ, and every problem is one line naming the file and the valid choices (`InputFileError`).

What the recorder makes of the file (each a stated default, recorded in the session metadata):

- every hinge joint is a joint of the robot; one without limits (URDF `continuous`) gets ±π;
- its speed limit is the file's (URDF `<limit velocity>`) or `DEFAULT_MAX_SPEED`;
- a joint with a position actuator in the file keeps it (renamed after the joint); the others get one, tuned as a
  critically damped `SERVO_HZ` servo on the joint's inertia at rest; the arm's weight is compensated (gravcomp),
  as an industrial controller does, and its links do not collide (a babbling arm would only jam);
- the effector is `--effector LINK`, by default the last link of the longest chain; its marker site sits on the
  link's far end (the corner of its geometry's bounding box farthest from the link's origin), its normal turned
  toward `face` (the scene camera) at rest;
- it babbles over its limits shrunk by `BABBLE_MARGIN` of each range at both ends, and rests at 0 (or the middle
  of its range when 0 is outside it);
- meshes become boxes (each mesh's bounding box, inertias kept as the file gives or MuJoCo computed them), so the
  session's MJCF compiles on its own: replay and the log's attachment need no mesh files. Kinematics are exact.
"""

from __future__ import annotations

import hashlib
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from sensorimotor.errors import InputFileError, UsageError
from sensorimotor.recorder.parts import RobotPart
from sensorimotor.recorder.robots import ROBOTS, JointSpec, RobotSpec
from sensorimotor.recorder.scene import NAO_CAMERA_FOV_V_DEG, SceneCamera, default_pose

MAX_FILE_BYTES = 4 * 2**20       # a robot description is text of a few hundred KB at most
MAX_MESH_BYTES = 64 * 2**20      # per mesh file
MESH_SUFFIXES = (".stl", ".obj")  # what MuJoCo reads (not DAE)
FILE_SUFFIXES = (".urdf", ".xml")
DEFAULT_MAX_SPEED = 2.0          # rad/s, where the file states no speed limit
DEFAULT_RANGE = (-math.pi, math.pi)  # rad, for a joint without limits
SERVO_HZ = 5.0                   # bandwidth of the position servos added where the file has none
BABBLE_MARGIN = 0.05             # share of each joint's range left out at both ends when babbling
MARKER_SIZE = (0.012, 0.012, 0.001)  # m, half sizes of the effector's marker (as the Nao's)
_NAME = re.compile(r"[^a-z0-9_]+")
#: joint and link names go into the log's metadata: the session record's name rule (`metadata`)
_LOG_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]{0,56}\Z")  # 56: room for the marker's "_marker"
_PREFIXES = (re.compile(r"^package://[^/]+/"), re.compile(r"^file://\$\(find [^)]+\)/"))


@dataclass(frozen=True)
class FileRobot(RobotPart):
    """A robot loaded from a file, as the world's arena (`parts.Arena`): its MJCF with a floor and a light.

    Attributes:
        mjcf: the robot's mesh-free MJCF text (the world's base).
        file_sha256: sha256 of the file it was loaded from.
        workspace: ((3,) centre, radius) m of the effector's reach, from seeded random poses (for a camera).
        marker_pos: (3,) m, the marker's position in the effector link's frame.
    """

    mjcf: str = ""
    file_sha256: str = ""
    workspace: tuple[tuple[float, float, float], float] = ((0.0, 0.0, 0.0), 0.0)
    marker_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def base_mjcf(self) -> str:
        return self.mjcf

    def describe(self) -> dict:
        """What the session metadata records of the file and the defaults applied to it."""
        return {"file": Path(self.spec.source).name, "file_sha256": self.file_sha256,
                "effector_link": self.spec.effector_links[0], "marker": self.spec.markers[0],
                "joints": {j.name: {"axis": list(j.axis), "lower": j.lower, "upper": j.upper,
                                    "max_speed": j.max_speed} for j in self.spec.joints},
                "defaults": {"max_speed": DEFAULT_MAX_SPEED, "range": list(DEFAULT_RANGE), "servo_hz": SERVO_HZ,
                             "babble_margin": BABBLE_MARGIN}}


def _fail(path: Path, why: str) -> InputFileError:
    return InputFileError(f"{path}: {why}")


def _read(path: Path) -> ET.Element:
    if path.suffix.lower() not in FILE_SUFFIXES:
        raise _fail(path, "not a robot description: use a URDF (.urdf) or MJCF (.xml) file")
    if not path.is_file():
        raise _fail(path, "no such file")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise _fail(path, f"{size} bytes is more than a robot description holds (at most {MAX_FILE_BYTES})")
    try:
        root = ET.fromstring(path.read_bytes())
    except ET.ParseError as exc:
        raise _fail(path, f"does not parse as XML ({exc})") from None
    if root.tag not in ("robot", "mujoco"):
        raise _fail(path, f"the root element is <{root.tag}>: a URDF has <robot>, an MJCF <mujoco>")
    return root


def _mesh_path(path: Path, name: str) -> Path:
    """The mesh file `name` resolved inside the file's folder (raises when missing, outside or not STL/OBJ)."""
    rel = name
    for prefix in _PREFIXES:
        rel = prefix.sub("", rel)
    if "://" in rel or rel.startswith("/"):
        raise _fail(path, f"mesh {name!r} is not a path relative to the file's folder")
    folder = path.resolve().parent
    mesh = (folder / rel).resolve()
    if not mesh.is_relative_to(folder):
        raise _fail(path, f"mesh {name!r} is outside the file's folder {folder}")
    if mesh.suffix.lower() not in MESH_SUFFIXES:
        raise _fail(path, f"mesh {name!r} is {mesh.suffix or 'without a suffix'}: use {', '.join(MESH_SUFFIXES)}")
    if not mesh.is_file():
        raise _fail(path, f"mesh {name!r} is missing (looked for {mesh})")
    if mesh.stat().st_size > MAX_MESH_BYTES:
        raise _fail(path, f"mesh {name!r} is larger than {MAX_MESH_BYTES} bytes")
    return mesh


def _urdf_spec(path: Path, root: ET.Element) -> tuple[mujoco.MjSpec, dict[str, float]]:
    """The URDF compiled by MuJoCo with its meshes resolved; and the file's joint speed limits (rad/s)."""
    for mesh in root.iter("mesh"):
        mesh.set("filename", str(_mesh_path(path, mesh.get("filename", ""))))
    speeds = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        v = float(limit.get("velocity", "0") or 0) if limit is not None else 0.0
        if v > 0 and math.isfinite(v):
            speeds[joint.get("name", "")] = v
    for old in root.findall("mujoco"):
        root.remove(old)
    ext = ET.SubElement(root, "mujoco")
    # fusestatic off: fixed links stay links (an effector may be one); strippath off: the meshes' full paths
    ET.SubElement(ext, "compiler", strippath="false", fusestatic="false", discardvisual="true")
    try:
        return mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode")), speeds
    except ValueError as exc:
        raise _fail(path, f"MuJoCo cannot read it as URDF: {_first_line(exc)}") from None


def _mjcf_spec(path: Path, root: ET.Element) -> mujoco.MjSpec:
    if root.find(".//include") is not None:
        raise _fail(path, "uses <include>: give one self-contained MJCF file")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise _fail(path, f"MuJoCo cannot read it as MJCF: {_first_line(exc)}") from None
    meshdir = Path(spec.meshdir or "")
    for mesh in spec.meshes:
        if mesh.file:
            mesh.file = str(_mesh_path(path, str(meshdir / mesh.file)))
    spec.meshdir = ""
    if any(h.file for h in spec.hfields) or any(k.file for k in spec.skins):
        raise _fail(path, "uses a height field or skin file: an arm's model needs neither (give bodies and meshes)")
    # textures from files are left out (their materials keep their colours): the session's MJCF names no file
    files = {t.name for t in spec.textures if t.file or any(t.cubefiles)}
    for material in spec.materials:
        material.textures = ["" if t in files else t for t in material.textures]
    for texture in [t for t in spec.textures if t.name in files or t.file]:
        spec.delete(texture)
    return spec


def _first_line(exc: Exception) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _compile(path: Path, spec: mujoco.MjSpec) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as exc:
        raise _fail(path, f"does not compile: {_first_line(exc)}") from None


def _robot_name(path: Path, spec: mujoco.MjSpec) -> str:
    name = _NAME.sub("_", (spec.modelname or path.stem).lower()).strip("_")[:32] or "robot"
    if not name[0].isalpha():
        name = "robot_" + name
    if name in ROBOTS:
        raise _fail(path, f"its model name {name!r} is a built-in robot's: rename the model (not {', '.join(ROBOTS)})")
    return name


def _effector(path: Path, m: mujoco.MjModel, effector: str | None) -> str:
    links = [m.body(b).name for b in range(1, m.nbody)]
    if effector is None:
        depth = [0] * m.nbody
        for b in range(1, m.nbody):
            depth[b] = depth[m.body_parentid[b]] + 1
        deepest = max(depth[1:])
        return [n for b, n in zip(range(1, m.nbody), links) if depth[b] == deepest][-1]
    if effector not in links:
        raise UsageError(f"{path}: --effector {effector!r} is not a link: links are {', '.join(links)}")
    return effector


def load_robot_file(path: Path | str, effector: str | None = None,
                    face: tuple[float, float, float] | None = None) -> FileRobot:
    """Load the robot of a URDF or MJCF file (see the module docstring for what is made of it).

    Args:
        path: the file; effector: the link that carries the effector marker (default: the last link of the
            longest chain); face: (3,) m, the world point the marker's normal turns toward at rest (default: the
            default scene camera's position, `scene.default_pose`).

    Raises:
        InputFileError: one line naming the file and what is wrong (and the valid choices).
        UsageError: `effector` is not one of the file's links (the message lists them).
    """
    path = Path(path)
    root = _read(path)
    if root.tag == "robot":
        spec, speeds = _urdf_spec(path, root)
    else:
        spec, speeds = _mjcf_spec(path, root), {}
    taken = {g.name for g in spec.geoms if g.name}
    for i, g in enumerate(spec.geoms):  # named, so that each compiled geom can be found again
        if not g.name:
            g.name = f"geom{i}"
            while g.name in taken:
                g.name += "_"
            taken.add(g.name)
    m = _compile(path, spec)
    if any(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE for j in range(m.njnt)):
        raise _fail(path, "has a free joint: only fixed-base arms can be recorded")
    hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    if not hinges:
        kinds = sorted({mujoco.mjtJoint(int(t)).name for t in m.jnt_type}) or ["none"]
        raise _fail(path, f"the robot has no movable joint: a hinge (revolute/continuous) is needed, "
                          f"it has {', '.join(kinds)}")
    names = [m.joint(j).name for j in hinges]
    if any(not n for n in names) or len(set(names)) != len(names):
        raise _fail(path, "every hinge joint needs a unique name")
    link = _effector(path, m, effector)
    for what, n in [("joint", n) for n in names] + [("link", link)]:
        if not _LOG_NAME.match(n):
            raise _fail(path, f"{what} name {n!r} cannot be logged: use a letter, then letters, digits, _ . - "
                              f"(at most 57 characters)")
    name = _robot_name(path, spec)
    joints = []
    for j, n in zip(hinges, names):
        lo, hi = (float(m.jnt_range[j][0]), float(m.jnt_range[j][1])) if m.jnt_limited[j] else DEFAULT_RANGE
        joints.append(JointSpec(n, tuple(float(a) for a in m.jnt_axis[j]), lo, hi,  # type: ignore[arg-type]
                                speeds.get(n, DEFAULT_MAX_SPEED)))
    rest = tuple(0.0 if j.lower <= 0.0 <= j.upper else (j.lower + j.upper) / 2 for j in joints)
    mjcf, marker, workspace, tip = _world_mjcf(path, spec, m, joints, rest, link, face)
    margin = [BABBLE_MARGIN * (j.upper - j.lower) for j in joints]
    robot = RobotSpec(
        name=name, joints=tuple(joints), actuators=tuple(names), effector_links=(link,), markers=(marker,),
        rest=rest, babble_ranges=tuple((j.lower + e, j.upper - e) for j, e in zip(joints, margin)),
        source=str(path), moving_bodies=())
    return FileRobot(robot, mjcf=mjcf, file_sha256=hashlib.sha256(path.read_bytes()).hexdigest(),
                     workspace=workspace, marker_pos=tuple(float(x) for x in tip))  # type: ignore[arg-type]


def check_robot_options(cfg: Any) -> None:
    """The robot-file options of a session config (`robot_file`, `effector_link`, `camera_*`) agree: the others
    need `robot_file`, which does not go with the Nao's extension tool. Raises `UsageError`."""
    if cfg.robot_file is None:
        for flag, value in (("--effector", cfg.effector_link), ("--camera-pos", cfg.camera_pos),
                            ("--camera-target", cfg.camera_target), ("--camera-fov", cfg.camera_fov)):
            if value is not None:
                raise UsageError(f"{flag} is for a robot from a file: give --robot-file ARM.urdf|ARM.xml too")
    elif getattr(cfg, "tool", False):
        raise UsageError("--tool is the Nao's extension tool: it cannot go with --robot-file")


def watched_robot(cfg: Any) -> tuple[FileRobot, SceneCamera]:
    """The robot of `cfg.robot_file` (effector `cfg.effector_link`) and the scene camera that watches it
    (`cfg.camera_pos`, `camera_target`, `camera_fov`, each None for its default, `scene.default_pose`)."""
    robot = load_robot_file(cfg.robot_file, cfg.effector_link, face=cfg.camera_pos)
    fov = cfg.camera_fov or NAO_CAMERA_FOV_V_DEG
    pos, target = default_pose(*robot.workspace, fov)
    return robot, SceneCamera(cfg.camera_pos or pos, cfg.camera_target or target, fov)


def _world_mjcf(path: Path, spec: mujoco.MjSpec, m: mujoco.MjModel, joints: list[JointSpec],
                rest: tuple[float, ...], link: str, face: tuple[float, float, float] | None,
                ) -> tuple[str, str, tuple[tuple[float, float, float], float], np.ndarray]:
    """The robot's mesh-free MJCF with actuators, marker, floor and light; the marker's name, its workspace and
    its position (3,) in the link."""
    # from here on no geom is discarded: ours collide with nothing, and a URDF's "visual only" rule would drop them
    spec.compiler.discardvisual = False
    d = mujoco.MjData(m)
    qadr = [m.joint(j.name).qposadr[0] for j in joints]
    d.qpos[qadr] = rest
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    inertia = {j.name: max(float(full[m.joint(j.name).dofadr[0], m.joint(j.name).dofadr[0]]), 1e-9)
               for j in joints}
    # keep every body's inertia as compiled (the file's or computed from its meshes) before meshes become boxes
    for b, body in enumerate(spec.bodies):
        if b == 0:
            continue
        bid = m.body(body.name).id
        body.explicitinertial = True
        body.mass, body.ipos, body.iquat = float(m.body_mass[bid]), m.body_ipos[bid].tolist(), \
            m.body_iquat[bid].tolist()
        body.inertia = np.maximum(m.body_inertia[bid], 1e-12).tolist()
        body.fullinertia = [math.nan] * 6
        body.gravcomp = 1.0
    for g in spec.geoms:
        gid = _geom_id(m, g)
        g.contype, g.conaffinity = 0, 0
        if g.type == mujoco.mjtGeom.mjGEOM_MESH and gid is not None:
            centre, half = m.geom_aabb[gid][:3], m.geom_aabb[gid][3:]
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, m.geom_quat[gid])
            g.type, g.meshname = mujoco.mjtGeom.mjGEOM_BOX, ""
            g.pos = (m.geom_pos[gid] + rot.reshape(3, 3) @ centre).tolist()
            g.quat = m.geom_quat[gid].tolist()
            g.size = np.maximum(half, 1e-4).tolist()
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    for key in list(spec.keys):
        spec.delete(key)
    # actuators: the file's position servos on our joints stay (named after the joint); the others go
    kept = set()
    for a in list(spec.actuators):
        target = a.target
        position = a.gaintype == mujoco.mjtGain.mjGAIN_FIXED and a.biastype == mujoco.mjtBias.mjBIAS_AFFINE \
            and a.trntype == mujoco.mjtTrn.mjTRN_JOINT and abs(a.biasprm[1] + a.gainprm[0]) < 1e-9
        if position and target in inertia and target not in kept:
            a.name = target
            kept.add(target)
        else:
            spec.delete(a)
    for j in joints:
        if j.name in kept:
            continue
        kp = inertia[j.name] * (2 * math.pi * SERVO_HZ) ** 2
        kv = 2 * math.sqrt(kp * inertia[j.name])  # critically damped
        spec.add_actuator(name=j.name, target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          gainprm=[kp] + [0] * 9, biasprm=[0, -kp, -kv] + [0] * 7, ctrlrange=[j.lower, j.upper],
                          ctrllimited=1)
    for sj in spec.joints:  # unlimited hinges get the stated default range (babbling and the servos need one)
        if sj.type == mujoco.mjtJoint.mjJNT_HINGE and not m.jnt_limited[m.joint(sj.name).id]:
            sj.range, sj.limited = list(DEFAULT_RANGE), 1
    # the marker: at the effector link's origin, its normal toward `face` at rest
    lid = m.body(link).id
    tip = _tip(m, lid)
    workspace = _workspace(m, joints, lid, tip)
    if face is None:
        face = default_pose(*workspace)[0]
    toward = np.asarray(face, float) - (d.xpos[lid] + d.xmat[lid].reshape(3, 3) @ tip)
    normal = d.xmat[lid].reshape(3, 3).T @ (toward / max(np.linalg.norm(toward), 1e-9))
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, normal)
    marker = f"{link}_marker"
    spec.body(link).add_site(name=marker, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(MARKER_SIZE),
                             pos=tip.tolist(), quat=quat.tolist(), rgba=[1, 0.2, 0.2, 1])
    # the scene: a floor under the robot, a light; the integrator the Nao's world uses
    low = float(min(d.xpos[1:, 2].min(), (d.geom_xpos[:, 2] - np.abs(m.geom_aabb[:, 3:]).max(axis=1)).min()
                    if m.ngeom else 0.0))
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[0, 0, low - 0.001],
                            size=[2, 2, 0.01], rgba=[0.3, 0.32, 0.35, 1], contype=0, conaffinity=0)
    if not spec.lights:
        spec.worldbody.add_light(name="key", pos=[0.5, 0, 1.5], dir=[-0.3, 0, -1])
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.compiler.degree = False
    _compile(path, spec)
    return spec.to_xml(), marker, workspace, tip


def _tip(m: mujoco.MjModel, body: int) -> np.ndarray:
    """(3,) m in `body`'s frame: the corner of its geoms' bounding boxes farthest from its origin (a fingertip,
    a flange's face), where a marker stuck on the link is not buried inside it; the origin when it has no geom."""
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    corners = [np.zeros(3)]
    for g in np.flatnonzero(m.geom_bodyid == body):
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.geom_quat[g])
        local = m.geom_aabb[g][:3] + signs * m.geom_aabb[g][3:]
        corners += list(m.geom_pos[g] + local @ rot.reshape(3, 3).T)
    pts = np.array(corners)
    return pts[np.argmax(np.linalg.norm(pts, axis=1))]


def _geom_id(m: mujoco.MjModel, g: mujoco.MjsGeom) -> int | None:
    if not g.name:
        return None
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g.name)
    return i if i >= 0 else None


def _workspace(m: mujoco.MjModel, joints: list[JointSpec], body: int,
               point: np.ndarray) -> tuple[tuple[float, float, float], float]:
    """Centre (3,) m and radius m of where `point` (3,) of `body` goes over 256 poses drawn with a fixed seed."""
    d = mujoco.MjData(m)
    qadr = [m.joint(j.name).qposadr[0] for j in joints]
    rng = np.random.default_rng(0)
    lo, hi = np.array([(j.lower, j.upper) for j in joints]).T
    points = []
    for q in rng.uniform(lo, hi, size=(256, len(joints))):
        d.qpos[qadr] = q
        mujoco.mj_kinematics(m, d)
        points.append(d.xpos[body] + d.xmat[body].reshape(3, 3) @ point)
    p = np.array(points)
    lo3, hi3 = p.min(axis=0), p.max(axis=0)
    return tuple(float(x) for x in (lo3 + hi3) / 2), float(np.linalg.norm(hi3 - lo3) / 2)  # type: ignore[return-value]
