"""One session log -> staged Parquet (frames, markers, segments, session row), streaming.

Messages are grouped into frames by `log_time` (every per-frame topic of a frame shares it) and written in
row groups of `batch_frames` frames, so memory does not grow with session length. The staged folder has
the dataset's layout and is moved into the dataset by `store.commit` under the lock.

Two paths give the same rows: `take` handles one decoded message at a time (the general decoder's, and
whatever is unusual); `take_segment` takes a stretch of bulk-decoded messages (`bulk_walk.BulkSegment`) and
groups its frames with numpy (`frame_blocks`) into column blocks (`frame_writer.Block`).
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.datasets import fast_decode as fd
from sensorimotor.datasets import format as fmt
from sensorimotor.datasets import frame_blocks
from sensorimotor.datasets.attention import TOPIC as TOPIC_SALIENCY
from sensorimotor.datasets.attention import AttentionWriter
from sensorimotor.datasets.camera import CameraWriter
from sensorimotor.datasets.frame_writer import PARQUET_OPTIONS  # noqa: F401 - re-exported (ros_ingest, bench)
from sensorimotor.datasets.frame_writer import Block, FrameWriter, no_markers
from sensorimotor.errors import DatasetError, InputFileError
from sensorimotor.paths import is_sha256
from sensorimotor.recorder.log import schemas as log
from sensorimotor.recorder.log.bulk_walk import BulkSegment
from sensorimotor.recorder.log.log_reader import SegmentTracker, check_topics, open_session

#: The topics whose messages come in bulk segments (`take_segment`), in the order of their codes
_RUN_TOPICS = (log.TOPIC_JOINT_STATES, log.TOPIC_JOINT_COMMAND, log.TOPIC_MARKERS, log.TOPIC_TF)
#: The topics the converter decodes; the others (/tf, poses, images, logs) are skipped undecoded.
DECODED_TOPICS = (log.TOPIC_JOINT_STATES, log.TOPIC_JOINT_COMMAND, log.TOPIC_MARKERS, log.TOPIC_EVENTS,
                  log.TOPIC_CAMERA_IMAGE, log.TOPIC_CAMERA_CALIBRATION, TOPIC_SALIENCY)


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
    writer = FrameWriter(tmp, batch_frames)
    writer.source = str(path)
    camera = CameraWriter(tmp, str(path))
    attention = AttentionWriter(tmp, str(path))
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

    def take(topic: str, log_time: int, msg: Any) -> None:
        """One decoded message (a protobuf message or a bulk `fast_decode.Row`), in file order."""
        nonlocal cur_t, effector
        if pending:
            flush_pending(log_time)
        if effector is None and stream.session is not None:
            effector = stream.session.effector
        if cur_t is not None and log_time != cur_t:
            if log_time < cur_t:
                raise InputFileError(f"{path}: log times go backwards on {topic} ({log_time} ns after {cur_t} ns)")
            emit()
        cur_t = log_time
        if topic == log.TOPIC_JOINT_STATES:
            cur["js"] = joints_of(msg, "js")
        elif topic == log.TOPIC_JOINT_COMMAND:
            cur["cmd"] = joints_of(msg, "cmd")
        elif topic == log.TOPIC_MARKERS:
            cur["markers"] = msg
        elif topic == log.TOPIC_TF:
            cur["tf"] = msg
        elif topic == log.TOPIC_EVENTS:
            # Events are logged at their frame's time, before that frame is written.
            tracker.event(msg)
        elif topic == log.TOPIC_CAMERA_CALIBRATION:
            camera.calibration(msg)
        elif topic == log.TOPIC_CAMERA_IMAGE:  # logged after its frame's messages, at the same time
            markers = cur.get("markers")
            if isinstance(markers, fd.Row):
                frame = int(markers.batch.frame[markers.index])
            else:
                frame = int(markers.frame) if markers is not None else frame_counter
            camera.image(log_time, frame, msg)
        elif topic == TOPIC_SALIENCY:  # an attention session's (JSON: the raw bytes)
            attention.message(log_time, msg)

    def take_messages(g: frame_blocks.Grouping, seg: BulkSegment, lo: int, hi: int) -> None:
        """Messages lo..hi-1 (file order) of a segment, the way `take` has them."""
        for j in range(lo, hi):
            take(_RUN_TOPICS[int(g.topic[j])], int(g.time[j]), fd.Row(seg.batches[int(g.run[j])], int(g.row[j])))

    def take_segment(seg: BulkSegment) -> None:
        """Bulk-decoded messages: what `take` does with each in file order, its frames (but one the frame open
        before it continues) grouped with numpy and held as `pending` until the next message shows whether
        more comes at the last one's time."""
        nonlocal effector, cur_t
        if pending:
            flush_pending(int(seg.log_times[0]))
        if effector is None and stream.session is not None:
            effector = stream.session.effector
        g = frame_blocks.group(seg, _RUN_TOPICS, cur_t, bool(cur))  # (after an event, no frame is open)
        n = len(g.group_time)
        frames = range(1 if g.continues else 0, n)
        if g.backwards or (len(frames) and not _uniform(g, seg, frames)):
            take_messages(g, seg, 0, len(g.time))  # one at a time (refused at the same message, the same frames)
            return
        if g.continues:
            take_messages(g, seg, 0, int(g.start[1]))
            if n == 1:
                return
        emit()
        pending.append((g, seg, frames))
        cur_t = int(g.group_time[-1])

    def flush_pending(t: int | None) -> None:
        """Add the pending frames, the next message being at log time `t` (None: none): at (or before) the last
        frame's time, that frame is opened again, as the message loop would have it open."""
        g, seg, frames = pending.pop()
        last = frames.stop - 1
        if t is not None and t <= int(g.group_time[last]):
            if frames.start < last:
                writer.add_block(block(g, seg, range(frames.start, last)))
            take_messages(g, seg, int(g.start[last]), int(g.start[last + 1]))
        else:
            writer.add_block(block(g, seg, frames))

    def block(g: frame_blocks.Grouping, seg: BulkSegment, frames: range) -> Block:
        """Frames `frames` of `g` (complete, after the open frame was emitted) as a block, as `emit` would add
        them one by one."""
        nonlocal effector_hits, frame_counter
        lo, hi = frames.start, frames.stop
        m = hi - lo
        picks = [g.last[k][lo:hi] for k in range(len(_RUN_TOPICS))]
        parts = [_by_run(g, seg, p) for p in picks]
        for k, key in ((0, "js"), (1, "cmd")):  # the layout checks `joints_of` makes
            full = [b for b, _, _ in parts[k] if b.names]
            if full and checked.get(key) is not full[0].names:
                layout(key, full[0].names)
        width = writer.width
        values: dict[str, tuple[dict[str, np.ndarray], np.ndarray]] = {}
        for k, key in ((0, "js"), (1, "cmd")):
            attrs = ("position", "velocity", "effort") if key == "js" else ("position",)
            out = {a: np.zeros((m, width)) for a in attrs}
            null = np.ones(m, bool)
            for b, rows, f in parts[k]:
                if not b.names:  # an empty message: no joints (null)
                    continue
                perm = writer.layouts[key][1]
                for a in attrs:
                    v = b.values(a)[rows]
                    out[a][f] = v[:, perm] if perm is not None else v[:, :width]
                null[f] = False
            values[key] = (out, null)
        has = picks[2] >= 0
        mframe = np.zeros(m, np.int64)
        if parts[2]:
            ids = parts[2][0][0].ids
            k = int(has.sum())
            det, img = np.zeros((k, len(ids)), bool), np.zeros((k, len(ids)), bool)
            uv, xyz, true = np.zeros((k, len(ids), 2)), np.zeros((k, len(ids), 3)), np.zeros((k, len(ids), 3))
            at = np.cumsum(has) - 1  # a frame's row among those with markers
            for b, rows, f in parts[2]:
                i = at[f]
                det[i], img[i], uv[i], xyz[i], true[i] = (b.detected[rows], b.in_image[rows], b.uv[rows],
                                                          b.xyz[rows], b.xyz_true[rows])
                mframe[f] = b.frame[rows]
            if effector is not None and effector in ids:
                effector_hits += int(det[:, ids.index(effector)].sum())
            if not marker_ids:
                marker_ids.extend(ids)
            markers = fd.MarkerColumns(np.where(has, len(ids), 0).astype(np.int64), list(ids) * k, det.reshape(-1),
                                       img.reshape(-1), uv.reshape(-1, 2), xyz.reshape(-1, 3), true.reshape(-1, 3))
        else:
            markers = no_markers(m)
        frames = frame_blocks.frame_numbers(mframe, has, frame_counter)
        frame_counter = int(frames[-1]) + 1
        label = tracker.label
        (js, jnull), (cmd, cnull) = values["js"], values["cmd"]
        bodies = len(writer.mocap)
        pos, quat, mnull = np.zeros((m, 3 * bodies)), np.zeros((m, 4 * bodies)), np.ones(m, bool)
        for b, rows, f in parts[3] if bodies else ():  # the mocap bodies' poses from /tf (`FrameWriter._mocap_arrays`)
            idx = writer.mocap_index(b.children)
            pos[f] = b.trans[rows][:, idx].reshape(len(f), -1)
            quat[f] = b.quat[rows][:, idx].reshape(len(f), -1)
            mnull[f] = False
        return Block(g.group_time[lo:hi].copy(), frames, js["position"], js["velocity"], js["effort"], jnull,
                     cmd["position"], cnull, markers, pos, quat, mnull,
                     {"segment": [label[0]] * m, "action": [label[1]] * m, "target": [label[2]] * m,
                      "episode": [label[3]] * m})

    stream.on_attachment = on_attachment
    stream.bulk_segments = fast  # a walk batch's bulk-decoded messages come as arrays (`take_segment`)
    pending: list[tuple[frame_blocks.Grouping, BulkSegment, range]] = []  # frames grouped, not added yet
    try:
        for m in stream.messages():
            if isinstance(m.msg, BulkSegment):
                take_segment(m.msg)
            else:
                take(m.topic, m.log_time, m.msg)
        if pending:
            flush_pending(None)
        set_robots()  # a session without joint messages still names its robots
        emit()
    finally:
        writer.close()
        camera.close()
        attention.close()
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
    if attention.n_rows:
        attention_dir = fmt.partition_dir(staging, fmt.ATTENTION_DIR, sid)
        attention_dir.mkdir(parents=True)
        attention.path.rename(attention_dir / fmt.PART_FILE)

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


def _by_run(g: frame_blocks.Grouping, seg: BulkSegment, picks: np.ndarray
            ) -> list[tuple[Any, np.ndarray, np.ndarray]]:
    """(batch, rows in it, frames) of each batch among the frames' `picks` (a message per frame of one topic or -1)."""
    f = np.flatnonzero(picks >= 0)
    j = picks[f]
    r = g.run[j]
    out = []
    for run in np.unique(r).tolist():
        at = r == run
        out.append((seg.batches[run], g.row[j[at]], f[at]))
    return out


def _uniform(g: frame_blocks.Grouping, seg: BulkSegment, frames: range) -> bool:
    """Whether the messages of `frames` of `g` have one layout per topic (one tuple of joint names, of marker ids)
    and frame numbers far from the int64 limit: then `ingest_file`'s block gives what one message at a time
    gives."""
    lo, hi = int(g.start[frames.start]), int(g.start[frames.stop])
    pairs = np.unique(g.topic[lo:hi] * len(seg.batches) + g.run[lo:hi]).tolist()
    names: dict[int, set[int]] = {}
    for pair in pairs:
        k, b = divmod(pair, len(seg.batches))
        batch = seg.batches[b]
        what = batch.ids if k == 2 else batch.children if k == 3 else batch.names
        if what:
            names.setdefault(k, set()).add(id(what))
        if k == 2 and len(batch.frame) and int(batch.frame.max()) > 1 << 62:
            return False
    return all(len(v) == 1 for v in names.values())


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
