"""Model overlays in the camera image: each pair's predicted effector position S*(t) (position states, m, torso
frame) projected with the camera's calibration (the `vision` metadata's fx, fy, cx, cy) from the camera's pose
at that frame, drawn as 2D points under the camera entity (`<camera>/overlays/<pair>`), so Rerun shows them on
the image beside the detected markers.

The camera's pose per frame comes from MuJoCo (`mj_kinematics` + `mj_camlight`) of the session's MJCF at the
frame's recorded joint positions (the head's joints move the Nao's camera; a scene camera stays put). Points
behind the camera or outside the image are left out of their frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def camera_poses(data: Any, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera positions (n, 3) m and rotations (n, 3, 3) (MuJoCo's: columns image right, image up, backward)
    at the session frames `frames` (n,), from the recorded joint positions."""
    import mujoco

    from sensorimotor.replay.geometry import load_model

    m = load_model(data.mjcf)
    d = mujoco.MjData(m)
    addr = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in data.joints]
    rows = np.clip(np.searchsorted(data.frame, frames), 0, len(data.frame) - 1)
    pos, rot = np.zeros((len(frames), 3)), np.zeros((len(frames), 3, 3))
    for i, r in enumerate(rows.tolist()):
        q = data.q[r]
        ok = np.isfinite(q)
        d.qpos[np.asarray(addr)[ok]] = q[ok]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        pos[i], rot[i] = d.cam_xpos[0], d.cam_xmat[0].reshape(3, 3)
    return pos, rot


def project(points: np.ndarray, pos: np.ndarray, rot: np.ndarray, k: dict[str, float]) -> tuple[np.ndarray,
                                                                                                  np.ndarray]:
    """Pixels (n, 2) of world points (n, 3) seen from per-row camera poses, and (n,) bool: in front of the camera
    and inside the image."""
    pc = np.einsum("nij,ni->nj", rot, np.asarray(points, float) - pos)  # camera frame: x right, y up, -z ahead
    depth = -pc[:, 2]
    safe = np.where(depth > 1e-9, depth, np.nan)
    uv = np.column_stack([k["cx"] + k["fx"] * pc[:, 0] / safe, k["cy"] - k["fy"] * pc[:, 1] / safe])
    with np.errstate(invalid="ignore"):
        ok = (depth > 1e-9) & (uv[:, 0] >= 0) & (uv[:, 0] < k["width"]) & (uv[:, 1] >= 0) & (uv[:, 1] < k["height"])
    return uv, ok


def log_image_overlays(rec: Any, data: Any, camera_path: str | None, overlays: Sequence[Any]) -> list[str]:
    """Log every position overlay's S* as Points2D under `camera_path`; returns the entity paths logged."""
    import rerun as rr

    from sensorimotor.replay.overlays import PAIR_COLORS
    from sensorimotor.replay.scene import time_indexes

    k = data.intrinsics
    if camera_path is None or k is None:
        return []
    out = []
    for i, ov in enumerate(overlays):
        if not ov.position or not len(ov.frame):
            continue
        pos, rot = camera_poses(data, ov.frame)
        uv, ok = project(ov.predicted[:, :3], pos, rot, k)
        color = np.array(PAIR_COLORS[i % len(PAIR_COLORS)], np.uint8)
        n = int(ok.sum())
        path = f"{camera_path}/overlays/{ov.path}"
        rec.send_columns(path, indexes=time_indexes(ov.frame, ov.t_ns), columns=rr.Points2D.columns(
            positions=uv[ok], colors=np.tile(color, (n, 1)), radii=np.full(n, 4.0, np.float32),
            labels=[ov.name] * n).partition(lengths=ok.astype(np.int64)))
        out.append(path)
    return out
