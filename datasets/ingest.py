"""One session log -> staged Parquet (frames, markers, segments, session row), streaming.

Messages are grouped into frames by `log_time` (every per-frame topic of a frame shares it) and written in
row groups of `batch_frames` frames, so memory does not grow with session length. The staged folder has
the dataset's layout and is moved into the dataset by `store.commit` under the lock.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from sensorimotor.datasets import format as fmt
from sensorimotor.datasets.mcap_reading import LogStream, check_basic, check_complete, check_topics
from sensorimotor.errors import InputFileError
from sensorimotor.paths import is_sha256
from sensorimotor.recorder import schemas as log

PARQUET_OPTIONS: dict[str, Any] = {"compression": "zstd", "compression_level": 3}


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


def _bool(text: str | None) -> bool | None:
    if text is None or text == "":
        return None
    return text.strip().lower() in ("true", "1", "yes")


def _num(text: str | None, cast: type) -> Any:
    """A metadata number, or None when it is missing, unparsable, not finite or beyond int64."""
    try:
        value = cast(text) if text not in (None, "") else None
    except (TypeError, ValueError, OverflowError):
        return None
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, int) and not -(2**63) <= value < 2**63:
        return None
    return value


MAX_FPS = 10_000.0
MAX_KIND = 32


def _checked_metadata(path: Path, meta: dict[str, str]) -> tuple[str, float, str | None]:
    """(kind, fps, claimed mjcf_sha256) of the `session` record, refusing values that could do harm:
    a kind too long for a folder name, an fps that is not a positive rate, a hash that is not 64 hex."""
    kind = meta.get("kind") or "session"
    if len(kind) > MAX_KIND:
        raise InputFileError(f"{path}: session metadata kind {kind[:40]!r}... is longer than {MAX_KIND} characters")
    text = meta.get("fps")
    fps = _num(text, float) if text not in (None, "") else 25.0
    if fps is None or not 0 < fps <= MAX_FPS:
        raise InputFileError(f"{path}: session metadata fps {text!r} is not a frame rate: use a number in "
                             f"(0, {MAX_FPS:g}]")
    claimed = meta.get("mjcf_sha256") or None
    if claimed is not None and not is_sha256(claimed):
        raise InputFileError(f"{path}: session metadata mjcf_sha256 {claimed[:80]!r} is not 64 lowercase hex digits")
    return kind, fps, claimed


class _FrameWriter:
    """Accumulates frame and marker rows and writes them in row groups."""

    def __init__(self, folder: Path, batch_frames: int) -> None:
        self.folder = folder
        self.batch = batch_frames
        self.frames = pq.ParquetWriter(folder / "frames.parquet", fmt.FRAMES_SCHEMA, **PARQUET_OPTIONS)
        self.markers = pq.ParquetWriter(folder / "markers.parquet", fmt.MARKERS_SCHEMA, **PARQUET_OPTIONS)
        self.n_frames = 0
        self.n_markers = 0
        self.sim_order: np.ndarray | None = None  # indices into the joint vector, MJCF order
        self.layouts: dict[str, tuple[int, np.ndarray | None]] = {}
        self._reset()

    def _reset(self) -> None:
        # Rows keep the decoded protobuf containers; their fields are pulled out once per row group with
        # list comprehensions at flush time (much cheaper than per-message Python tuples).
        self.f: dict[str, list[Any]] = {k: [] for k in ("t", "frame", "js", "cmd", "markers", "segment", "action",
                                                          "target", "episode")}

    def set_layout(self, key: str, layout: tuple[int, np.ndarray | None]) -> None:
        """The layout (joints per message, permutation) of the `key` ("js"/"cmd") messages of the rows that
        follow; a change starts a new row group, so each group is decoded with one layout."""
        old = self.layouts.get(key)
        if old is not None and (layout[0] != old[0] or not _same(layout[1], old[1])):
            self.flush()
        self.layouts[key] = layout

    def add(self, t: int, frame: int, js: Any, cmd: Any, markers: Any, seg: tuple) -> None:
        f = self.f
        f["t"].append(t)
        f["frame"].append(frame)
        f["js"].append(js)
        f["cmd"].append(cmd)
        f["markers"].append(markers)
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

    def _joints(self, key: str, attr: str) -> tuple[np.ndarray, np.ndarray]:
        """(n, 10) values of `attr` ("position", ...) in NAO_JOINTS order and the (n,) null mask."""
        rows = self.f[key]
        n = len(rows)
        mask = np.fromiter((r is None for r in rows), bool, n)
        out = np.zeros((n, fmt.N_JOINTS))
        if mask.all():
            return out, mask
        width, perm = self.layouts.get(key, (fmt.N_JOINTS, None))
        present = [r for r in rows if r is not None]
        flat = np.array([getattr(j, attr) for r in present for j in r], np.float64).reshape(len(present), width)
        out[~mask] = flat[:, perm] if perm is not None else flat[:, :fmt.N_JOINTS]
        return out, mask

    def flush(self) -> None:
        f = self.f
        n = len(f["t"])
        if n:
            q, qmask = self._joints("js", "position")
            qd, _ = self._joints("js", "velocity")
            eff, _ = self._joints("js", "effort")
            cmd, cmask = self._joints("cmd", "position")
            if self.sim_order is not None:
                # sim_qpos: the measured joint positions permuted into MJCF joint order.
                sq = q[:, self.sim_order]
                offsets = pa.array(np.arange(n + 1, dtype=np.int32) * sq.shape[1])
                sim = pa.ListArray.from_arrays(offsets, pa.array(sq.reshape(-1)),
                                               mask=pa.array(qmask) if qmask.any() else None)
            else:
                sim = pa.nulls(n, pa.list_(pa.float64()))
            null_list = pa.nulls(n, pa.list_(pa.float64()))
            table = pa.Table.from_arrays([
                pa.array(f["t"], pa.int64()), pa.array(f["frame"], pa.int64()), self._fsl(q, qmask),
                self._fsl(qd, qmask), self._fsl(eff, qmask), self._fsl(cmd, cmask), sim, null_list, null_list,
                null_list, pa.array(f["segment"], pa.int64()), pa.array(f["action"], pa.string()),
                pa.array(f["target"], pa.string()), pa.array(f["episode"], pa.int64()),
            ], schema=fmt.FRAMES_SCHEMA)
            self.frames.write_table(table)
            self.n_frames += n
            counts = np.fromiter((len(m) if m else 0 for m in f["markers"]), np.int64, n)
            obs = [o for m in f["markers"] if m for o in m]
            if obs:
                def col(name: str) -> np.ndarray:
                    return np.array([getattr(o, name) for o in obs], np.float64)

                xyz = np.column_stack([col("x"), col("y"), col("z")])
                xyz_true = np.column_stack([col("x_true"), col("y_true"), col("z_true")])
                table = pa.Table.from_arrays([
                    pa.array(np.repeat(np.asarray(f["t"], np.int64), counts)),
                    pa.array(np.repeat(np.asarray(f["frame"], np.int64), counts)),
                    pa.array([o.id for o in obs], pa.string()),
                    pa.array([o.detected for o in obs], pa.bool_()), pa.array([o.in_image for o in obs], pa.bool_()),
                    pa.array(col("u")), pa.array(col("v")), self._fsl(xyz, None), self._fsl(xyz_true, None),
                ], schema=fmt.MARKERS_SCHEMA)
                self.markers.write_table(table)
                self.n_markers += len(obs)
        self._reset()

    def close(self) -> None:
        self.flush()
        self.frames.close()
        self.markers.close()


def ingest_file(path: Path, sha256: str, staging: Path, *, recover: bool = False,
                batch_frames: int = 4096) -> StagedSession:
    """Convert one session log into `staging` (dataset layout), streaming.

    Args:
        path: the MCAP file.
        sha256: its content hash (hex); gives the session id.
        staging: an empty folder on the dataset's file system.
        recover: salvage the readable part of a damaged file instead of failing.
        batch_frames: frames per Parquet row group.

    Raises:
        InputFileError: the file cannot be converted (reason in the message).
    """
    path = Path(path)
    check_basic(path)
    if not recover:
        check_complete(path)
    stream = LogStream(path, recover=recover)
    tmp = staging / "tmp"
    tmp.mkdir(parents=True)
    writer = _FrameWriter(tmp, batch_frames)
    checked: dict[str, tuple[str, ...]] = {}  # "js"/"cmd" -> joint names of the current layout
    cur_t: int | None = None
    cur: dict[str, Any] = {}
    frame_counter = 0
    seg_state: tuple = (None, None, None, None)
    seg_start = 0
    segments: list[dict[str, Any]] = []
    n_segments = 0
    effector_hits = 0
    effector: str | None = None
    marker_ids: list[str] = []

    def emit() -> None:
        nonlocal frame_counter, effector_hits
        if not cur:
            return
        markers = cur.get("markers")
        frame = int(markers.frame) if markers is not None else frame_counter
        obs = list(markers.markers) if markers is not None else None
        if obs and effector is not None:
            effector_hits += any(o.id == effector and o.detected for o in obs)
        if obs and not marker_ids:
            marker_ids.extend(o.id for o in obs)
        writer.add(cur_t or 0, frame, cur.get("js"), cur.get("cmd"), obs, seg_state)
        frame_counter = frame + 1
        cur.clear()

    def joints_of(msg: Any, key: str) -> Any:
        """The message's joints container (None when empty), after checking its names/layout."""
        joints = msg.joints
        if not joints:
            return None
        names_checked = checked.get(key)
        # Full name check on the first message and whenever the layout changes (cheap ends check otherwise).
        if names_checked is None or len(joints) != len(names_checked) \
                or joints[0].name != names_checked[0] or joints[-1].name != names_checked[-1]:
            names = tuple(j.name for j in joints)
            missing = [n for n in fmt.NAO_JOINTS if n not in names]
            if missing:
                raise InputFileError(f"{path}: joint message lacks joint(s) {', '.join(missing)}")
            perm = None if names[:fmt.N_JOINTS] == fmt.NAO_JOINTS else np.array(
                [names.index(n) for n in fmt.NAO_JOINTS])
            writer.set_layout(key, (len(names), perm))
            checked[key] = names
        return joints

    try:
        for m in stream.messages():
            if effector is None and log.METADATA_SESSION in stream.metadata:
                effector = stream.metadata[log.METADATA_SESSION].get("effector") or None
            if writer.sim_order is None and log.ATTACHMENT_MJCF in stream.attachments:
                writer.sim_order = _sim_order(stream.attachments[log.ATTACHMENT_MJCF])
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
            elif m.topic == log.TOPIC_EVENTS:
                ev = m.msg
                # Events are logged at their frame's time, before that frame is written.
                if ev.event == "start":
                    seg_state = (n_segments, ev.action or None, ev.target or None, ev.episode)
                    seg_start = int(ev.frame)
                    n_segments += 1
                elif ev.event == "end" and seg_state[0] is not None:
                    segments.append(_segment(seg_state, seg_start, int(ev.frame)))
                    seg_state = (None, None, None, None)
        emit()
    finally:
        writer.close()
    if seg_state[0] is not None:
        segments.append(_segment(seg_state, seg_start, frame_counter))

    meta = stream.metadata.get(log.METADATA_SESSION)
    if meta is None:
        raise InputFileError(f"{path}: not a sensorimotor session log (no {log.METADATA_SESSION!r} metadata)")
    if recover:
        check_topics(path, stream.topics)
    if writer.n_frames == 0:
        reason = f" ({stream.damage})" if stream.damage else ""
        raise InputFileError(f"{path}: no frames could be read{reason}")

    kind, fps, claimed_sha = _checked_metadata(path, meta)
    sid = fmt.session_id(kind, sha256)
    for seg in segments:
        seg["session"] = sid
    frames_dir = fmt.partition_dir(staging, fmt.FRAMES_DIR, sid)
    markers_dir = fmt.partition_dir(staging, fmt.MARKERS_DIR, sid)
    frames_dir.mkdir(parents=True)
    markers_dir.mkdir(parents=True)
    (tmp / "frames.parquet").rename(frames_dir / fmt.PART_FILE)
    (tmp / "markers.parquet").rename(markers_dir / fmt.PART_FILE)

    mjcf = stream.attachments.get(log.ATTACHMENT_MJCF)
    mjcf_sha = claimed_sha
    if mjcf is not None:
        # Named by the hash of its content, whatever the metadata claims: the name is always 64 hex digits,
        # and no file can plant a model under another model's name.
        mjcf_sha = hashlib.sha256(mjcf).hexdigest()
        (staging / fmt.MODELS_DIR).mkdir()
        fmt.model_file(staging, mjcf_sha).write_bytes(mjcf)
    tmp.rmdir()

    end = stream.metadata.get(log.METADATA_SESSION_END, {})
    recovered = stream.damage is not None or (recover and not end)
    sim_joints = ([fmt.NAO_JOINTS[i] for i in writer.sim_order] if writer.sim_order is not None
                  else list(fmt.NAO_JOINTS))
    behaviour = meta.get("behaviour") or None
    row = {
        "session": sid, "kind": kind, "behaviour": behaviour,
        "strategy": behaviour if kind == "babble" else None,
        "params": meta.get("params") or None, "arm": meta.get("arm") or None,
        "robot": meta.get("robot") or None, "effector": meta.get("effector") or None,
        "tool": _bool(meta.get("tool")), "seed": _num(meta.get("seed"), int), "fps": fps,
        "timestep": _num(meta.get("timestep"), float), "duration": writer.n_frames / fps,
        "duration_requested": _num(meta.get("duration_requested"), float), "frames": writer.n_frames,
        "detections": effector_hits, "markers": _json_list(meta.get("markers")) or marker_ids,
        "sim_joints": sim_joints, "mjcf_sha256": mjcf_sha,
        "package_version": meta.get("package_version") or None,
        "wall_clock_start": meta.get("wall_clock_start") or None, "vision": meta.get("vision") or None,
        "source_file": path.name, "source_sha256": sha256, "source_bytes": path.stat().st_size,
        "interrupted": _bool(end.get("interrupted")), "recovered": bool(recovered),
        "frames_salvaged": writer.n_frames if recovered else None,
    }
    return StagedSession(sid, staging, row, segments, mjcf_sha, writer.n_frames, writer.n_markers)


def _same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))


def _segment(state: tuple, start: int, end: int) -> dict[str, Any]:
    return {"session": "", "segment": state[0], "start_frame": start, "end_frame": end,
            "action": state[1], "target": state[2], "episode": state[3]}


def _sim_order(xml: bytes) -> np.ndarray | None:
    names = [n for n in mjcf_joint_names(xml) if n in fmt.NAO_JOINTS]
    if len(names) != fmt.N_JOINTS:
        return None
    return np.array([fmt.NAO_JOINTS.index(n) for n in names])


def _json_list(text: str | None) -> list[str] | None:
    if not text:
        return None
    try:
        value = json.loads(text)
    except ValueError:
        return [s for s in re.split(r"[,\s]+", text) if s]
    return [str(v) for v in value] if isinstance(value, list) else None
