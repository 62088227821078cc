"""A foreign log (ROS 2 bag, Foxglove MCAP) + its mapping -> a staged session of the dataset (format 3).

The bag is read into numeric streams (`ros_read`), resampled onto one rate (`ros_resample`), and written as the
same frames / markers / sessions rows as our own logs: the robot's joints from the URDF, the effector's position
(in the mapping's base frame) as the marker named after the effector frame, so `hand_xyz` and `robot_joints`
work as for a simulated session. Gap frames keep their row with null joints / an undetected effector.
"""

from __future__ import annotations

import hashlib
import json
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.datasets import format as fmt
from sensorimotor.datasets.ingest import PARQUET_OPTIONS, StagedSession
from sensorimotor.datasets.ros_mapping import Mapping
from sensorimotor.datasets.ros_read import Samples, bag_files, read_bag, read_description, topic_stats
from sensorimotor.datasets import ros_labels as lb
from sensorimotor.datasets import ros_resample as rs
from sensorimotor.datasets.ros_model import urdf_to_mjcf
from sensorimotor.errors import InputFileError

MAX_URDF_BYTES = 8 << 20
MAX_FRAMES = 50_000_000  # 5.8 days at 100 Hz: a grid beyond it is a bad stamp, not a session


def bag_sha256(path: Path, mapping: Mapping, fps: float | None = None) -> str:
    """The content hash of a bag as converted: its files' bytes and the mapping's text (another mapping makes
    another session)."""
    from sensorimotor.paths import file_sha256

    h = hashlib.sha256(b"sensorimotor-foreign-1\0")
    for f in bag_files(path):
        h.update(bytes.fromhex(file_sha256(f)))
    h.update(mapping.text.encode())
    if fps:  # another rate makes another session
        h.update(f"\0fps={float(fps)!r}".encode())
    return h.hexdigest()


def urdf_joints(text: str | bytes, source: str, folder: Path | None = None) -> dict[str, tuple[float, float]]:
    """The moving joints of a URDF (name -> (lower, upper) rad or m; ±π for continuous), in document order.

    Raises:
        InputFileError: too large, a DTD/entity (refused, never expanded), not a URDF, a mesh path outside the
            URDF's folder (refused, never read: meshes are not needed here).
    """
    data = text.encode() if isinstance(text, str) else text
    if len(data) > MAX_URDF_BYTES:
        raise InputFileError(f"{source}: the URDF is {len(data):,} bytes, over the limit of {MAX_URDF_BYTES:,}")
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise InputFileError(f"{source}: the URDF declares a DTD or entities (refused)")
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise InputFileError(f"{source}: the URDF does not parse as XML ({exc})") from None
    if root.tag != "robot":
        raise InputFileError(f"{source}: the root element is <{root.tag}>, a URDF has <robot>")
    if folder is not None:
        base = folder.resolve()
        for mesh in root.iter("mesh"):
            name = mesh.get("filename", "")
            rel = name.split("://", 1)[1].split("/", 1)[-1] if name.startswith("package://") else name
            if "://" in rel or rel.startswith("/") or not (base / rel).resolve().is_relative_to(base):
                raise InputFileError(f"{source}: mesh {name[:120]!r} points outside the URDF's folder {base} "
                                     "(refused, never read)")
    out: dict[str, tuple[float, float]] = {}
    for j in root.iter("joint"):
        kind, name = j.get("type"), j.get("name")
        if kind not in ("revolute", "continuous", "prismatic") or not name:
            continue
        lim = j.find("limit")
        if kind == "continuous" or lim is None:
            out[name] = (-np.pi, np.pi)
        else:
            out[name] = (float(lim.get("lower", "-3.14159")), float(lim.get("upper", "3.14159")))
    if not out:
        raise InputFileError(f"{source}: the URDF has no moving joint (revolute, continuous or prismatic)")
    return out


def _robot_joints(mapping: Mapping, description: str | None, source: str) -> tuple[str, ...]:
    if mapping.urdf is not None:
        p = Path(mapping.urdf)
        if not p.is_file():
            raise InputFileError(f"{p}: the mapping's robot.urdf is not a file")
        if p.stat().st_size > MAX_URDF_BYTES:
            raise InputFileError(f"{p}: {p.stat().st_size:,} bytes, over the limit of {MAX_URDF_BYTES:,}")
        urdf = urdf_joints(p.read_bytes(), str(p), p.parent)
    elif description is not None:
        urdf = urdf_joints(description, f"{source} {mapping.description_topic}")
    else:
        raise InputFileError(f"{source}: no {mapping.description_topic} message (the mapping's robot description)")
    if mapping.joints:
        lacking = [j for j in mapping.joints if j not in urdf]
        if lacking:
            raise InputFileError(f"{source}: the mapping's joint(s) {', '.join(lacking)} are not in the URDF; its "
                                 f"joints: {', '.join(urdf)}")
        return mapping.joints
    return tuple(urdf)


def _tf_path(samples: Samples, base: str, frame: str, source: str, what: str = "effector"
             ) -> list[tuple[str, str]]:
    """The tf edges from `base` down to `frame` (raises when the chain is never complete)."""
    parent = {c: p for p, c in samples.tf}
    path, cur = [], frame
    while cur != base:
        if cur not in parent or len(path) > 256:
            known = ", ".join(sorted({f for e in samples.tf for f in e})[:30]) or "none"
            raise InputFileError(f"{source}: the tf chain from {base!r} to the {what} {frame!r} is never complete "
                                 f"(no parent of {cur!r}); frames: {known}")
        path.append((parent[cur], cur))
        cur = parent[cur]
    return path[::-1]


def resample(samples: Samples, mapping: Mapping, fps: float | None, source: str,
             urdf: str | bytes | None = None) -> dict[str, Any]:
    """Frame times, joint positions/velocities, effector xyz and gap masks on the fixed-rate grid."""
    if not samples.js_t:
        raise InputFileError(f"{source}: no {mapping.joint_states} message could be read")
    ts = np.asarray(samples.js_t, np.int64)
    qs = np.vstack(samples.js_q)
    if len(ts) > 1 and ts.min() == ts.max():
        raise InputFileError(f"{source}: every {mapping.joint_states} message has the same time {int(ts[0])} ns "
                             f"(time.source = {mapping.time_source!r}; unset header stamps? try time.source = \"log\")")
    rate = fps or mapping.fps or rs.median_rate(ts)
    if not rate or not np.isfinite(rate):
        raise InputFileError(f"{source}: one {mapping.joint_states} message only: pass --fps")
    n = int((ts.max() - ts.min()) * rate / 1e9) + 1
    if n > MAX_FRAMES:
        raise InputFileError(f"{source}: {n:,} frames at {rate:g} Hz, over the limit of {MAX_FRAMES:,} (bad stamps?)")
    at = rs.grid(int(ts.min()), int(ts.max()), rate)
    gap_ns = int(mapping.gap * 1e9)
    q, qgap = rs.linear(ts, qs, at, gap_ns)
    qd = np.gradient(q, at / 1e9, axis=0) if len(at) > 1 else np.zeros_like(q)
    hand = hgap = None
    if mapping.effector_link is not None and mapping.effector_frame is None:
        from sensorimotor.datasets.ros_fk import fk_positions

        if urdf is None:
            raise InputFileError(f"{source}: effector.link needs the URDF (robot.urdf or robot.description_topic)")
        hand = fk_positions(urdf, mapping.effector_base, mapping.effector_link, samples.joints, q, source)
        hgap = ~np.isfinite(hand).all(axis=1)
    elif mapping.effector_frame is None and mapping.effector_pose_topic is not None:
        if not samples.pose_t:
            raise InputFileError(f"{source}: no {mapping.effector_pose_topic} message (the mapping's effector pose)")
        other = sorted(f for f in samples.pose_frames if f and f != (mapping.effector_base or "").lstrip("/"))
        if mapping.effector_base is not None and other:
            raise InputFileError(f"{source}: {mapping.effector_pose_topic} poses are in frame {other[0]!r}, not the "
                                 f"mapping's effector.base {mapping.effector_base!r} (set effector.base to it)")
        hand, hgap = rs.linear(np.asarray(samples.pose_t, np.int64), np.vstack(samples.pose_v), at, gap_ns)
    elif mapping.effector_frame is not None:
        edges = _tf_path(samples, mapping.effector_base, mapping.effector_frame, source)
        poses = [rs.poses(np.asarray(samples.tf[e][0]), np.vstack(samples.tf[e][1]), at, gap_ns) for e in edges]
        hand = rs.chain(poses)
        hgap = ~np.isfinite(hand).all(axis=1)
        if hgap.all():
            raise InputFileError(f"{source}: the tf chain from {mapping.effector_base!r} to the effector "
                                 f"{mapping.effector_frame!r} is never complete at any frame")
    cmd = rs.hold(np.asarray(samples.cmd_t), np.vstack(samples.cmd_q), at) if samples.cmd_t else None
    objects = {}
    for name in mapping.objects:  # each object frame: its position in objects.base, like the effector's
        edges = _tf_path(samples, mapping.objects_base, name, source, "object")
        xyz = rs.chain([rs.poses(np.asarray(samples.tf[e][0]), np.vstack(samples.tf[e][1]), at, gap_ns)
                        for e in edges])
        objects[name] = (xyz, ~np.isfinite(xyz).all(axis=1))
        if objects[name][1].all():
            raise InputFileError(f"{source}: the tf chain from {mapping.objects_base!r} to the object {name!r} is "
                                 "never complete at any frame")
    return {"t": at, "fps": rate, "q": q, "qd": qd, "qgap": qgap, "hand": hand, "hgap": hgap, "cmd": cmd,
            "objects": objects}


def ingest_foreign(path: Path, sha256: str, staging: Path, mapping: Mapping, *, recover: bool = False,
                   batch_frames: int = 4096, fps: float | None = None) -> StagedSession:
    """Convert one foreign log into `staging` (dataset layout), like `ingest.ingest_file` does our own logs.

    Raises:
        InputFileError: the bag cannot be converted through the mapping (reason in the message).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    source = str(path)
    # The joints come from the URDF, which may itself be in the bag: read the description first when it is.
    description = None
    if mapping.urdf is None:
        description = read_description(path, mapping, recover=recover)
    joints = _robot_joints(mapping, description, source)
    samples = read_bag(path, mapping, joints=joints, recover=recover)
    urdf = Path(mapping.urdf).read_bytes() if mapping.urdf is not None else description
    r = resample(samples, mapping, fps, source, urdf)
    n = len(r["t"])
    segments: list[lb.Segment] = []
    if mapping.segments_topic is not None:
        segments = lb.from_topic(samples.labels, r["t"])
    elif mapping.segments_csv is not None:
        segments = lb.from_csv(mapping.segments_csv, r["t"])
    per_frame = lb.frame_columns(segments, n)
    # The robot as replay draws it: the URDF's tree as a self-contained MJCF, named by its hash like our models.
    mjcf = urdf_to_mjcf(urdf, source).encode() if urdf is not None else None
    mjcf_sha = hashlib.sha256(mjcf).hexdigest() if mjcf is not None else None
    if mjcf is not None:
        (staging / fmt.MODELS_DIR).mkdir(exist_ok=True)
        fmt.model_file(staging, mjcf_sha).write_bytes(mjcf)
    robot = mapping.robot
    entries = {robot: fmt.robot_entry(robot, joints)}
    sid = fmt.session_id(mapping.kind, sha256)
    schema = fmt.frames_schema(entries)
    cols = fmt.robot_columns(entries, robot)
    frames_dir = fmt.partition_dir(staging, fmt.FRAMES_DIR, sid)
    markers_dir = fmt.partition_dir(staging, fmt.MARKERS_DIR, sid)
    frames_dir.mkdir(parents=True)
    markers_dir.mkdir(parents=True)
    width = len(joints)
    effector = mapping.effector_frame or mapping.effector_link or ("effector" if mapping.effector_pose_topic else None)
    fw = pq.ParquetWriter(frames_dir / fmt.PART_FILE, schema, **PARQUET_OPTIONS)
    mw = pq.ParquetWriter(markers_dir / fmt.PART_FILE, fmt.MARKERS_SCHEMA, **PARQUET_OPTIONS)

    def fsl(v: np.ndarray, mask: np.ndarray | None) -> pa.Array:
        return pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(v).reshape(-1)), v.shape[1],
                                                 mask=pa.array(mask) if mask is not None and mask.any() else None)
    try:
        for s in range(0, n, batch_frames):
            sl = slice(s, min(n, s + batch_frames))
            k = sl.stop - sl.start
            gap = r["qgap"][sl]
            q = np.nan_to_num(r["q"][sl])
            qd = np.nan_to_num(r["qd"][sl])
            nulls = pa.nulls(k, pa.list_(pa.float64()))
            values = {"joint_position": fsl(q, gap), "joint_velocity": fsl(qd, gap),
                      "joint_effort": fsl(np.zeros((k, width)), np.ones(k, bool)),
                      "joint_command": fsl(np.zeros((k, width)), np.ones(k, bool)) if r["cmd"] is None else
                      fsl(np.nan_to_num(r["cmd"][sl]), ~np.isfinite(r["cmd"][sl]).all(axis=1))}
            columns = {"t": pa.array(r["t"][sl], pa.int64()), "frame": pa.array(np.arange(sl.start, sl.stop)),
                       "sim_qpos": nulls, "mocap_pos": nulls, "mocap_quat": nulls, "object_pos": nulls,
                       "segment": pa.array(per_frame["segment"][sl], pa.int64()),
                       "action": pa.array(per_frame["action"][sl], pa.string()),
                       "target": pa.array(per_frame["target"][sl], pa.string()),
                       "episode": pa.array(per_frame["episode"][sl], pa.int64())}
            columns.update({cols[qn]: arr for qn, arr in values.items()})
            fw.write_table(pa.Table.from_arrays([columns[c] for c in schema.names], schema=schema))
            tracks = ([(effector, r["hand"], r["hgap"])] if effector is not None else []) + \
                [(name, xyz, gap) for name, (xyz, gap) in r["objects"].items()]
            for name, xyz_all, gap_all in tracks:  # one row per frame and marker: the effector, then objects
                xyz = xyz_all[sl]
                det = ~gap_all[sl]
                mw.write_table(pa.Table.from_arrays([
                    pa.array(r["t"][sl], pa.int64()), pa.array(np.arange(sl.start, sl.stop)),
                    pa.array([name] * k, pa.string()), pa.array(det), pa.array(np.zeros(k, bool)),
                    pa.nulls(k, pa.float64()), pa.nulls(k, pa.float64()), fsl(xyz, None), fsl(xyz, None),
                ], schema=fmt.MARKERS_SCHEMA))
    finally:
        fw.close()
        mw.close()
    stats = topic_stats(samples, mapping.gap)
    params = {"source": "foreign", "mapping_sha256": hashlib.sha256(mapping.text.encode()).hexdigest(),
              "gap_frames": int(r["qgap"].sum()),
              "effector_gap_frames": int(r["hgap"].sum()) if r["hgap"] is not None else None,
              "topics": {t: {"schema": s.schema, "messages": s.messages, "rate_hz": round(s.rate, 3),
                             "jitter_s": round(s.jitter, 6), "gaps": s.gaps} for t, s in stats.items()}}
    recovered = samples.damage is not None
    src_bytes = sum(f.stat().st_size for f in bag_files(path))
    row = {
        "session": sid, "kind": mapping.kind, "behaviour": mapping.behaviour, "strategy": None,
        "params": json.dumps(params, sort_keys=True), "arm": mapping.arm, "robot": robot, "robots": [robot],
        "effector": effector, "tool": False, "seed": None, "fps": float(r["fps"]), "timestep": None,
        "duration": n / r["fps"], "duration_requested": None, "frames": n,
        "detections": int((~r["hgap"]).sum()) if r["hgap"] is not None else 0,
        "markers": ([effector] if effector else []) + list(r["objects"]), "sim_joints": list(joints),
        "mjcf_sha256": mjcf_sha,
        "package_version": None, "wall_clock_start": None, "vision": None,
        "source_file": path.name, "source_sha256": sha256, "source_bytes": src_bytes,
        "interrupted": None, "recovered": recovered, "frames_salvaged": n if recovered else None,
    }
    markers_rows = n * ((1 if effector else 0) + len(r["objects"]))
    return StagedSession(sid, staging, row, lb.rows(segments, sid), mjcf_sha, n, markers_rows, entries)
