"""The MCAP writer of one session (DESIGN §4): schemas embedded, metadata first, chunks flushed every second.

`SessionLog.close` (called in the frame loop's `finally`) always writes the `session_end` record and the
summary, so a file is complete unless the process is killed outright; a killed recorder's file keeps every
frame up to the last flush.

The per-frame path is the recording's hot loop: a frame's five message records (payloads and MCAP heads) are
gathered from one byte template (`frame_records`, over `pb_encode`'s payload templates) and go straight into the
writer's open chunk with one write (`_ChunkAppender`), which does what `mcap.writer.Writer.add_message` does for
each message without building a record object per message. Per frame the recording's thread only copies the
frame's numbers into a batch (`frame_records.FrameBatch`); each second of frames is encoded, appended to the
chunk, compressed and written on the chunk worker's thread (`chunk_worker`), in order.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable, Sequence
from itertools import chain
from pathlib import Path
from typing import IO, Any

import numpy as np
from collections import defaultdict

from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from sensorimotor.errors import RecordingError
from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.log.metadata import SessionEnd
from sensorimotor.recorder.log.chunk_worker import ChunkWorker, use_thread
from sensorimotor.recorder.log.frame_records import FrameBatch, FrameRecords

_FRAME_TOPICS = (S.TOPIC_TF, S.TOPIC_JOINT_STATES, S.TOPIC_JOINT_COMMAND, S.TOPIC_MARKERS, S.TOPIC_MARKER_POSES)

_MESSAGE_HEAD = 31  # bytes before a message record's payload: opcode, length, channel, sequence, two times


def ros2_string_cdr(text: str) -> bytes:
    """A ROS 2 `std_msgs/msg/String` in CDR (little-endian encapsulation, length including the NUL)."""
    data = text.encode()
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(data) + 1) + data + b"\x00"


def _pause() -> None:
    time.sleep(0)  # releases the GIL: a thread waiting for it takes it now


def _set_stamp(stamp: Any, t_ns: int) -> None:
    stamp.seconds, stamp.nanos = divmod(t_ns, 1_000_000_000)


class _FastIndex(MessageIndex):
    """A chunk's message index of one channel that writes itself with one `struct.pack` (the bytes of
    `MessageIndex.write`: opcode, record length, channel id, records length, (time, offset) pairs)."""

    def write(self, stream: Any) -> None:
        n = len(self.records)
        stream.write(struct.pack(f"<BQHI{2 * n}Q", Opcode.MESSAGE_INDEX, 6 + 16 * n, self.channel_id, 16 * n,
                                 *chain.from_iterable(self.records)))


class _ChunkAppender:
    """Appends message records to a `mcap.writer.Writer`'s open chunk exactly as its `add_message` does (message
    record, message index entry, chunk and file statistics, chunk finalised when full), without the record
    objects; a whole frame's records with one write when the chunk cannot fill up inside the frame.

    It reaches into the writer of mcap 1.6.0 (pinned); when those internals are not there it is `None`, and the
    public `add_message` is used. A test writes one file each way and compares them byte for byte.
    """

    def __init__(self, w: Writer):
        self._w = w
        self._cb = w._Writer__chunk_builder  # type: ignore[attr-defined]
        self._stats = w._Writer__statistics  # type: ignore[attr-defined]
        self._finalize = w._Writer__maybe_finalize_chunk  # type: ignore[attr-defined]
        self._chunk_size = w._Writer__chunk_size  # type: ignore[attr-defined]
        if self._cb is None or not isinstance(self._stats.channel_message_counts, defaultdict) \
                or not isinstance(self._chunk_size, int):
            raise AttributeError("unchunked writer")
        self._first: MessageIndex | None = None
        self._records: list[list[tuple[int, int]]] = []
        self.before_finalize = lambda: None  # called before the records that may fill the chunk (`ChunkWorker.wait`)

    @classmethod
    def attach(cls, w: Writer) -> _ChunkAppender | None:
        try:
            return cls(w)
        except AttributeError:
            return None

    def _index(self, channel: int) -> MessageIndex:
        indices = self._cb.message_indices
        index = indices.get(channel)
        if not index:
            index = indices[channel] = _FastIndex(channel_id=channel, records=[])
        return index

    def add(self, t: int, items: Sequence[tuple[int, bytes | memoryview]]) -> None:
        """Whole message records (channel id, record bytes), all at log time = publish time `t` (ns), one by one."""
        self.before_finalize()
        self._cb = self._w._Writer__chunk_builder  # type: ignore[attr-defined]
        stats, counts = self._stats, self._stats.channel_message_counts
        for channel, record in items:
            if stats.message_count == 0:
                stats.message_start_time = t
            else:
                stats.message_start_time = min(t, stats.message_start_time)
            stats.message_end_time = max(t, stats.message_end_time)
            counts[channel] += 1
            stats.message_count += 1
            cb = self._cb  # the finaliser may have started a new chunk
            if cb.num_messages == 0:
                cb.message_start_time = t
            else:
                cb.message_start_time = min(cb.message_start_time, t)
            cb.message_end_time = max(cb.message_end_time, t)
            buf = cb.record_writer._buffer
            self._index(channel).records.append((t, buf.tell()))
            cb.num_messages += 1
            buf.write(record)
            self._finalize()
            self._cb = self._w._Writer__chunk_builder  # type: ignore[attr-defined]

    def add_frame(self, t: int, data: Any, offsets: Sequence[int], channels: Sequence[int]) -> None:
        """A frame's records: `data` (bytes-like) holds record k at offsets[k]:offsets[k + 1], on channels[k]."""
        cb = self._cb
        buf = cb.record_writer._buffer
        start = buf.tell()
        if start + offsets[-1] > self._chunk_size:  # the finaliser would run inside the frame: one by one
            view = memoryview(data)
            self.add(t, [(ch, view[a:b]) for ch, a, b in zip(channels, offsets, offsets[1:])])
            return
        first = cb.message_indices.get(channels[0])
        if first is None or first is not self._first:  # a new chunk (or one begun record by record)
            self._records = [self._index(ch).records for ch in channels]
            self._first = cb.message_indices[channels[0]]
        stats, counts = self._stats, self._stats.channel_message_counts
        stats.message_start_time = t if stats.message_count == 0 else min(t, stats.message_start_time)
        stats.message_end_time = max(t, stats.message_end_time)
        for channel, records, offset in zip(channels, self._records, offsets):
            counts[channel] += 1
            records.append((t, start + offset))
        stats.message_count += len(channels)
        cb.message_start_time = t if cb.num_messages == 0 else min(cb.message_start_time, t)
        cb.message_end_time = max(cb.message_end_time, t)
        cb.num_messages += len(channels)
        buf.write(data)

    def add_frames(self, data: Any, frames: Sequence[tuple[int, int, Sequence[int]]],
                   channels: Sequence[int]) -> None:
        """Several frames' records (`FrameBatch.drain`): `data` holds frame k's records from frames[k][1], at
        offsets frames[k][2] from there, at time frames[k][0]; what `add_frame` of each in turn does."""
        if not frames:
            return
        cb = self._cb
        buf = cb.record_writer._buffer
        start = buf.tell()
        if start + len(data) > self._chunk_size:  # the chunk fills up inside: frame by frame
            view = memoryview(data)
            for t, at, offsets in frames:
                self.add_frame(t, view[at:at + offsets[-1]], offsets, channels)
            return
        first = cb.message_indices.get(channels[0])
        if first is None or first is not self._first:
            self._records = [self._index(ch).records for ch in channels]
            self._first = cb.message_indices[channels[0]]
        stats, counts = self._stats, self._stats.channel_message_counts
        # What `add_frame` of each frame in turn leaves: the earliest and latest times, the counts, and per
        # channel its (time, offset) index entries in frame order.
        times = [t for t, _, _ in frames]
        first_t, last_t = min(times), max(times)
        stats.message_start_time = first_t if stats.message_count == 0 else min(first_t, stats.message_start_time)
        stats.message_end_time = max(last_t, stats.message_end_time)
        stats.message_count += len(channels) * len(frames)
        cb.message_start_time = first_t if cb.num_messages == 0 else min(cb.message_start_time, first_t)
        cb.message_end_time = max(cb.message_end_time, last_t)
        cb.num_messages += len(channels) * len(frames)
        for k, records in enumerate(self._records):
            records.extend([(t, start + at + offsets[k]) for t, at, offsets in frames])
        for channel in channels:
            counts[channel] += len(frames)
        buf.write(data)


class SessionLog:
    """Writes one session file.

    Args:
        path: output file (created; the caller has checked overwrite rules).
        metadata: the `session` record (str -> str).
        mjcf: the world's MJCF text (attached as `model.xml`).
        urdf: the robot description for `/robot_description`.
        frames: (parent, child) frame ids of every `/tf` transform, in a fixed order.
        joints: joint names of `/robot/joint_states` and `/robot/joint_command`.
        markers: marker ids of `/vision/markers`, in a fixed order.
        flush_every: frames between chunk flushes (the frame rate: once per simulated second).
        images: register `/camera/image` and `/camera/calibration` (camera images are on).
        poses: (n, pose_state_size) pose states -> the `/tf` translations (n, frames, 3) and quaternions
            (n, frames, 4) (`World.local_poses_many`), for `write_frame(pose_state=...)`: the poses of a second
            of frames are computed together when it is flushed.
        fast: append the per-frame messages to the open chunk directly, and compress and write the chunks on a
            worker thread (`chunk_worker`) (False: through `add_message` and `Writer.flush`; the file is the
            same byte for byte).
        thread: encode, compress and write each second of frames on the chunk worker's thread (False: the same
            work inline, on the recording's thread; None: `chunk_worker.use_thread`, a thread only when a core
            is free for it). The file is the same byte for byte.
    """

    def __init__(self, path: Path, *, metadata: dict[str, str], mjcf: str, urdf: str,
                 frames: Sequence[tuple[str, str]], joints: Sequence[str], markers: Sequence[str],
                 flush_every: int, chunk_size: int = 4 << 20, fast: bool = True, images: bool = False,
                 poses: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
                 pose_state_size: int = 0, thread: bool | None = None):
        self.path = Path(path)
        self.flush_every = max(1, int(flush_every))
        self.frames_written = 0
        self._stream: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        w = self._w = Writer(self._stream, chunk_size=chunk_size, compression=CompressionType.ZSTD,
                             enable_crcs=True)
        w.start(profile="", library=f"sensorimotor/{metadata.get('package_version', '?')}")
        pb = {cls: self._schema(cls) for cls in (FrameTransforms, JointStates, PosesInFrame, Log,
                                                  S.MarkerObservations, S.SegmentEvent)}
        ros = w.register_schema(name=S.SCHEMA_ROS_STRING, encoding=SchemaEncoding.ROS2,
                                data=S.ROS_STRING_MSGDEF.encode())
        ch = {}
        for topic, schema in ((S.TOPIC_ROBOT_DESCRIPTION, ros), (S.TOPIC_TF, pb[FrameTransforms]),
                              (S.TOPIC_JOINT_STATES, pb[JointStates]), (S.TOPIC_JOINT_COMMAND, pb[JointStates]),
                              (S.TOPIC_MARKERS, pb[S.MarkerObservations]),
                              (S.TOPIC_MARKER_POSES, pb[PosesInFrame]), (S.TOPIC_EVENTS, pb[S.SegmentEvent]),
                              (S.TOPIC_LOG, pb[Log])):
            encoding = MessageEncoding.CDR if schema == ros else MessageEncoding.Protobuf
            ch[topic] = w.register_channel(topic=topic, message_encoding=encoding, schema_id=schema)
        if images:
            for topic, cls in ((S.TOPIC_CAMERA_IMAGE, CompressedImage),
                               (S.TOPIC_CAMERA_CALIBRATION, CameraCalibration)):
                ch[topic] = w.register_channel(topic=topic, message_encoding=MessageEncoding.Protobuf,
                                               schema_id=self._schema(cls))
        self._ch = ch
        self._seq = {topic: 0 for topic in ch}
        self._chunk_size = chunk_size
        self._worker: ChunkWorker | None = None  # attached once the session's header records are written
        self._batch: FrameBatch | None = None
        w.add_metadata(S.METADATA_SESSION, metadata)
        w.add_attachment(create_time=0, log_time=0, name=S.ATTACHMENT_MJCF, media_type=S.MJCF_MEDIA_TYPE,
                         data=mjcf.encode())
        self._add(S.TOPIC_ROBOT_DESCRIPTION, 0, ros2_string_cdr(urdf))
        self._marker_ids = tuple(markers)
        self._frame_channels = [ch[t] for t in _FRAME_TOPICS]
        self._records = FrameRecords(frames, joints, markers, S.FRAME_TORSO, self._frame_channels)
        self._closed = False
        w.flush()
        self._append = _ChunkAppender.attach(w) if fast else None
        # The fast path holds a second of frames and encodes them together when it flushes (`FrameBatch`).
        self._poses = poses
        self._batch = FrameBatch(self._records, self.flush_every, poses, pose_state_size) \
            if self._append is not None else None
        if thread is None:
            thread = use_thread()
        self._worker = ChunkWorker.attach(w, self._stream, str(self.path), thread) if fast else None
        # With a worker, the frames go into the chunk on the worker's thread, after every chunk queued before
        # them: nothing is pending when one of them fills the chunk.

    def _schema(self, cls: Any) -> int:
        return self._w.register_schema(name=cls.DESCRIPTOR.full_name, encoding=SchemaEncoding.Protobuf,
                                       data=build_file_descriptor_set(cls).SerializeToString())

    def _add(self, topic: str, t_ns: int, data: bytes) -> None:
        self._drain()  # the frames held go first: the file's records stay in the order they were logged
        if self._worker is not None:
            self._worker.wait()  # the writer is the worker's while it has jobs
        seq = self._seq[topic]
        self._seq[topic] = seq + 1
        self._w.add_message(channel_id=self._ch[topic], log_time=t_ns, publish_time=t_ns, sequence=seq, data=data)

    def write_frame(self, frame: int, t_ns: int, *, trans: np.ndarray | None = None, quat: np.ndarray | None = None,
                    q: np.ndarray, qd: np.ndarray, effort: np.ndarray, command: np.ndarray | None,
                    detected: np.ndarray, in_image: np.ndarray, uv: np.ndarray, xyz: np.ndarray,
                    xyz_true: np.ndarray, pose_state: np.ndarray | None = None) -> None:
        """Write one frame on the five per-frame topics.

        Args:
            trans, quat: (n_frames, 3) m and (n_frames, 4) wxyz, every body in its parent's frame; or
            pose_state: what the `poses` given to the log compute them from (`World.local_pose_state`).
            q, qd, effort: (n_joints,) measured position (rad), velocity (rad/s), effort (N·m).
            command: (n_joints,) targets in force (rad), or None when no joint is commanded.
            detected, in_image: (n_markers,) bool; uv (n_markers, 2) px; xyz, xyz_true (n_markers, 3) m.
        """
        # Each per-frame topic has had one message per frame: its sequence number is the frame count.
        seq = self.frames_written
        if self._batch is not None:
            if self._batch.full:
                self._drain()
            self._batch.add(seq, t_ns, frame, trans, quat, q, qd, effort, command, detected, in_image, uv, xyz,
                            xyz_true, pose_state)
            self.frames_written += 1
            if self.frames_written % self.flush_every == 0:
                self.flush()
            return
        if pose_state is not None:
            many_trans, many_quat = self._poses(pose_state[None])  # type: ignore[misc]
            trans, quat = many_trans[0], many_quat[0]
        data, offsets = self._records.encode(seq, t_ns, frame, trans, quat, q, qd, effort, command, detected,
                                             in_image, uv, xyz, xyz_true)
        if self._append is not None:
            self._append.add_frame(t_ns, data, offsets, self._frame_channels)
        else:
            for channel, a, b in zip(self._frame_channels, offsets, offsets[1:]):
                self._w.add_message(channel_id=channel, log_time=t_ns, publish_time=t_ns, sequence=seq,
                                    data=data[a + _MESSAGE_HEAD:b].tobytes())
        self.frames_written += 1
        if self.frames_written % self.flush_every == 0:
            self.flush()

    def _drain(self, then_flush: bool = False) -> None:
        """Encode the frames held and append them to the open chunk: on the worker's thread when there is one
        (queued after the chunks before them, the batch goes on with other buffers meanwhile); with `then_flush`,
        the chunk's flush follows in the same job."""
        batch = self._batch
        if self._worker is None or batch is None or not len(batch):
            if batch is not None and len(batch):
                data, frames = batch.drain()
                self._append.add_frames(data, frames, self._frame_channels)  # type: ignore[union-attr]
            if then_flush:
                if self._worker is not None:
                    self._worker.submit()
                else:
                    self._w.flush()
            return
        held = batch.take()
        worker = self._worker
        # On a thread of its own, the worker gives the GIL up between the steps of its job (`time.sleep(0)`):
        # the recording's thread, back from the physics, would otherwise wait for it up to the switch interval
        # (5 ms) while the worker runs a second of frames' Python.
        pause = _pause if worker.threaded else None

        def append() -> None:  # on the worker
            data, frames = batch.encode(held, pause)
            batch.recycle(held)
            if pause is not None:
                pause()
            self._append.add_frames(data, frames, self._frame_channels)  # type: ignore[union-attr]
            if then_flush:
                if pause is not None:
                    pause()
                worker.flush_now()

        worker.run(append)

    def flush(self) -> None:
        """Close the open chunk and flush it to the file (on the worker thread: `wait` for it to be there)."""
        self._drain(then_flush=True)

    def wait(self) -> None:
        """Return when every flushed chunk is in the file."""
        if self._worker is not None:
            self._worker.wait()

    def event(self, t_ns: int, frame: int, event: str, action: str, target: str = "", episode: int = 0) -> None:
        """A segment start or end on `/session/events`."""
        msg = S.SegmentEvent(frame=frame, event=event, action=action, target=target, episode=episode)
        _set_stamp(msg.timestamp, t_ns)
        self._add(S.TOPIC_EVENTS, t_ns, msg.SerializeToString())

    def image(self, t_ns: int, frame_id: str, jpeg: bytes, calibration: dict) -> None:
        """A camera image (JPEG bytes) on `/camera/image` and its pinhole model on `/camera/calibration`
        (`calibration`: the `foxglove.CameraCalibration` fields, `camera.calibration`), both at `t_ns`."""
        cal = CameraCalibration(frame_id=frame_id, **calibration)
        _set_stamp(cal.timestamp, t_ns)
        self._add(S.TOPIC_CAMERA_CALIBRATION, t_ns, cal.SerializeToString())
        img = CompressedImage(frame_id=frame_id, data=jpeg, format="jpeg")
        _set_stamp(img.timestamp, t_ns)
        self._add(S.TOPIC_CAMERA_IMAGE, t_ns, img.SerializeToString())

    def add_json_topic(self, topic: str, schema_name: str, json_schema: str) -> None:
        """Register a JSON-encoded topic of a behaviour's own (e.g. `/attention/saliency`); write with `json`."""
        if topic in self._ch:
            raise ValueError(f"topic {topic} is registered already")
        self._drain()
        self.wait()  # registering writes into the open chunk
        schema = self._w.register_schema(name=schema_name, encoding=SchemaEncoding.JSONSchema,
                                         data=json_schema.encode())
        self._ch[topic] = self._w.register_channel(topic=topic, message_encoding=MessageEncoding.JSON,
                                                   schema_id=schema)
        self._seq[topic] = 0

    def json(self, t_ns: int, topic: str, message: dict) -> None:
        """One message (a JSON object) on a topic registered with `add_json_topic`."""
        import json

        self._add(topic, t_ns, json.dumps(message, separators=(",", ":")).encode())

    def log(self, t_ns: int, message: str, level: int = Log.INFO) -> None:
        """A line on `/log`."""
        msg = Log(level=level, message=message, name="sensorimotor")
        _set_stamp(msg.timestamp, t_ns)
        self._add(S.TOPIC_LOG, t_ns, msg.SerializeToString())

    def close(self, session_end: SessionEnd) -> None:
        """Write `session_end` and the summary, and close the file. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self._drain()
            if self._worker is not None:
                self._worker.close()  # every chunk in the file before the metadata and the summary
            self._w.add_metadata(S.METADATA_SESSION_END, session_end.encode())
            self._w.finish()
        except OSError as exc:
            raise RecordingError(f"cannot finish {str(self.path)!r}: {exc.strerror or exc}") from exc
        finally:
            self._stream.close()

