"""Logging one session's recorded data into a Rerun recording, in bulk (`send_columns`, no per-frame loop).

Entity tree (paths are constants below; bodies follow the MJCF body tree)::

    /world                                  view coordinates (torso frame: x forward, y left, z up)
    /world/torso/.../<body>                 Transform3D per frame (child in parent)
    /world/.../<body>/geom_{capsules,boxes,spheres}   static primitives from the MJCF
    /world/.../Head/<camera>                static Transform3D + Pinhole (frustum)
    /world/.../Head/<camera>/markers        Points2D (u, v) px of the detected markers
    /world/.../Head/<camera>/image          EncodedImage, when `/camera/image` was recorded
    /world/markers                          Points3D of the detected markers' estimates (torso frame, m)
    /world/effector/trail                   LineStrips3D, the effector's last `trail` frames, fading
    /joints/<joint>/{measured,command}      Scalars (rad)
    /vision/detected/<marker>               Scalars 0/1
    /segments                               TextLog at segment starts and ends
    /log                                    TextLog of `/log`

Timelines: ``frame`` (sequence) and ``sim_time`` (duration, from the recorded ns).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr

from sensorimotor.replay.geometry import RobotGeometry, load_model, robot_geometry
from sensorimotor.replay.sources import SessionData

WORLD = "/world"
MARKERS = "/world/markers"
TRAIL = "/world/effector/trail"
JOINTS = "/joints"
DETECTED = "/vision/detected"
SEGMENTS = "/segments"
LOG = "/log"
TIMELINE_FRAME, TIMELINE_TIME = "frame", "sim_time"
MARKER_COLORS = ((230, 60, 60), (60, 120, 230), (240, 170, 30), (60, 190, 90), (170, 80, 200))
CAMERA_FRUSTUM = 0.08  # m, the image plane distance drawn


@dataclass(frozen=True)
class SceneInfo:
    """What the blueprint needs to know about a logged scene."""

    camera_path: str | None
    joints: tuple[str, ...]
    markers: tuple[str, ...]


def time_indexes(frame: np.ndarray, t_ns: np.ndarray) -> list[rr.TimeColumn]:
    """The two timelines for rows at `frame` (n,) int with times `t_ns` (n,) int ns."""
    return [rr.TimeColumn(TIMELINE_FRAME, sequence=np.asarray(frame, dtype=np.int64)),
            rr.TimeColumn(TIMELINE_TIME, duration=np.asarray(t_ns, dtype=np.int64).astype("timedelta64[ns]"))]


def log_scene(rec: rr.RecordingStream, data: SessionData, *, trail: int = 25) -> SceneInfo:
    """Log every recorded stream of `data` into `rec` (static geometry, then per-frame columns)."""
    geo = robot_geometry(load_model(data.mjcf))
    rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    paths = _body_paths(data, geo)
    _log_geoms(rec, geo, paths)
    idx = time_indexes(data.frame, data.t_ns)
    if data.body_trans is not None and data.body_quat is not None:
        for b, (_parent, child) in enumerate(data.bodies):
            rec.send_columns(paths[child], indexes=idx, columns=rr.Transform3D.columns(
                translation=data.body_trans[:, b], quaternion=data.body_quat[:, b]))
    camera_path = _log_camera(rec, data, geo, paths)
    _log_markers(rec, data)
    _log_trail(rec, data, trail)
    _log_joints(rec, data)
    _log_text(rec, data)
    return SceneInfo(camera_path, data.joints, data.markers)


def _body_paths(data: SessionData, geo: RobotGeometry) -> dict[str, str]:
    """Body name -> entity path, from the logged (parent, child) pairs, else from the MJCF tree."""
    paths = {"world": WORLD}
    pairs = data.bodies or tuple((geo.names[geo.parents[b]], geo.names[b]) for b in range(1, len(geo.names)))
    for parent, child in pairs:  # parents come before children in both MuJoCo and /tf order
        paths[child] = f"{paths.get(parent, WORLD)}/{child}"
    for b, name in enumerate(geo.names):
        paths.setdefault(name, geo.paths[b])
    return paths


def _log_geoms(rec: rr.RecordingStream, geo: RobotGeometry, paths: dict[str, str]) -> None:
    for b, g in enumerate(geo.geoms):
        base = paths[geo.names[b]]
        if g.capsules:
            rec.log(f"{base}/geom_capsules", rr.Capsules3D(
                radii=[c[0] for c in g.capsules], lengths=[c[1] for c in g.capsules],
                translations=[c[2] for c in g.capsules], quaternions=[c[3] for c in g.capsules],
                colors=g.colors["capsule"], fill_mode="solid"), static=True)
        if g.boxes:
            rec.log(f"{base}/geom_boxes", rr.Boxes3D(
                half_sizes=[x[0] for x in g.boxes], centers=[x[1] for x in g.boxes],
                quaternions=[x[2] for x in g.boxes], colors=g.colors["box"], fill_mode="solid"), static=True)
        if g.spheres:
            rec.log(f"{base}/geom_spheres", rr.Ellipsoids3D(
                half_sizes=[[s[0]] * 3 for s in g.spheres], centers=[s[1] for s in g.spheres],
                colors=g.colors["sphere"], fill_mode="solid"), static=True)


def _log_camera(rec: rr.RecordingStream, data: SessionData, geo: RobotGeometry,
                paths: dict[str, str]) -> str | None:
    if geo.camera is None:
        return None
    body, pos, quat, fovy = geo.camera
    k = data.intrinsics
    path = f"{paths[geo.names[body]]}/{data.meta.get('camera') or 'bottom_camera'}"
    rec.log(path, rr.Transform3D(translation=pos, quaternion=quat), static=True)
    # MuJoCo cameras look along -z with +y up: Rerun's RUB convention.
    if k is not None:
        pin = rr.Pinhole(focal_length=[k["fx"], k["fy"]], principal_point=[k["cx"], k["cy"]],
                         width=k["width"], height=k["height"], camera_xyz=rr.ViewCoordinates.RUB,
                         image_plane_distance=CAMERA_FRUSTUM)
    else:
        pin = rr.Pinhole(fov_y=np.radians(fovy), aspect_ratio=4 / 3, width=320, height=240,
                         camera_xyz=rr.ViewCoordinates.RUB, image_plane_distance=CAMERA_FRUSTUM)
    rec.log(path, pin, static=True)
    idx = time_indexes(data.frame, data.t_ns)
    det = data.detected & np.isfinite(data.uv).all(axis=2)
    counts = det.sum(axis=1)
    colors = np.array([MARKER_COLORS[i % len(MARKER_COLORS)] for i in range(len(data.markers))], np.uint8)
    rows, cols = np.nonzero(det)
    rec.send_columns(f"{path}/markers", indexes=idx, columns=rr.Points2D.columns(
        positions=data.uv[rows, cols], colors=colors[cols], radii=np.full(len(rows), 3.0, np.float32),
        labels=np.asarray(data.markers, dtype=object)[cols].tolist()).partition(lengths=counts))
    if data.images is not None:
        t_img, blobs, media = data.images
        frames = np.round(t_img * data.fps / 1e9).astype(np.int64)
        rec.send_columns(f"{path}/image", indexes=time_indexes(frames, t_img),
                         columns=rr.EncodedImage.columns(blob=blobs, media_type=[media] * len(blobs)))
    return path


def _log_markers(rec: rr.RecordingStream, data: SessionData) -> None:
    det = data.detected & np.isfinite(data.xyz).all(axis=2)
    rows, cols = np.nonzero(det)
    colors = np.array([MARKER_COLORS[i % len(MARKER_COLORS)] for i in range(len(data.markers))], np.uint8)
    rec.send_columns(MARKERS, indexes=time_indexes(data.frame, data.t_ns), columns=rr.Points3D.columns(
        positions=data.xyz[rows, cols], colors=colors[cols], radii=np.full(len(rows), 0.012, np.float32),
        labels=np.asarray(data.markers, dtype=object)[cols].tolist()).partition(lengths=det.sum(axis=1)))


def trail_strips(points: np.ndarray, length: int, pieces: int = 5) -> tuple[list[np.ndarray], np.ndarray,
                                                                            np.ndarray]:
    """A fading trail per frame: the last `length` points cut into up to `pieces` strips, oldest faintest.

    Args:
        points: (n, 3) positions (m); NaN rows are skipped by the strips that would contain them.

    Returns:
        strips (list of (k, 3) arrays), alpha (len(strips),) uint8, strips per frame (n,) int.
    """
    n = len(points)
    step = max(1, int(np.ceil(length / pieces)))
    strips: list[np.ndarray] = []
    alpha: list[int] = []
    counts = np.zeros(n, np.int64)
    good = np.isfinite(points).all(axis=1)
    for i in range(n):
        start = max(0, i - length + 1)
        bounds = list(range(i, start - 1, -step))  # newest piece first
        for j, hi in enumerate(bounds):
            lo = max(start, hi - step)
            if hi <= lo or not good[lo:hi + 1].all():
                continue
            strips.append(points[lo:hi + 1])
            alpha.append(int(255 * (1 - j / pieces)))
            counts[i] += 1
    return strips, np.asarray(alpha, np.uint8), counts


def _log_trail(rec: rr.RecordingStream, data: SessionData, trail: int) -> None:
    eff = data.effector
    if not trail or eff not in data.markers:
        return
    pts = data.xyz_true[:, data.markers.index(eff)]
    strips, alpha, counts = trail_strips(pts, trail)
    colors = np.zeros((len(alpha), 4), np.uint8)
    colors[:, :3] = (255, 200, 40)
    colors[:, 3] = alpha
    rec.send_columns(TRAIL, indexes=time_indexes(data.frame, data.t_ns), columns=rr.LineStrips3D.columns(
        strips=strips, colors=colors, radii=np.full(len(strips), 0.003, np.float32)).partition(lengths=counts))


def _log_joints(rec: rr.RecordingStream, data: SessionData) -> None:
    for j, name in enumerate(data.joints):
        for kind, values, color in (("measured", data.q[:, j], (40, 120, 220)),
                                    ("command", data.cmd[:, j], (230, 120, 30))):
            ok = np.isfinite(values)
            path = f"{JOINTS}/{name}/{kind}"
            rec.log(path, rr.SeriesLines(names=f"{name} {kind} (rad)", colors=[color], widths=1.5), static=True)
            if ok.any():
                rec.send_columns(path, indexes=time_indexes(data.frame[ok], data.t_ns[ok]),
                                 columns=rr.Scalars.columns(scalars=values[ok]))
    idx = time_indexes(data.frame, data.t_ns)
    for m, name in enumerate(data.markers):
        path = f"{DETECTED}/{name}"
        rec.log(path, rr.SeriesLines(names=f"{name} detected", colors=[MARKER_COLORS[m % len(MARKER_COLORS)]]),
                static=True)
        rec.send_columns(path, indexes=idx, columns=rr.Scalars.columns(scalars=data.detected[:, m].astype(float)))


def _log_text(rec: rr.RecordingStream, data: SessionData) -> None:
    if data.segments:
        frames, texts, levels = [], [], []
        for start, end, action, target, episode in data.segments:
            label = " ".join(x for x in (action, f"on {target}" if target else "", f"(episode {episode})") if x)
            frames += [start, end]
            texts += [f"start: {label}", f"end: {label}"]
            levels += ["INFO", "DEBUG"]
        order = np.argsort(frames, kind="stable")
        fr = np.asarray(frames, np.int64)[order]
        rec.send_columns(SEGMENTS, indexes=time_indexes(fr, fr * int(1e9 / data.fps)),
                         columns=rr.TextLog.columns(text=[texts[i] for i in order], level=[levels[i] for i in order]))
    if data.log:
        t = np.array([x[0] for x in data.log], np.int64)
        rec.send_columns(LOG, indexes=time_indexes(np.round(t * data.fps / 1e9).astype(np.int64), t),
                         columns=rr.TextLog.columns(text=[x[2] for x in data.log], level=[x[1] for x in data.log]))
