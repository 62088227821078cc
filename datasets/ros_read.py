"""Read a foreign log (a rosbag2 folder with `metadata.yaml` and split MCAP files, or one MCAP file) through a
mapping into numeric sample streams: joint positions per joint, transforms per tf edge.

Every file goes through the project's one bounded MCAP reader (`recorder.log.log_reader.SessionReader`, `foreign=True`):
record, chunk, message and message-definition sizes are bounded as for our own logs (DESIGN §11). Messages are
decoded from the bag's embedded definitions (`recorder.log.foreign_decode`). What is kept per message is numbers only
(8 bytes per joint or transform component), never the decoded objects.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.datasets.cdr_bulk import CdrRow, JointStateBatch, TFBatch, cdr_bulk_decoder
from sensorimotor.datasets.ros_columns import Column
from sensorimotor.datasets.ros_mapping import Mapping
from sensorimotor.errors import InputFileError
from sensorimotor.recorder.log.bulk_walk import BulkRun
from sensorimotor.recorder.log.mcap_records import LogMessage

MAX_METADATA_BYTES = 1 << 20
_FILE_LINE = re.compile(r"^\s*-\s*['\"]?(.*?)['\"]?\s*$")
_PLAIN_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]{0,200}\.mcap$")


def bag_files(path: Path) -> list[Path]:
    """The MCAP files of a bag: a file as given; a rosbag2 folder's split files in `metadata.yaml` order.

    `metadata.yaml`'s `relative_file_paths` are taken only as plain file names inside the folder (no folder
    part, no link): a file never supplies a path component unchecked (DESIGN §11).
    """
    path = Path(path)
    if path.is_file():
        return [path]
    meta = path / "metadata.yaml"
    if not meta.is_file():
        raise InputFileError(f"{path}: not a rosbag2 folder (no metadata.yaml) nor an MCAP file")
    if meta.stat().st_size > MAX_METADATA_BYTES:
        raise InputFileError(f"{meta}: {meta.stat().st_size:,} bytes, over the limit of {MAX_METADATA_BYTES:,}")
    names: list[str] = []
    inside = False
    for line in meta.read_text("utf-8", errors="replace").splitlines():
        if line.strip().startswith("relative_file_paths:"):
            inside = True
            continue
        if inside:
            m = _FILE_LINE.match(line)
            if m:
                names.append(m.group(1))
            elif line.strip():
                inside = False
    if not names:
        names = sorted(p.name for p in path.glob("*.mcap"))
    files = []
    for name in names:
        f = path / name
        if not _PLAIN_NAME.match(name) or f.is_symlink() or not f.is_file():
            raise InputFileError(f"{meta}: split file {name!r} is not a plain file of the folder")
        files.append(f)
    if not files:
        raise InputFileError(f"{path}: the rosbag2 folder holds no .mcap file")
    return files


@dataclass
class TopicStats:
    """Per topic: messages, rate (Hz, median), jitter (s, std of intervals), gaps (intervals > the gap bound)."""

    topic: str
    schema: str
    messages: int = 0
    rate: float = 0.0
    jitter: float = 0.0
    gaps: int = 0


@dataclass
class Samples:
    """What a bag holds for the mapping. Times are int64 ns (the mapping's time source); numbers are kept in
    compact `Column`s (8 bytes each), never as per-message objects."""

    joints: tuple[str, ...] = ()
    js_t: Column = field(default_factory=lambda: Column(np.int64))
    js_q: Column = field(default_factory=Column)
    #: (parent, child) -> times, (m, 7) xyz + quat xyzw; static edges hold one sample at t = -1
    tf: dict[tuple[str, str], tuple[Column, Column]] = field(default_factory=dict)
    static: set[tuple[str, str]] = field(default_factory=set)
    description: str | None = None
    #: joint commands (targets in force from each message on), in `joints` order; NaN for a joint not commanded
    cmd_t: Column = field(default_factory=lambda: Column(np.int64))
    cmd_q: Column = field(default_factory=Column)
    #: the effector's pose topic (PoseStamped): times and positions (its frame is the message's)
    pose_t: Column = field(default_factory=lambda: Column(np.int64))
    pose_v: Column = field(default_factory=Column)
    pose_frames: set[str] = field(default_factory=set)  # the poses' header frame_ids (checked against the base)
    #: segment labels of the mapping's string topic: (time, text) per message
    labels: list[tuple[int, str]] = field(default_factory=list)
    topics: dict[str, str] = field(default_factory=dict)
    stats: dict[str, TopicStats] = field(default_factory=dict)
    times: dict[str, Column] = field(default_factory=dict)
    damage: str | None = None

    def time(self, topic: str, t: int) -> None:
        """Count a message of `topic` at `t` ns (for its rate, jitter and gaps)."""
        self.times_of(topic).append(int(t))

    def times_of(self, topic: str) -> Column:
        """The message times column of `topic` (made empty at its first message)."""
        col = self.times.get(topic)
        if col is None:
            col = self.times[topic] = Column(np.int64)
        return col


def _stamp(msg: Any) -> int | None:
    """ns of a message's header stamp / foxglove timestamp, or None."""
    if isinstance(msg, CdrRow) and isinstance(msg.batch, JointStateBatch):  # bulk-decoded JointState
        return int(msg.batch.stamp[msg.index])
    h = getattr(msg, "header", None)
    st = getattr(h, "stamp", None) if h is not None else getattr(msg, "timestamp", None)
    if st is None:
        return None
    sec = getattr(st, "sec", None)
    if sec is None:
        sec = getattr(st, "seconds", 0)
        nsec = getattr(st, "nanos", 0)
    else:
        nsec = getattr(st, "nanosec", getattr(st, "nanos", 0))
    return int(sec) * 1_000_000_000 + int(nsec)


def _joint_arrays(msg: Any) -> tuple[list[str], list[float]]:
    """(names, positions) of a JointState (ROS 2), foxglove.JointStates or a JSON object of either shape."""
    if isinstance(msg, CdrRow) and isinstance(msg.batch, JointStateBatch):  # bulk-decoded: the batch's names
        return msg.batch.names, msg.batch.position[msg.index]  # type: ignore[return-value]
    if isinstance(msg, dict):
        if "joints" in msg:
            return [str(j.get("name")) for j in msg["joints"]], [float(j.get("position")) for j in msg["joints"]]
        return [str(n) for n in msg.get("name", [])], [float(p) for p in msg.get("position", [])]
    if hasattr(msg, "joints"):
        return [j.name for j in msg.joints], [j.position for j in msg.joints]
    return list(msg.name), list(msg.position)


def _command(msg: Any, joints: tuple[str, ...]) -> np.ndarray:
    """Targets of a JointState / foxglove.JointStates / JointTrajectory (its first point) / Float64MultiArray
    (values in `joints` order) as a vector in `joints` order (NaN where a joint is not named)."""
    out = np.full(len(joints), np.nan)
    if hasattr(msg, "joint_names"):  # trajectory_msgs/msg/JointTrajectory
        names, pos = list(msg.joint_names), list(msg.points[0].positions) if msg.points else []
    elif hasattr(msg, "data") and not isinstance(msg, dict):  # std_msgs/msg/Float64MultiArray
        names, pos = list(joints[:len(msg.data)]), list(msg.data)[:len(joints)]
    else:
        names, pos = _joint_arrays(msg)
    for n, v in zip(names, pos):
        if n in joints:
            out[joints.index(n)] = float(v)
    return out


def _transforms(msg: Any) -> list[tuple[str, str, int | None, list[float]]]:
    """(parent, child, stamp ns, [x y z qx qy qz qw]) of a TFMessage or foxglove.FrameTransforms."""
    if isinstance(msg, CdrRow) and isinstance(msg.batch, TFBatch):  # bulk-decoded: an array per transform
        b, i = msg.batch, msg.index
        return [(p, c, int(b.stamp[i, k]), b.values[i, k]) for k, (p, c) in enumerate(b.edges)]  # type: ignore
    out = []
    for tr in msg.transforms:
        if hasattr(tr, "transform"):  # geometry_msgs/TransformStamped
            t, r = tr.transform.translation, tr.transform.rotation
            out.append((tr.header.frame_id, tr.child_frame_id, _stamp(tr), [t.x, t.y, t.z, r.x, r.y, r.z, r.w]))
        else:  # foxglove.FrameTransform
            t, r = tr.translation, tr.rotation
            out.append((tr.parent_frame_id, tr.child_frame_id, _stamp(tr), [t.x, t.y, t.z, r.x, r.y, r.z, r.w]))
    return out


MAX_TF_EDGES = 10_000
MAX_LABELS = 100_000


def read_description(path: Path, mapping: Mapping, *, recover: bool = False) -> str | None:
    """The first `mapping.description_topic` message's text (the URDF), reading only that topic, or None."""
    from sensorimotor.recorder.log.log_reader import SessionReader

    for f in bag_files(path):
        reader = SessionReader(f, decode=[mapping.description_topic], recover=recover, foreign=True)
        for m in reader.messages():
            return m.msg.get("data") if isinstance(m.msg, dict) else m.msg.data
    return None


def _runs_or_rows(messages: Iterator[LogMessage], mapping: Mapping) -> Iterator[LogMessage]:
    """The reader's messages with a `BulkRun` kept whole where `read_bag` takes it at once (joint states; tf
    edges of a non-static topic) and split into its `CdrRow`s elsewhere."""
    for m in messages:
        run = m.msg
        if not isinstance(run, BulkRun):
            yield m
        elif (m.topic == mapping.joint_states and isinstance(run.batch, JointStateBatch)) or \
                (m.topic in mapping.transforms and not m.topic.endswith("_static") and isinstance(run.batch, TFBatch)):
            yield m
        else:
            for t, i in zip(run.log_times.tolist(), run.index.tolist()):
                yield LogMessage(m.topic, t, CdrRow(run.batch, i))


def _joint_index(f: Path, mapping: Mapping, joints: tuple[str, ...], names: list[str]) -> list[int]:
    """Where each mapped joint sits in a message's `names`; one line naming the missing ones."""
    missing = [j for j in joints if j not in names]
    if missing:
        raise InputFileError(f"{f}: {mapping.joint_states} lacks joint(s) {', '.join(missing)}; "
                             f"it has {', '.join(names[:20]) or 'none'}")
    return [names.index(j) for j in joints]


def _joint_run(out: Samples, f: Path, mapping: Mapping, joints: tuple[str, ...], m: LogMessage, header: bool,
               index: list[int] | None, last_names: list[str] | None) -> tuple[list[int] | None, list[str] | None]:
    """`read_bag`'s joint-state step for a run of bulk rows (one name set: the template's)."""
    b, rows = m.msg.batch, m.msg.index
    names = b.names
    if names != last_names:
        index, last_names = _joint_index(f, mapping, joints, names), names
    t = b.stamp[rows] if header else m.msg.log_times
    out.js_t.extend(t)
    out.js_q.extend(b.position[rows][:, index])
    out.times_of(m.topic).extend(t)
    return index, last_names


def _tf_run(out: Samples, f: Path, m: LogMessage, header: bool) -> None:
    """`read_bag`'s step for a run of bulk TFMessage rows of a non-static topic (one edge list: the template's)."""
    b, rows = m.msg.batch, m.msg.index
    for k, (parent, child) in enumerate(b.edges):
        key = (parent.lstrip("/"), child.lstrip("/"))
        if key not in out.tf and len(out.tf) >= MAX_TF_EDGES:
            raise InputFileError(f"{f}: more than {MAX_TF_EDGES:,} distinct tf edges (refused)")
        ts, vs = out.tf.setdefault(key, (Column(np.int64), Column(np.float64, 7)))
        ts.extend(b.stamp[rows, k] if header else m.msg.log_times)
        vs.extend(b.values[rows, k])
    out.times_of(m.topic).extend(m.msg.log_times)


def read_bag(path: Path, mapping: Mapping, *, joints: tuple[str, ...], recover: bool = False,
             fast: bool = True) -> Samples:
    """The mapped streams of the bag at `path` (a file or rosbag2 folder).

    Args:
        joints: the joints to keep, in this order (from the URDF / mapping).
        recover: keep what precedes damage in a truncated or damaged file (reason in `Samples.damage`).
        fast: decode JointState and TFMessage in bulk where their layout holds (`cdr_bulk`); False: every
            message with the embedded definition's decoder (the same samples, slower).

    Raises:
        InputFileError: damage (unless `recover`), an undecodable mapped type, the mapped joint topic absent
            (naming the topics the bag has), a joint absent from its messages.
    """
    from sensorimotor.recorder.log.log_reader import SessionReader

    out = Samples(joints=joints)
    wanted = set(mapping.topics)
    header = mapping.time_source == "header"
    index: list[int] | None = None
    last_names: list[str] | None = None
    for f in bag_files(path):
        reader = SessionReader(f, decode=wanted, recover=recover, foreign=True,
                               bulk=cdr_bulk_decoder if fast else None)
        reader.bulk_runs = fast
        for m in _runs_or_rows(reader.messages(), mapping):
            t = m.log_time
            if isinstance(m.msg, BulkRun):  # many bulk-decoded messages of one topic at once (the same samples)
                if m.topic == mapping.joint_states:
                    index, last_names = _joint_run(out, f, mapping, joints, m, header, index, last_names)
                else:
                    _tf_run(out, f, m, header)
                continue
            if m.topic == mapping.joint_states:
                names, pos = _joint_arrays(m.msg)
                if header:
                    t = _stamp(m.msg) if not isinstance(m.msg, dict) else t
                if names != last_names:
                    index, last_names = _joint_index(f, mapping, joints, names), names
                if len(pos) != len(names):
                    raise InputFileError(f"{f}: {mapping.joint_states} at {m.log_time} ns has {len(names)} names "
                                         f"but {len(pos)} positions")
                out.js_t.append(int(t))
                out.js_q.append(np.asarray(pos, np.float64)[index])
                out.time(m.topic, t)
            elif m.topic in mapping.transforms:
                static = m.topic.endswith("_static")
                for parent, child, stamp, v in _transforms(m.msg):
                    key = (parent.lstrip("/"), child.lstrip("/"))
                    if key not in out.tf and len(out.tf) >= MAX_TF_EDGES:
                        raise InputFileError(f"{f}: more than {MAX_TF_EDGES:,} distinct tf edges (refused)")
                    ts, vs = out.tf.setdefault(key, (Column(np.int64), Column(np.float64, 7)))
                    if static:
                        out.static.add(key)
                        ts.clear(), vs.clear()
                        ts.append(-1), vs.append(v)
                        continue
                    tt = stamp if header and stamp is not None else m.log_time
                    ts.append(int(tt))
                    vs.append(v)
                out.time(m.topic, m.log_time)
            elif m.topic == mapping.joint_commands:
                stamp = _stamp(m.msg) if header and not isinstance(m.msg, dict) else None
                out.cmd_t.append(int(stamp if stamp else m.log_time))
                out.cmd_q.append(_command(m.msg, joints))
                out.time(m.topic, m.log_time)
            elif m.topic == mapping.effector_pose_topic:  # geometry_msgs/msg/PoseStamped: the hand's pose
                pose = m.msg["pose"] if isinstance(m.msg, dict) else m.msg.pose
                p, o = (pose["position"], pose["orientation"]) if isinstance(pose, dict) else \
                    (pose.position, pose.orientation)
                get = (lambda d, k: d[k]) if isinstance(p, dict) else getattr
                stamp = _stamp(m.msg) if header and not isinstance(m.msg, dict) else None
                out.pose_t.append(int(stamp if stamp is not None else m.log_time))
                out.pose_v.append(np.array([float(get(p, "x")), float(get(p, "y")), float(get(p, "z"))]))
                h = m.msg.get("header") if isinstance(m.msg, dict) else getattr(m.msg, "header", None)
                fid = (h.get("frame_id") if isinstance(h, dict) else getattr(h, "frame_id", None)) if h else None
                if fid is not None and len(out.pose_frames) < 16:
                    out.pose_frames.add(str(fid).lstrip("/"))
                out.time(m.topic, m.log_time)
            elif m.topic == mapping.segments_topic:  # std_msgs/msg/String: a label in force from here on
                if len(out.labels) >= MAX_LABELS:
                    raise InputFileError(f"{f}: more than {MAX_LABELS:,} messages on {m.topic} (segment labels)")
                text = m.msg.get("data") if isinstance(m.msg, dict) else getattr(m.msg, "data", None)
                out.labels.append((int(m.log_time), str(text if text is not None else "")[:256]))
                out.time(m.topic, m.log_time)
            elif m.topic == mapping.description_topic and out.description is None:
                msg = m.msg
                out.description = msg.get("data") if isinstance(msg, dict) else msg.data
        for topic, schema in reader.topics.items():
            out.topics[topic] = schema
        undecodable = [t for t in wanted if t in reader.topics and
                       not any(reader._topic[c] == t for c in reader._decoders)]
        if undecodable:
            t = undecodable[0]
            raise InputFileError(f"{f}: cannot decode {t} of type {reader.topics[t]!r} "
                                 f"(encoding {reader.encodings.get(t)!r})")
        if reader.damage:
            out.damage = reader.damage
            break
    if mapping.joint_states not in out.topics:
        raise InputFileError(f"{path}: has no topic {mapping.joint_states} (the mapping's joint states); its topics: "
                             f"{', '.join(f'{t} ({s})' for t, s in sorted(out.topics.items())) or 'none'}")
    return out


def topic_stats(samples: Samples, gap_s: float) -> dict[str, TopicStats]:
    """Rate (median), jitter (std of the intervals) and gaps (intervals over `gap_s`) of each read topic."""
    out = {}
    for topic, ts in samples.times.items():
        s = TopicStats(topic, samples.topics.get(topic, ""), len(ts))
        if len(ts) > 1:
            from sensorimotor.datasets.ros_resample import interval_stats

            t = ts.array() if ts.ordered else np.sort(ts.array())
            median, std, s.gaps = interval_stats(t, gap_s * 1e9)
            if median:
                s.rate, s.jitter = 1e9 / median, std / 1e9
        out[topic] = s
    return out
