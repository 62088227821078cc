"""One session log -> staged Parquet (frames, markers, segments, session row), streaming.

Messages are grouped into frames by `log_time` (every per-frame topic of a frame shares it) and written in
row groups of `batch_frames` frames, so memory does not grow with session length. The staged folder has
the dataset's layout and is moved into the dataset by `store.commit` under the lock.
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from sensorimotor.datasets import fast_decode as fd
from sensorimotor.datasets import format as fmt
from sensorimotor.datasets.camera import CameraWriter
from sensorimotor.errors import DatasetError, InputFileError
from sensorimotor.paths import is_sha256
from sensorimotor.recorder.log import schemas as log
from sensorimotor.recorder.log.log_reader import SegmentTracker, check_topics, open_session

#: Dictionary encoding only for the string columns (labels, marker ids; names absent from a table are ignored):
#: pyarrow tries it on every column by default, and on our doubles it costs half of the write and makes the files
#: larger (30-min session: write 0.35 -> 0.17 CPU s, 18.0 -> 13.3 MiB), the same rows either way.
PARQUET_OPTIONS: dict[str, Any] = {"compression": "zstd", "compression_level": 3,
                                   "use_dictionary": ["action", "target", "marker"]}
#: The topics the converter decodes; the others (/tf, poses, images, logs) are skipped undecoded.
DECODED_TOPICS = (log.TOPIC_JOINT_STATES, log.TOPIC_JOINT_COMMAND, log.TOPIC_MARKERS, log.TOPIC_EVENTS,
                  log.TOPIC_CAMERA_IMAGE, log.TOPIC_CAMERA_CALIBRATION)


@dataclass
class StagedSession:
    """What `ingest_file` leaves in its staging folder."""

    session: str
    staging: Path
    row: dict[str, Any]
    segments: list[dict[str, Any]]
    mjcf_sha256: str | None
    frames: int
    marker_rows: int
    #: the session's robots as dataset.json names them (joints and columns)
    robots: fmt.Robots


def mjcf_mocap_bodies(xml: bytes) -> list[str]:
    """Names of the MJCF's mocap bodies in document order (MuJoCo's mocap index order)."""
    try:
        root = ET.fromstring(xml)
    except ET.ParseError:
        return []
    body = root.find("worldbody")
    if body is None:
        return []
    return [el.get("name", "") for el in body.iter("body") if el.get("mocap") == "true" and el.get("name")]


def mjcf_joint_names(xml: bytes) -> list[str]:
    """Names of the MJCF's joints in document order (MuJoCo's qpos order for hinge/slide joints)."""
    try:
        root = ET.fromstring(xml)
    except ET.ParseError:
        return []
    body = root.find("worldbody")
    if body is None:
        return []
    # Only joints inside bodies: those under <default> are classes, not joints.
    return [el.get("name", "") for el in body.iter() if el.tag in ("joint", "freejoint") and el.get("name")]


class _FrameWriter:
    """Accumulates frame and marker rows and writes them in row groups."""

    def __init__(self, folder: Path, batch_frames: int) -> None:
        self.folder = folder
        self.batch = batch_frames
        self.source = ""  # the file converted, for messages
        #: the session's robots and their joints, in the order of the joint vector the writer builds
        self.robots: dict[str, tuple[str, ...]] = {}
        self.schema: pa.Schema | None = None
        self._frames: pq.ParquetWriter | None = None  # opened at the first row group, once the robots are known
        self.markers = pq.ParquetWriter(folder / "markers.parquet", fmt.MARKERS_SCHEMA, **PARQUET_OPTIONS)
        self.n_frames = 0
        self.n_markers = 0
        self.sim_order: np.ndarray | None = None  # indices into the joint vector, MJCF order
        self.mocap: list[str] = []  # mocap bodies whose poses go into mocap_pos / mocap_quat, mocap order
        self._mocap_index: list[int] | None = None  # their positions in the /tf message
        self.layouts: dict[str, tuple[int, np.ndarray | None]] = {}
        self._reset()

    def _reset(self) -> None:
        # Rows keep the decoded protobuf containers; their fields are pulled out once per row group with
        # list comprehensions at flush time (much cheaper than per-message Python tuples).
        self.f: dict[str, list[Any]] = {k: [] for k in ("t", "frame", "js", "cmd", "markers", "tf", "segment",
                                                          "action", "target", "episode")}

    def set_layout(self, key: str, layout: tuple[int, np.ndarray | None]) -> None:
        """The layout (joints per message, permutation) of the `key` ("js"/"cmd") messages of the rows that
        follow; a change starts a new row group, so each group is decoded with one layout."""
        old = self.layouts.get(key)
        if old is not None and (layout[0] != old[0] or not _same(layout[1], old[1])):
            self.flush()
        self.layouts[key] = layout

    def add(self, t: int, frame: int, js: Any, cmd: Any, markers: Any, seg: tuple, tf: Any = None) -> None:
        f = self.f
        f["t"].append(t)
        f["frame"].append(frame)
        f["js"].append(js)
        f["cmd"].append(cmd)
        f["markers"].append(markers)
        f["tf"].append(tf)
        f["segment"].append(seg[0])
        f["action"].append(seg[1])
        f["target"].append(seg[2])
        f["episode"].append(seg[3])
        if len(f["t"]) >= self.batch:
            self.flush()

    @staticmethod
    def _fsl(values: np.ndarray, mask: np.ndarray | None) -> pa.Array:
        n, width = values.shape
        return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), width,
                                                 mask=pa.array(mask) if mask is not None and mask.any() else None)

    def _mocap(self, n: int) -> tuple[pa.Array, pa.Array]:
        """mocap_pos (3 per body) and mocap_quat (4 per body, wxyz) of each row, from its /tf message."""
        empty = pa.nulls(n, pa.list_(pa.float64()))
        rows = self.f["tf"]
        if not self.mocap or all(r is None for r in rows):
            return empty, empty
        pos: list[list[float] | None] = []
        quat: list[list[float] | None] = []
        for msg in rows:
            trs = msg.transforms if msg is not None else None
            if trs is None:
                pos.append(None)
                quat.append(None)
                continue
            idx = self._mocap_index
            if idx is None or any(i >= len(trs) or trs[i].child_frame_id != b for i, b in zip(idx, self.mocap)):
                names = [tr.child_frame_id for tr in trs]
                if not all(b in names for b in self.mocap):
                    lacking = ", ".join(b for b in self.mocap if b not in names)
                    raise InputFileError(f"{self.source}: /tf lacks the mocap bod(ies) {lacking}")
                idx = self._mocap_index = [names.index(b) for b in self.mocap]
            p: list[float] = []
            r: list[float] = []
            for i in idx:
                tr = trs[i]
                p += [tr.translation.x, tr.translation.y, tr.translation.z]
                r += [tr.rotation.w, tr.rotation.x, tr.rotation.y, tr.rotation.z]
            pos.append(p)
            quat.append(r)
        return pa.array(pos, pa.list_(pa.float64())), pa.array(quat, pa.list_(pa.float64()))

    @property
    def width(self) -> int:
        return sum(len(j) for j in self.robots.values())

    def _joints(self, key: str, attr: str) -> tuple[np.ndarray, np.ndarray]:
        """(n, width) values of `attr` ("position", ...) in the order of `robots`' joints and the (n,) null mask."""
        rows = self.f[key]
        n = len(rows)
        width = self.width
        mask = np.fromiter((r is None for r in rows), bool, n)
        out = np.zeros((n, width))
        if mask.all():
            return out, mask
        msg_width, perm = self.layouts.get(key, (width, None))
        present = [r for r in rows if r is not None]
        flat = fd.joint_values(present, attr, msg_width)
        out[~mask] = flat[:, perm] if perm is not None else flat[:, :width]
        return out, mask

    @property
    def robot_entries(self) -> fmt.Robots:
        """The session's robots as dataset.json names them."""
        return {r: fmt.robot_entry(r, js) for r, js in self.robots.items()}

    def _robot_columns(self, values: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, pa.Array]:
        """The joint-vector columns of the session's robots (a file holds only its own robots' columns)."""
        out: dict[str, pa.Array] = {}
        start = 0
        for robot, entry in self.robot_entries.items():
            span = slice(start, start + len(entry["joints"]))
            start = span.stop
            for quantity, col in fmt.robot_columns(self.robot_entries, robot).items():
                v, mask = values[quantity]
                out[col] = self._fsl(np.ascontiguousarray(v[:, span]), mask)
        return out

    @property
    def frames(self) -> pq.ParquetWriter:
        if self._frames is None:
            self.schema = fmt.frames_schema(self.robot_entries)
            self._frames = pq.ParquetWriter(self.folder / "frames.parquet", self.schema, **PARQUET_OPTIONS)
        return self._frames

    def flush(self) -> None:
        f = self.f
        n = len(f["t"])
        if n:
            q, qmask = self._joints("js", "position")
            qd, _ = self._joints("js", "velocity")
            eff, _ = self._joints("js", "effort")
            cmd, cmask = self._joints("cmd", "position")
            joints = self._robot_columns({"joint_position": (q, qmask), "joint_velocity": (qd, qmask),
                                             "joint_effort": (eff, qmask), "joint_command": (cmd, cmask)})
            if self.sim_order is not None:
                # sim_qpos: the measured joint positions permuted into MJCF joint order.
                sq = q[:, self.sim_order]
                offsets = pa.array(np.arange(n + 1, dtype=np.int32) * sq.shape[1])
                sim = pa.ListArray.from_arrays(offsets, pa.array(sq.reshape(-1)),
                                               mask=pa.array(qmask) if qmask.any() else None)
            else:
                sim = pa.nulls(n, pa.list_(pa.float64()))
            null_list = pa.nulls(n, pa.list_(pa.float64()))
            mocap_pos, mocap_quat = self._mocap(n)
            columns = {"t": pa.array(f["t"], pa.int64()), "frame": pa.array(f["frame"], pa.int64()), **joints,
                       "sim_qpos": sim, "mocap_pos": mocap_pos, "mocap_quat": mocap_quat, "object_pos": null_list,
                       "segment": pa.array(f["segment"], pa.int64()), "action": pa.array(f["action"], pa.string()),
                       "target": pa.array(f["target"], pa.string()), "episode": pa.array(f["episode"], pa.int64())}
            frames = self.frames
            assert self.schema is not None
            table = pa.Table.from_arrays([columns[name] for name in self.schema.names], schema=self.schema)
            frames.write_table(table)
            self.n_frames += n
            mc = fd.marker_columns(f["markers"])
            if mc.ids:
                table = pa.Table.from_arrays([
                    pa.array(np.repeat(np.asarray(f["t"], np.int64), mc.counts)),
                    pa.array(np.repeat(np.asarray(f["frame"], np.int64), mc.counts)),
                    pa.array(mc.ids, pa.string()), pa.array(mc.detected, pa.bool_()),
                    pa.array(mc.in_image, pa.bool_()), pa.array(np.ascontiguousarray(mc.uv[:, 0])),
                    pa.array(np.ascontiguousarray(mc.uv[:, 1])), self._fsl(mc.xyz, None),
                    self._fsl(mc.xyz_true, None),
                ], schema=fmt.MARKERS_SCHEMA)
                self.markers.write_table(table)
                self.n_markers += len(mc.ids)
        self._reset()

    def close(self) -> None:
        self.flush()
        self.frames.close()  # a session without frames still leaves a (valid, empty) file
        self.markers.close()


def ingest_file(path: Path, sha256: str, staging: Path, *, recover: bool = False,
                batch_frames: int = 4096, fast: bool = True) -> StagedSession:
    """Convert one session log into `staging` (dataset layout), streaming.

    Args:
        path: the MCAP file.
        sha256: its content hash (hex); gives the session id.
        staging: an empty folder on the dataset's file system.
        recover: salvage the readable part of a damaged file instead of failing.
        batch_frames: frames per Parquet row group.
        fast: decode our per-frame messages in bulk (`fast_decode`); False: each with the protobuf decoder
            (the same dataset, slower: the oracle of the tests).

    Raises:
        InputFileError: the file cannot be converted (reason in the message).
    """
    path = Path(path)
    stream = open_session(path, decode=DECODED_TOPICS, recover=recover,
                          hint="; pass --recover to convert the readable part",
                          bulk=fd.bulk_decoder if fast else None)
    tmp = staging / "tmp"
    tmp.mkdir(parents=True)
    writer = _FrameWriter(tmp, batch_frames)
    writer.source = str(path)
    camera = CameraWriter(tmp, str(path))
    checked: dict[str, tuple[str, ...]] = {}  # "js"/"cmd" -> joint names of the current layout
    cur_t: int | None = None
    cur: dict[str, Any] = {}
    frame_counter = 0
    tracker = SegmentTracker()
    effector_hits = 0
    effector: str | None = None
    marker_ids: list[str] = []

    def emit() -> None:
        nonlocal frame_counter, effector_hits
        if not cur:
            return
        markers = cur.get("markers")
        obs: Any
        if isinstance(markers, fd.Row):  # bulk-decoded (fast_decode.MarkerBatch)
            b, i = markers.batch, markers.index
            frame, obs = int(b.frame[i]), markers
            if effector is not None and effector in b.ids:
                effector_hits += bool(b.detected[i, b.ids.index(effector)])
            if not marker_ids:
                marker_ids.extend(b.ids)
        else:
            frame = int(markers.frame) if markers is not None else frame_counter
            obs = list(markers.markers) if markers is not None else None
            if obs and effector is not None:
                effector_hits += any(o.id == effector and o.detected for o in obs)
            if obs and not marker_ids:
                marker_ids.extend(o.id for o in obs)
        writer.add(cur_t or 0, frame, cur.get("js"), cur.get("cmd"), obs, tracker.label, cur.get("tf"))
        frame_counter = frame + 1
        cur.clear()

    def joints_of(msg: Any, key: str) -> Any:
        """The message's joints container or bulk row (None when empty), after checking its names/layout."""
        if isinstance(msg, fd.Row):  # bulk-decoded (fast_decode.JointBatch): the names are the batch's
            bnames = msg.batch.names
            if not bnames:
                return None
            if checked.get(key) is not bnames:
                layout(key, bnames)
            return msg
        joints = msg.joints
        if not joints:
            return None
        names_checked = checked.get(key)
        # Full name check on the first message and whenever the layout changes (cheap ends check otherwise).
        if names_checked is None or len(joints) != len(names_checked) \
                or joints[0].name != names_checked[0] or joints[-1].name != names_checked[-1]:
            layout(key, tuple(j.name for j in joints))
        return joints

    def layout(key: str, names: tuple[str, ...]) -> None:
        """Check a joints message's names against the session's robots and set the writer's layout."""
        if not checked:
            set_robots()
        wanted = tuple(j for js in writer.robots.values() for j in js)
        missing = [n for n in wanted if n not in names]
        if missing:
            raise InputFileError(f"{path}: joint message lacks joint(s) {', '.join(missing)}")
        perm = None if names[:len(wanted)] == wanted else np.array([names.index(n) for n in wanted])
        writer.set_layout(key, (len(names), perm))
        checked[key] = names

    def set_robots() -> None:
        """The session's robots and their joints, from its own metadata, before the first joints: the dataset
        takes its columns from them (any robot, not only those the code knows)."""
        meta = stream.session
        if meta is None or writer.robots:
            return
        robots = {r: tuple(js) for r, js in meta.robots.items() if js}
        if not robots:
            raise InputFileError(f"{path}: the session metadata names no robot with joints")
        try:
            entries = fmt.union_robots({}, {r: fmt.robot_entry(r, js) for r, js in robots.items()}, str(path))
        except DatasetError as exc:
            raise InputFileError(str(exc)) from None
        # the Nao first, then by name: the order of the dataset's columns
        writer.robots = {r: robots[r] for r in entries}

    def on_attachment(name: str, data: bytes) -> None:
        if name != log.ATTACHMENT_MJCF or writer.sim_order is not None:
            return
        if not checked:
            set_robots()
        writer.sim_order = _sim_order(data, writer.robots)
        writer.mocap = mjcf_mocap_bodies(data)
        if writer.mocap:  # the teacher's or a demonstrator's hand: its poses are read from /tf
            stream.decode_also(log.TOPIC_TF)

    stream.on_attachment = on_attachment
    try:
        for m in stream.messages():
            if effector is None and stream.session is not None:
                effector = stream.session.effector
            if cur_t is not None and m.log_time != cur_t:
                if m.log_time < cur_t:
                    raise InputFileError(f"{path}: log times go backwards on {m.topic} "
                                         f"({m.log_time} ns after {cur_t} ns)")
                emit()
            cur_t = m.log_time
            if m.topic == log.TOPIC_JOINT_STATES:
                cur["js"] = joints_of(m.msg, "js")
            elif m.topic == log.TOPIC_JOINT_COMMAND:
                cur["cmd"] = joints_of(m.msg, "cmd")
            elif m.topic == log.TOPIC_MARKERS:
                cur["markers"] = m.msg
            elif m.topic == log.TOPIC_TF:
                cur["tf"] = m.msg
            elif m.topic == log.TOPIC_EVENTS:
                # Events are logged at their frame's time, before that frame is written.
                tracker.event(m.msg)
            elif m.topic == log.TOPIC_CAMERA_CALIBRATION:
                camera.calibration(m.msg)
            elif m.topic == log.TOPIC_CAMERA_IMAGE:  # logged after its frame's messages, at the same time
                markers = cur.get("markers")
                if isinstance(markers, fd.Row):
                    frame = int(markers.batch.frame[markers.index])
                else:
                    frame = int(markers.frame) if markers is not None else frame_counter
                camera.image(m.log_time, frame, m.msg)
        set_robots()  # a session without joint messages still names its robots
        emit()
    finally:
        writer.close()
        camera.close()
    segments = [_segment(seg) for seg in tracker.finish(frame_counter)]

    meta = stream.session
    if meta is None:
        raise InputFileError(f"{path}: not a sensorimotor session log (no {log.METADATA_SESSION!r} metadata)")
    if recover:
        check_topics(path, stream.topics)
    if writer.n_frames == 0:
        reason = f" ({stream.damage})" if stream.damage else ""
        raise InputFileError(f"{path}: no frames could be read{reason}")

    kind = meta.kind
    sid = fmt.session_id(kind, sha256)
    for seg in segments:
        seg["session"] = sid
    frames_dir = fmt.partition_dir(staging, fmt.FRAMES_DIR, sid)
    markers_dir = fmt.partition_dir(staging, fmt.MARKERS_DIR, sid)
    frames_dir.mkdir(parents=True)
    markers_dir.mkdir(parents=True)
    (tmp / "frames.parquet").rename(frames_dir / fmt.PART_FILE)
    (tmp / "markers.parquet").rename(markers_dir / fmt.PART_FILE)
    if camera.n_images:
        camera_dir = fmt.partition_dir(staging, fmt.CAMERA_DIR, sid)
        camera_dir.mkdir(parents=True)
        camera.path.rename(camera_dir / fmt.PART_FILE)

    mjcf = stream.attachments.get(log.ATTACHMENT_MJCF)
    mjcf_sha = meta.mjcf_sha256
    if mjcf is not None:
        # The model file is named by the hash of what it holds, never by what the metadata claims.
        mjcf_sha = hashlib.sha256(mjcf).hexdigest()
        (staging / fmt.MODELS_DIR).mkdir()
        fmt.model_file(staging, mjcf_sha).write_bytes(mjcf)
    elif not is_sha256(mjcf_sha):  # it becomes a file name when the dataset looks for the model
        raise InputFileError(f"{path}: session metadata mjcf_sha256 {str(mjcf_sha)[:80]!r} is not 64 lowercase hex "
                             "digits")
    tmp.rmdir()

    end = stream.session_end
    raw = stream.metadata[log.METADATA_SESSION]
    fps = meta.fps
    recovered = stream.damage is not None or (recover and end is None)
    all_joints = [j for js in writer.robots.values() for j in js]
    sim_joints = [all_joints[i] for i in writer.sim_order] if writer.sim_order is not None else all_joints
    behaviour = meta.behaviour or None
    row = {
        "session": sid, "kind": kind, "behaviour": behaviour,
        "strategy": behaviour if kind == "babble" else None,
        "params": raw.get("params") or None, "arm": meta.arm,
        "robot": meta.robot, "robots": list(writer.robots), "effector": meta.effector,
        "tool": meta.tool, "seed": meta.seed, "fps": fps,
        "timestep": meta.timestep, "duration": writer.n_frames / fps,
        "duration_requested": meta.duration_requested, "frames": writer.n_frames,
        "detections": effector_hits, "markers": list(meta.markers) or marker_ids,
        "sim_joints": sim_joints, "mjcf_sha256": mjcf_sha,
        "package_version": meta.package_version or None,
        "wall_clock_start": meta.wall_clock_start or None, "vision": raw.get("vision") or None,
        "source_file": path.name, "source_sha256": sha256, "source_bytes": path.stat().st_size,
        "interrupted": end.interrupted if end is not None else None, "recovered": bool(recovered),
        "frames_salvaged": writer.n_frames if recovered else None,
    }
    return StagedSession(sid, staging, row, segments, mjcf_sha, writer.n_frames, writer.n_markers,
                         writer.robot_entries)


def _same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))


def _segment(seg: Any) -> dict[str, Any]:
    return {"session": "", "segment": seg.index, "start_frame": seg.start, "end_frame": seg.end,
            "action": seg.action, "target": seg.target, "episode": seg.episode}


def _sim_order(xml: bytes, robots: dict[str, tuple[str, ...]]) -> np.ndarray | None:
    """Indices into the session's joint vector (its robots' joints, in order) that give the MJCF's joint order."""
    joints = [j for js in robots.values() for j in js]
    names = [n for n in mjcf_joint_names(xml) if n in joints]
    if len(names) != len(joints):
        return None
    return np.array([joints.index(n) for n in names])
