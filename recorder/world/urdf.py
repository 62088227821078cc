"""A URDF generated from the compiled MJCF, so Rerun and Foxglove draw the robot with no project code.

Link names are the MuJoCo body names, which are also the `/tf` frame ids; the root link is `world`.
URDF has no capsule, so a capsule becomes a cylinder and two spheres in the same link.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from sensorimotor.recorder.log.schemas import FRAME_WORLD
from sensorimotor.recorder.world.transforms import quat_to_mat


def body_names(model: mujoco.MjModel) -> list[str]:
    """Frame id of every body (body 0 is `world`)."""
    return [FRAME_WORLD] + [model.body(i).name for i in range(1, model.nbody)]


def rpy(quat_wxyz: np.ndarray) -> tuple[float, float, float]:
    """URDF's fixed-axis roll, pitch, yaw (rad) of a unit quaternion wxyz: R = Rz(yaw) Ry(pitch) Rx(roll).

    In gimbal lock (pitch = ±90°, e.g. capsules along x) only roll ∓ yaw is defined: yaw is set to 0.
    (NumPy only: SciPy's `Rotation` would add 0.2–0.4 s to every recording's start-up.)
    """
    r = quat_to_mat(np.asarray(quat_wxyz, float)[None])[0]
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0]))) + 0.0  # + 0.0: no "-0" in the text
    if abs(r[2, 0]) < 1 - 1e-9:
        return math.atan2(r[2, 1], r[2, 2]) + 0.0, pitch, math.atan2(r[1, 0], r[0, 0]) + 0.0
    return math.atan2(r[0, 1] if r[2, 0] < 0 else -r[0, 1], r[1, 1]) + 0.0, pitch, 0.0


def _origin(pos: np.ndarray, quat_wxyz: np.ndarray) -> str:
    return '<origin xyz="{:.6g} {:.6g} {:.6g}" rpy="{:.6g} {:.6g} {:.6g}"/>'.format(*pos, *rpy(quat_wxyz))


def _visuals(model: mujoco.MjModel, body: int, name: str) -> list[str]:
    out = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != body:
            continue
        kind, size = int(model.geom_type[g]), model.geom_size[g]
        pos, quat = model.geom_pos[g], model.geom_quat[g]
        rgba = " ".join(f"{c:.3g}" for c in model.geom_rgba[g])
        material = f'<material name="{name}_{g}"><color rgba="{rgba}"/></material>'
        shapes: list[tuple[str, np.ndarray]] = []
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            shapes.append((f'<sphere radius="{size[0]:.6g}"/>', pos))
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            shapes.append(('<box size="{:.6g} {:.6g} {:.6g}"/>'.format(*(2 * size)), pos))
        elif kind in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
            shapes.append((f'<cylinder radius="{size[0]:.6g}" length="{2 * size[1]:.6g}"/>', pos))
            if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                axis = quat_to_mat(quat[None])[0] @ np.array([0.0, 0.0, size[1]])
                shapes += [(f'<sphere radius="{size[0]:.6g}"/>', pos + axis),
                           (f'<sphere radius="{size[0]:.6g}"/>', pos - axis)]
        for geometry, p in shapes:
            out.append(f"    <visual>{_origin(p, quat)}<geometry>{geometry}</geometry>{material}</visual>")
    return out


def urdf_from_model(model: mujoco.MjModel, robot: str = "nao") -> str:
    """URDF text with one link per body, a revolute joint per hinge, a fixed joint otherwise."""
    names = body_names(model)
    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr(robot)}>", f'  <link name="{FRAME_WORLD}"/>']
    for b in range(1, model.nbody):
        name = names[b]
        lines.append(f"  <link name={quoteattr(name)}>")
        lines += _visuals(model, b, name)
        lines.append("  </link>")
        parent = names[model.body_parentid[b]]
        origin = _origin(model.body_pos[b], model.body_quat[b])
        if model.body_jntnum[b] == 1 and model.jnt_type[model.body_jntadr[b]] == mujoco.mjtJoint.mjJNT_HINGE:
            j = model.body_jntadr[b]
            lo, hi = model.jnt_range[j]
            lines.append(
                f'  <joint name={quoteattr(model.joint(j).name)} type="revolute">{origin}'
                f'<parent link={quoteattr(parent)}/><child link={quoteattr(name)}/>'
                '<axis xyz="{:.6g} {:.6g} {:.6g}"/>'.format(*model.jnt_axis[j])
                + f'<limit lower="{lo:.6g}" upper="{hi:.6g}" effort="10" velocity="4"/></joint>')
        else:
            lines.append(f'  <joint name={quoteattr(name + "_fixed")} type="fixed">{origin}'
                         f'<parent link={quoteattr(parent)}/><child link={quoteattr(name)}/></joint>')
    lines.append("</robot>")
    return "\n".join(lines) + "\n"
