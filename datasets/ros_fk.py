"""Forward kinematics of a URDF: a link's origin in a base link from joint positions (the effector when a bag has
no tf of it). Joint origins (xyz, rpy), axes, revolute/continuous (rotation) and prismatic (translation)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from sensorimotor.errors import InputFileError


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    try:
        v = [float(x) for x in (text or "").split()]
    except ValueError:
        v = []
    return np.array(v) if len(v) == n else np.full(n, default)


def fk_positions(urdf: str | bytes, base: str, link: str, joints: tuple[str, ...], q: np.ndarray,
                 source: str) -> np.ndarray:
    """(n, 3) position of `link`'s origin in `base` for (n, len(joints)) joint positions `q` (NaN rows stay NaN).

    Raises:
        InputFileError: `base` is not an ancestor of `link` in the URDF, or the chain moves a joint not in `joints`.
    """
    from scipy.spatial.transform import Rotation

    root = ET.fromstring(urdf)  # already checked by `ros_ingest.urdf_joints`
    by_child = {}
    for j in root.iter("joint"):
        p, c = j.find("parent"), j.find("child")
        if p is not None and c is not None:
            by_child[c.get("link")] = j
    chain, cur = [], link
    while cur != base:
        j = by_child.get(cur)
        if j is None or len(chain) > 256:
            raise InputFileError(f"{source}: the URDF has no chain from {base!r} to the effector link {link!r}")
        chain.append(j)
        cur = j.find("parent").get("link")
    n = len(q)
    pos = np.zeros((n, 3))
    rot = Rotation.identity(n)
    for j in reversed(chain):  # from the base down: T = T * origin * motion(q)
        o = j.find("origin")
        xyz = _floats(o.get("xyz") if o is not None else None, 3)
        rpy = _floats(o.get("rpy") if o is not None else None, 3)
        pos = pos + rot.apply(xyz)
        rot = rot * Rotation.from_euler("xyz", rpy)
        kind = j.get("type")
        if kind == "fixed":
            continue
        name = j.get("name")
        if name not in joints:
            raise InputFileError(f"{source}: joint {name!r} moves the effector but is not among the joint states' "
                                 f"joints {', '.join(joints)}")
        ax = j.find("axis")
        axis = _floats(ax.get("xyz") if ax is not None else None, 3)
        axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 0 else np.array([1.0, 0, 0])
        v = np.nan_to_num(q[:, joints.index(name)])
        if kind == "prismatic":
            pos = pos + rot.apply(axis[None, :] * v[:, None])
        else:
            rot = rot * Rotation.from_rotvec(axis[None, :] * v[:, None])
    pos[~np.isfinite(q).all(axis=1)] = np.nan
    return pos
