"""The robot's geometry from its MJCF: the body tree, primitive geoms per body, forward kinematics.

No Rerun here: this module turns an MJCF into plain arrays (metres, quaternions **xyzw**, the order Rerun
takes) that `scene.py` logs. Body frames follow MuJoCo's body tree; entity paths mirror it under `/world`
(``/world/torso/LShoulder/LBiceps/...``), so Rerun's transform hierarchy composes exactly like MuJoCo's.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import mujoco
import numpy as np

from sensorimotor.errors import InputFileError

WORLD = "world"
#: Entity names used under a body for its geoms; MJCF body names never take these.
GEOM_ENTITIES = {"capsule": "geom_capsules", "box": "geom_boxes", "sphere": "geom_spheres"}


@dataclass
class BodyGeoms:
    """The primitive geoms of one body, in the body's frame.

    Attributes:
        capsules: per capsule (radius m, length m, base (3,) m, quat (4,) xyzw); Rerun's capsule starts at
            `base` and runs `length` along its local +z (MuJoCo's is centred, hence the shifted base).
        boxes: per box (half sizes (3,) m, centre (3,) m, quat (4,) xyzw).
        spheres: per sphere (radius m, centre (3,) m).
        colors: geom kind -> list of RGBA uint8 (4,), parallel to the lists above.
    """

    capsules: list[tuple[float, float, np.ndarray, np.ndarray]] = field(default_factory=list)
    boxes: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    spheres: list[tuple[float, np.ndarray]] = field(default_factory=list)
    colors: dict[str, list[np.ndarray]] = field(default_factory=lambda: {"capsule": [], "box": [], "sphere": []})


@dataclass(frozen=True)
class RobotGeometry:
    """The body tree and geoms of an MJCF.

    Attributes:
        names: (nbody,) body names, index 0 = ``world``.
        parents: (nbody,) parent body index (parents[0] = 0).
        paths: (nbody,) entity path of each body (``/world``, ``/world/torso``, ...).
        geoms: (nbody,) `BodyGeoms` per body.
        camera: (body index, pos (3,) m, quat (4,) xyzw, fovy deg) of the first camera, or None.
    """

    names: tuple[str, ...]
    parents: np.ndarray
    paths: tuple[str, ...]
    geoms: tuple[BodyGeoms, ...]
    camera: tuple[int, np.ndarray, np.ndarray, float] | None

    def path_of(self, body: str) -> str:
        return self.paths[self.names.index(body)]


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz -> (..., 4) xyzw."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def _rotate(q_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    w, x, y, z = q_wxyz
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return r @ v


def check_mjcf(mjcf: str) -> None:
    """Refuse an MJCF text that would make MuJoCo open files: an ``<include>``, any ``file*``/``meshdir``/…
    attribute (a mesh, a texture, ``meshdir``; relative ones resolve against the working folder), and XML
    declarations (a DOCTYPE could define entities). A session's model is self-contained: ours never names
    a file, and compiling one that does would tell, by its error, whether the file exists (DESIGN §11).

    Raises:
        InputFileError: what it names, in one line.
    """
    import xml.etree.ElementTree as ET

    if "<!" in re.sub(r"<!--.*?-->", "", mjcf, flags=re.S):
        raise InputFileError("the session's MJCF is refused: it holds an XML declaration (<!DOCTYPE, <!ENTITY "
                             "or <![CDATA[); a session's model is plain MJCF")
    try:
        root = ET.fromstring(mjcf)
    except ET.ParseError as exc:
        raise InputFileError(f"the session's MJCF is not XML: {exc}") from None
    for el in root.iter():
        if el.tag == "include":
            raise InputFileError(f"the session's MJCF is refused: <include file={el.get('file', '')!r:.80}>; a "
                                 "session's model must be self-contained")
        for name, value in el.attrib.items():
            if value.strip() and (name.startswith("file") or name in ("meshdir", "texturedir", "assetdir")):
                raise InputFileError(f"the session's MJCF is refused: <{el.tag[:40]} {name}={value!r:.80}> names a "
                                     "file; a session's model must be self-contained")


def load_model(mjcf: str) -> mujoco.MjModel:
    """Compile an MJCF text (checked by `check_mjcf` first). Raises InputFileError when it does not compile."""
    check_mjcf(mjcf)
    try:
        return mujoco.MjModel.from_xml_string(mjcf)
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputFileError(f"the session's MJCF does not compile: {first}") from None


def robot_geometry(model: mujoco.MjModel) -> RobotGeometry:
    """Body tree, entity paths and primitive geoms (planes and meshes are left out) of `model`."""
    names = [WORLD] + [model.body(i).name or f"body{i}" for i in range(1, model.nbody)]
    parents = np.asarray(model.body_parentid, dtype=np.int64)
    paths = ["/" + WORLD]
    for b in range(1, model.nbody):
        paths.append(f"{paths[parents[b]]}/{names[b]}")
    geoms = [BodyGeoms() for _ in range(model.nbody)]
    G = mujoco.mjtGeom
    for g in range(model.ngeom):
        b, kind = int(model.geom_bodyid[g]), int(model.geom_type[g])
        size, pos, quat = model.geom_size[g], model.geom_pos[g].copy(), model.geom_quat[g].copy()
        rgba = np.clip(np.round(model.geom_rgba[g] * 255), 0, 255).astype(np.uint8)
        out = geoms[b]
        if kind == G.mjGEOM_CAPSULE or kind == G.mjGEOM_CYLINDER:
            half = float(size[1])
            base = pos - _rotate(quat, np.array([0.0, 0.0, half]))
            out.capsules.append((float(size[0]), 2 * half, base, wxyz_to_xyzw(quat)))
            out.colors["capsule"].append(rgba)
        elif kind == G.mjGEOM_BOX:
            out.boxes.append((size.copy(), pos, wxyz_to_xyzw(quat)))
            out.colors["box"].append(rgba)
        elif kind == G.mjGEOM_SPHERE or kind == G.mjGEOM_ELLIPSOID:
            out.spheres.append((float(size[0]), pos))
            out.colors["sphere"].append(rgba)
    camera = None
    if model.ncam:
        camera = (int(model.cam_bodyid[0]), model.cam_pos[0].copy(), wxyz_to_xyzw(model.cam_quat[0]),
                  float(model.cam_fovy[0]))
    return RobotGeometry(tuple(names), parents, tuple(paths), tuple(geoms), camera)


def relative_poses(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """Every body's pose in its parent's frame after kinematics: (nbody-1, 3) m, (nbody-1, 4) wxyz."""
    from sensorimotor.recorder.transforms import relative_transforms

    return relative_transforms(model.body_parentid, data.xpos, data.xquat, data.xmat)


def forward_kinematics(model: mujoco.MjModel, qpos_addr: np.ndarray, q: np.ndarray,
                       mocap_pos: np.ndarray | None = None, mocap_quat: np.ndarray | None = None,
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame body poses from joint positions (and mocap poses), by `mj_kinematics`.

    Args:
        model: the compiled MJCF.
        qpos_addr: (J,) qpos address of each column of `q`.
        q: (n, J) joint positions (rad); rows with NaN keep the previous row's pose (the model's rest
            pose before the first finite row).
        mocap_pos, mocap_quat: (n, nmocap, 3) m and (n, nmocap, 4) wxyz poses of the mocap bodies (world
            frame), NaN where unknown (the body keeps its previous pose).

    Returns:
        (n, nbody-1, 3) translations (m) and (n, nbody-1, 4) quaternions (xyzw), each body in its parent.
    """
    data = mujoco.MjData(model)
    n = len(q)
    trans = np.empty((n, model.nbody - 1, 3))
    quat = np.empty((n, model.nbody - 1, 4))
    last: tuple[np.ndarray, np.ndarray] | None = None
    for i in range(n):
        row = q[i]
        moved = False
        if mocap_pos is not None and np.isfinite(mocap_pos[i]).all():
            data.mocap_pos[:] = mocap_pos[i]
            data.mocap_quat[:] = mocap_quat[i]
            moved = True
        if last is None or moved or np.isfinite(row).all():
            if np.isfinite(row).all():
                data.qpos[qpos_addr] = row
            mujoco.mj_kinematics(model, data)
            t, r = relative_poses(model, data)
            last = (t, wxyz_to_xyzw(r))
        trans[i], quat[i] = last
    return trans, quat
