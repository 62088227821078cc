"""A foreign session's robot model: its URDF as a self-contained MJCF, stored like our own sessions' models.

Replay draws a dataset session by forward kinematics (`mj_kinematics`) of the stored joint positions with the
MJCF of ``models/<mjcf_sha256>.xml``. An imported session's robot is a URDF; this module writes the same body
tree as MJCF: one body per link (named after it), placed by its parent joint's origin (xyz, rpy), a hinge or
slide joint of the same name, axis and limits, the link's primitive visuals (box, cylinder, sphere) and a thin
capsule "bone" from the link's origin to each child joint's origin (so a URDF whose visuals are meshes still
draws as a stick figure). Meshes are left out: the model never names a file (replay refuses one that does,
DESIGN §11). Every body gets a small inertia so MuJoCo compiles it; the model is for kinematics only.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np

from sensorimotor.errors import InputFileError

BONE_RGBA = "0.55 0.6 0.7 1"
VISUAL_RGBA = "0.8 0.55 0.3 1"
MAX_LINKS = 1024
_UNSAFE = re.compile(r"[^A-Za-z0-9_.\-]")


def body_name(link: str) -> str:
    """The MJCF body (and replay entity) name of a URDF link: its name with any character outside
    A-Z a-z 0-9 _ . - replaced by _ (a link name never adds an entity path level)."""
    return _UNSAFE.sub("_", link)[:128] or "_"


def _floats(text: str | None, n: int) -> np.ndarray:
    try:
        v = [float(x) for x in (text or "").split()]
    except ValueError:
        v = []
    return np.array(v) if len(v) == n and np.isfinite(v).all() else np.zeros(n)


def _fmt(v: np.ndarray) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def _quat_wxyz(rpy: np.ndarray) -> np.ndarray:
    """URDF rpy (fixed-axis x, y, z: R = Rz(y) Ry(p) Rx(r)) as a wxyz quaternion."""
    r, p, y = rpy / 2
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy])


def _origin(el: ET.Element | None) -> tuple[np.ndarray, np.ndarray]:
    o = el.find("origin") if el is not None else None
    return _floats(o.get("xyz") if o is not None else None, 3), _floats(o.get("rpy") if o is not None else None, 3)


def _visuals(body: ET.Element, link: ET.Element) -> None:
    """The link's primitive visual geoms (meshes are left out: the model names no file)."""
    for vis in link.findall("visual")[:64]:
        geo = vis.find("geometry")
        if geo is None:
            continue
        xyz, rpy = _origin(vis)
        at = {"pos": _fmt(xyz), "quat": _fmt(_quat_wxyz(rpy)), "rgba": VISUAL_RGBA, "contype": "0",
              "conaffinity": "0", "mass": "0"}
        box, cyl, sph = geo.find("box"), geo.find("cylinder"), geo.find("sphere")
        if box is not None:
            size = np.abs(_floats(box.get("size"), 3)) / 2
            if (size > 0).all():
                ET.SubElement(body, "geom", type="box", size=_fmt(size), **at)
        elif cyl is not None:
            r, length = abs(float(_floats(cyl.get("radius"), 1)[0])), abs(float(_floats(cyl.get("length"), 1)[0]))
            if r > 0 and length > 0:
                ET.SubElement(body, "geom", type="cylinder", size=_fmt(np.array([r, length / 2])), **at)
        elif sph is not None:
            r = abs(float(_floats(sph.get("radius"), 1)[0]))
            if r > 0:
                ET.SubElement(body, "geom", type="sphere", size=_fmt(np.array([r])), **at)


def _mat(xyz: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    """(4, 4) the URDF origin's transform."""
    w, x, y, z = _quat_wxyz(rpy)
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                 [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                 [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = xyz
    return m


def _wxyz_of(m: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(m[:3, :3]).as_quat()
    return np.array([w, x, y, z])


def urdf_to_mjcf(urdf: str | bytes, source: str, base: str | None = None) -> str:
    """The MJCF text of a URDF's kinematic tree (already checked by `ros_ingest.urdf_joints`).

    Args:
        base: the link the session's positions are in (the mapping's effector.base): when only fixed joints lie
            between the root link and it, the root is placed so that `base` is the world frame (replay draws
            the markers in the world frame).

    Raises:
        InputFileError: no root link, more than one root, a cycle, or more than `MAX_LINKS` links.
    """
    root = ET.fromstring(urdf)
    links = {ln.get("name"): ln for ln in root.findall("link") if ln.get("name")}
    if len(links) > MAX_LINKS:
        raise InputFileError(f"{source}: the URDF has {len(links):,} links, over the limit of {MAX_LINKS:,}")
    children: dict[str, list[ET.Element]] = {}
    has_parent: set[str] = set()
    for j in root.findall("joint"):
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None or p.get("link") not in links or c.get("link") not in links:
            continue
        children.setdefault(p.get("link"), []).append(j)
        has_parent.add(c.get("link"))
    roots = [n for n in links if n not in has_parent]
    if len(roots) != 1:
        raise InputFileError(f"{source}: the URDF's links form {len(roots)} trees (roots: "
                             f"{', '.join(roots[:10]) or 'none: a cycle'}); a robot has one root link")
    world_of_root = np.eye(4)
    if base is not None and base in links and base != roots[0]:
        parent_joint = {j.find("child").get("link"): j for js in children.values() for j in js}
        path, cur = [], base
        while cur in parent_joint and len(path) <= MAX_LINKS:
            path.append(parent_joint[cur])
            cur = parent_joint[cur].find("parent").get("link")
        if cur == roots[0] and all(j.get("type") == "fixed" for j in path):
            root_to_base = np.eye(4)
            for j in reversed(path):
                root_to_base = root_to_base @ _mat(*_origin(j))
            world_of_root = np.linalg.inv(root_to_base)
    mj = ET.Element("mujoco", model=(root.get("name") or "robot")[:64])
    ET.SubElement(mj, "compiler", angle="radian", autolimits="true")
    world = ET.SubElement(mj, "worldbody")
    seen: set[str] = set()
    names: set[str] = {"world"}

    def add(parent_el: ET.Element, name: str, joint: ET.Element | None) -> None:
        if name in seen:  # a link reached twice is a cycle (or a second parent): drawn once
            return
        seen.add(name)
        xyz, rpy = _origin(joint)
        quat = _quat_wxyz(rpy)
        if joint is None:  # the root: placed so that the base link is the world frame
            xyz, quat = world_of_root[:3, 3], _wxyz_of(world_of_root)
        bname = body_name(name)
        while bname in names:  # two links that sanitise alike stay two bodies
            bname += "_"
        names.add(bname)
        body = ET.SubElement(parent_el, "body", name=bname, pos=_fmt(xyz), quat=_fmt(quat))
        ET.SubElement(body, "inertial", pos="0 0 0", mass="0.01", diaginertia="1e-6 1e-6 1e-6")
        kind = joint.get("type") if joint is not None else "fixed"
        if kind in ("revolute", "continuous", "prismatic"):
            ax = _floats(joint.find("axis").get("xyz") if joint.find("axis") is not None else "1 0 0", 3)
            ax = ax / np.linalg.norm(ax) if np.linalg.norm(ax) > 0 else np.array([1.0, 0, 0])
            at = {"name": joint.get("name"), "type": "slide" if kind == "prismatic" else "hinge", "axis": _fmt(ax)}
            lim = joint.find("limit")
            if kind != "continuous" and lim is not None:
                lo, hi = _floats(lim.get("lower"), 1)[0], _floats(lim.get("upper"), 1)[0]
                if hi > lo:
                    at["range"] = _fmt(np.array([lo, hi]))
            ET.SubElement(body, "joint", **at)
        _visuals(body, links[name])
        for cj in children.get(name, []):
            end, _ = _origin(cj)
            length = float(np.linalg.norm(end))
            if length > 1e-6:  # the bone: this link's origin to the child joint's
                radius = float(np.clip(0.06 * length, 0.004, 0.02))
                ET.SubElement(body, "geom", type="capsule", fromto=_fmt(np.r_[np.zeros(3), end]),
                              size=f"{radius:.6g}", rgba=BONE_RGBA, contype="0", conaffinity="0", mass="0")
            add(body, cj.find("child").get("link"), cj)

    import sys

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, MAX_LINKS + 200))
    try:
        add(world, roots[0], None)
    finally:
        sys.setrecursionlimit(limit)
    ET.indent(mj)
    return ET.tostring(mj, encoding="unicode") + "\n"
