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
from sensorimotor.datasets import ros_grid as gr
from sensorimotor.datasets import ros_labels as lb
from sensorimotor.datasets import ros_resample as rs
from sensorimotor.datasets.ros_model import urdf_to_mjcf
from sensorimotor.errors import InputFileError

MAX_URDF_BYTES = 8 << 20
#: Dictionary encoding for the string columns only: pyarrow's default tries it on every column, and on the doubles
#: of small row groups it is used and costs a third of the write (204 MB bag: 1.5 -> 1.0-1.2 CPU s, files 49 -> 31
#: MB, the same rows). The same choice as for our own logs on the conversion's side (issue 20).
FOREIGN_PARQUET_OPTIONS = {**PARQUET_OPTIONS, "use_dictionary": ["action", "target", "marker"]}
#: frames resampled at once (a few MB of arrays): per-window numpy calls cost as much as 4,096 frames' numbers
COMPUTE_FRAMES = 1 << 14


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


def plan(samples: Samples, mapping: Mapping, fps: float | None, source: str,
         urdf: str | bytes | None = None) -> gr.Plan:
    """The grid and the sorted streams of the mapped parts (checked: times, rate, effector, objects)."""
    if not samples.js_t:
        raise InputFileError(f"{source}: no {mapping.joint_states} message could be read")
    js = gr.Stream.of(samples.js_t, samples.js_q)
    ts = js.ts
    if len(samples.js_t) > 1 and len(ts) == 1:
        raise InputFileError(f"{source}: every {mapping.joint_states} message has the same time {int(ts[0])} ns "
                             f"(time.source = {mapping.time_source!r}; unset header stamps? try time.source = \"log\")")
    rate = fps or mapping.fps or rs.median_rate(ts)
    if not rate or not np.isfinite(rate):
        raise InputFileError(f"{source}: one {mapping.joint_states} message only: pass --fps")
    n = gr.grid_size(int(ts[0]), int(ts[-1]), rate)
    gr.check_frames(n, rate, source)
    p = gr.Plan(int(ts[0]), n, float(rate), int(mapping.gap * 1e9), js, samples.joints)
    if mapping.effector_link is not None and mapping.effector_frame is None:
        if urdf is None:
            raise InputFileError(f"{source}: effector.link needs the URDF (robot.urdf or robot.description_topic)")
        p.hand, p.fk = "fk", (urdf, mapping.effector_base, mapping.effector_link, source)
        from sensorimotor.datasets.ros_fk import fk_positions

        fk_positions(urdf, mapping.effector_base, mapping.effector_link, samples.joints, np.zeros((1, len(
            samples.joints))), source)  # the chain is checked before anything is written
    elif mapping.effector_frame is None and mapping.effector_pose_topic is not None:
        if not samples.pose_t:
            raise InputFileError(f"{source}: no {mapping.effector_pose_topic} message (the mapping's effector pose)")
        other = sorted(f for f in samples.pose_frames if f and f != (mapping.effector_base or "").lstrip("/"))
        if mapping.effector_base is not None and other:
            raise InputFileError(f"{source}: {mapping.effector_pose_topic} poses are in frame {other[0]!r}, not the "
                                 f"mapping's effector.base {mapping.effector_base!r} (set effector.base to it)")
        p.hand, p.pose = "pose", gr.Stream.of(samples.pose_t, samples.pose_v)
    elif mapping.effector_frame is not None:
        p.hand = "tf"
        p.edges = [gr.Stream.of(*samples.tf[e])
                   for e in _tf_path(samples, mapping.effector_base, mapping.effector_frame, source)]
    if samples.cmd_t:
        p.cmd = gr.Stream.of(samples.cmd_t, samples.cmd_q)
    for name in mapping.objects:  # each object frame: its position in objects.base, like the effector's
        p.objects[name] = [gr.Stream.of(*samples.tf[e])
                           for e in _tf_path(samples, mapping.objects_base, name, source, "object")]
    return p


def never_complete(p: gr.Plan, mapping: Mapping, hand_frames: int, object_frames: dict[str, int],
                   source: str) -> None:
    """Refuse a tf chain (effector or object) complete at no frame (counts of the frames where it is)."""
    if p.hand == "tf" and hand_frames == 0:
        raise InputFileError(f"{source}: the tf chain from {mapping.effector_base!r} to the effector "
                             f"{mapping.effector_frame!r} is never complete at any frame")
    for name, k in object_frames.items():
        if k == 0:
            raise InputFileError(f"{source}: the tf chain from {mapping.objects_base!r} to the object {name!r} is "
                                 "never complete at any frame")


def resample(samples: Samples, mapping: Mapping, fps: float | None, source: str,
             urdf: str | bytes | None = None) -> dict[str, Any]:
    """The whole grid at once (`ros_grid.window` of every frame; for small logs and tests): frame times, joint
    positions/velocities, effector xyz, objects and gap masks, and `fps`."""
    p = plan(samples, mapping, fps, source, urdf)
    r = gr.window(p, 0, p.n)
    never_complete(p, mapping, int((~r["hgap"]).sum()) if r["hgap"] is not None else 1,
                   {k: int((~g).sum()) for k, (_, g) in r["objects"].items()}, source)
    return r | {"fps": p.fps}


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
    p = plan(samples, mapping, fps, source, urdf)
    n = p.n
    segments: list[lb.Segment] = []
    if mapping.segments_topic is not None:
        segments = lb.from_topic(samples.labels, p.first_at, n)
    elif mapping.segments_csv is not None:
        segments = lb.from_csv(mapping.segments_csv, p.first_at, p.t0)
    stats = topic_stats(samples, mapping.gap)
    recovered = samples.damage is not None
    del samples  # the plan holds the sorted streams; the read buffers can go
    # The robot as replay draws it: the URDF's tree as a self-contained MJCF, named by its hash like our models.
    base = mapping.effector_base or mapping.objects_base
    mjcf = urdf_to_mjcf(urdf, source, base.lstrip("/") if base else None).encode() if urdf is not None else None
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
    fw = pq.ParquetWriter(frames_dir / fmt.PART_FILE, schema, **FOREIGN_PARQUET_OPTIONS)
    mw = pq.ParquetWriter(markers_dir / fmt.PART_FILE, fmt.MARKERS_SCHEMA, **FOREIGN_PARQUET_OPTIONS)

    def fsl(v: np.ndarray, mask: np.ndarray | None) -> pa.Array:
        return pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(v).reshape(-1)), v.shape[1],
                                                 mask=pa.array(mask) if mask is not None and mask.any() else None)
    gap_frames = hand_gaps = 0
    seen = {name: 0 for name in p.objects}
    try:
        # One window of frames at a time (flat memory), computed COMPUTE_FRAMES at once (numpy pays per call) and
        # written in row groups of `batch_frames` as before.
        for start, r in gr.windows(p, max(batch_frames, COMPUTE_FRAMES)):
            k = len(r["t"])
            frame = np.arange(start, start + k)
            gap = r["qgap"]
            gap_frames += int(gap.sum())
            nulls = pa.nulls(k, pa.list_(pa.float64()))
            values = {"joint_position": fsl(np.nan_to_num(r["q"]), gap),
                      "joint_velocity": fsl(np.nan_to_num(r["qd"]), gap),
                      "joint_effort": fsl(np.zeros((k, width)), np.ones(k, bool)),
                      "joint_command": fsl(np.zeros((k, width)), np.ones(k, bool)) if r["cmd"] is None else
                      fsl(np.nan_to_num(r["cmd"]), ~np.isfinite(r["cmd"]).all(axis=1))}
            per_frame = lb.frame_columns(segments, start, start + k)
            columns = {"t": pa.array(r["t"], pa.int64()), "frame": pa.array(frame),
                       "sim_qpos": nulls, "mocap_pos": nulls, "mocap_quat": nulls, "object_pos": nulls,
                       "segment": pa.array(per_frame["segment"], pa.int64()),
                       "action": pa.array(per_frame["action"], pa.string()),
                       "target": pa.array(per_frame["target"], pa.string()),
                       "episode": pa.array(per_frame["episode"], pa.int64())}
            columns.update({cols[qn]: arr for qn, arr in values.items()})
            fw.write_table(pa.Table.from_arrays([columns[c] for c in schema.names], schema=schema),
                           row_group_size=batch_frames)
            if r["hgap"] is not None:
                hand_gaps += int(r["hgap"].sum())
            for name, (_, g) in r["objects"].items():
                seen[name] += int((~g).sum())
            tracks = ([(effector, r["hand"], r["hgap"])] if effector is not None else []) + \
                [(name, xyz, g) for name, (xyz, g) in r["objects"].items()]
            for a in range(0, k, batch_frames):  # rows in the order of before: per `batch_frames`, each track
                s, m = slice(a, a + batch_frames), min(batch_frames, k - a)
                for name, xyz, g in tracks:  # one row per frame and marker: the effector, then the objects
                    mw.write_table(pa.Table.from_arrays([
                        pa.array(r["t"][s], pa.int64()), pa.array(frame[s]),
                        pa.array([name] * m, pa.string()), pa.array(~g[s]), pa.array(np.zeros(m, bool)),
                        pa.nulls(m, pa.float64()), pa.nulls(m, pa.float64()), fsl(xyz[s], None), fsl(xyz[s], None),
                    ], schema=fmt.MARKERS_SCHEMA))
    finally:
        fw.close()
        mw.close()
    never_complete(p, mapping, n - hand_gaps, seen, source)
    params = {"source": "foreign", "mapping_sha256": hashlib.sha256(mapping.text.encode()).hexdigest(),
              "gap_frames": gap_frames, "effector_gap_frames": hand_gaps if p.hand is not None else None,
              "topics": {t: {"schema": s.schema, "messages": s.messages, "rate_hz": round(s.rate, 3),
                             "jitter_s": round(s.jitter, 6), "gaps": s.gaps} for t, s in stats.items()}}
    src_bytes = sum(f.stat().st_size for f in bag_files(path))
    row = {
        "session": sid, "kind": mapping.kind, "behaviour": mapping.behaviour, "strategy": None,
        "params": json.dumps(params, sort_keys=True), "arm": mapping.arm, "robot": robot, "robots": [robot],
        "effector": effector, "tool": False, "seed": None, "fps": p.fps, "timestep": None,
        "duration": n / p.fps, "duration_requested": None, "frames": n,
        "detections": n - hand_gaps if p.hand is not None else 0,
        "markers": ([effector] if effector else []) + list(p.objects), "sim_joints": list(joints),
        "mjcf_sha256": mjcf_sha,
        "package_version": None, "wall_clock_start": None, "vision": None,
        "source_file": path.name, "source_sha256": sha256, "source_bytes": src_bytes,
        "interrupted": None, "recovered": recovered, "frames_salvaged": n if recovered else None,
    }
    markers_rows = n * ((1 if effector else 0) + len(p.objects))
    return StagedSession(sid, staging, row, lb.rows(segments, sid), mjcf_sha, n, markers_rows, entries)
