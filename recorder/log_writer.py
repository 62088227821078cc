"""The MCAP writer of one session (DESIGN §4): schemas embedded, metadata first, chunks flushed every second.

`SessionLog` is a context manager: leaving it (normally or by an exception) always writes the
`session_end` record and the summary, so a file is complete unless the process is killed outright; a
killed recorder's file keeps every frame up to the last flush.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from sensorimotor.errors import RecordingError
from sensorimotor.recorder import schemas as S
from sensorimotor.recorder.metadata import SessionEnd


def ros2_string_cdr(text: str) -> bytes:
    """A ROS 2 `std_msgs/msg/String` in CDR (little-endian encapsulation, length including the NUL)."""
    data = text.encode()
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(data) + 1) + data + b"\x00"


def _set_stamp(stamp: Any, t_ns: int) -> None:
    stamp.seconds, stamp.nanos = divmod(t_ns, 1_000_000_000)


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
    """

    def __init__(self, path: Path, *, metadata: dict[str, str], mjcf: str, urdf: str,
                 frames: Sequence[tuple[str, str]], joints: Sequence[str], markers: Sequence[str],
                 flush_every: int, chunk_size: int = 4 << 20):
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
        self._ch = ch
        self._seq = {topic: 0 for topic in ch}
        w.add_metadata(S.METADATA_SESSION, metadata)
        w.add_attachment(create_time=0, log_time=0, name=S.ATTACHMENT_MJCF, media_type=S.MJCF_MEDIA_TYPE,
                         data=mjcf.encode())
        self._add(S.TOPIC_ROBOT_DESCRIPTION, 0, ros2_string_cdr(urdf))
        # Reused messages: updating fields in place is much cheaper than building new ones each frame.
        self._tf = FrameTransforms()
        for parent, child in frames:
            self._tf.transforms.add(parent_frame_id=parent, child_frame_id=child)
        self._js, self._cmd = JointStates(), JointStates()
        for name in joints:
            self._js.joints.add(name=name)
            self._cmd.joints.add(name=name)
        self._n_joints = len(joints)
        self._mk = S.MarkerObservations(frame_id=S.FRAME_TORSO)
        for mid in markers:
            self._mk.markers.add(id=mid)
        self._marker_ids = tuple(markers)
        self._closed = False
        w.flush()

    def _schema(self, cls: Any) -> int:
        return self._w.register_schema(name=cls.DESCRIPTOR.full_name, encoding=SchemaEncoding.Protobuf,
                                       data=build_file_descriptor_set(cls).SerializeToString())

    def _add(self, topic: str, t_ns: int, data: bytes) -> None:
        seq = self._seq[topic]
        self._seq[topic] = seq + 1
        self._w.add_message(channel_id=self._ch[topic], log_time=t_ns, publish_time=t_ns, sequence=seq, data=data)

    def write_frame(self, frame: int, t_ns: int, *, trans: np.ndarray, quat: np.ndarray, q: np.ndarray,
                    qd: np.ndarray, effort: np.ndarray, command: np.ndarray | None, detected: np.ndarray,
                    in_image: np.ndarray, uv: np.ndarray, xyz: np.ndarray, xyz_true: np.ndarray) -> None:
        """Write one frame on the five per-frame topics.

        Args:
            trans, quat: (n_frames, 3) m and (n_frames, 4) wxyz, every body in its parent's frame.
            q, qd, effort: (n_joints,) measured position (rad), velocity (rad/s), effort (N·m).
            command: (n_joints,) targets in force (rad), or None when no joint is commanded.
            detected, in_image: (n_markers,) bool; uv (n_markers, 2) px; xyz, xyz_true (n_markers, 3) m.
        """
        tf = self._tf
        tl, ql = trans.tolist(), quat.tolist()
        for tr, (x, y, z), (qw, qx, qy, qz) in zip(tf.transforms, tl, ql):
            _set_stamp(tr.timestamp, t_ns)
            v, r = tr.translation, tr.rotation
            v.x, v.y, v.z = x, y, z
            r.w, r.x, r.y, r.z = qw, qx, qy, qz
        self._add(S.TOPIC_TF, t_ns, tf.SerializeToString())

        js = self._js
        _set_stamp(js.timestamp, t_ns)
        for j, p, v, e in zip(js.joints, q.tolist(), qd.tolist(), effort.tolist()):
            j.position, j.velocity, j.effort = p, v, e
        self._add(S.TOPIC_JOINT_STATES, t_ns, js.SerializeToString())

        cmd = self._cmd
        _set_stamp(cmd.timestamp, t_ns)
        if command is None:
            del cmd.joints[:]
        else:
            if len(cmd.joints) != self._n_joints:
                for name in (j.name for j in js.joints):
                    cmd.joints.add(name=name)
            for j, p in zip(cmd.joints, command.tolist()):
                j.position = p
        self._add(S.TOPIC_JOINT_COMMAND, t_ns, cmd.SerializeToString())

        mk = self._mk
        _set_stamp(mk.timestamp, t_ns)
        mk.frame = frame
        poses = PosesInFrame(frame_id=S.FRAME_TORSO)
        _set_stamp(poses.timestamp, t_ns)
        for o, det, inside, (u, v), (x, y, z), (xt, yt, zt) in zip(
                mk.markers, detected.tolist(), in_image.tolist(), uv.tolist(), xyz.tolist(), xyz_true.tolist()):
            o.detected, o.in_image = det, inside
            o.u, o.v, o.x, o.y, o.z = u, v, x, y, z
            o.x_true, o.y_true, o.z_true = xt, yt, zt
            if det:
                pose = poses.poses.add()
                pose.position.x, pose.position.y, pose.position.z = x, y, z
                pose.orientation.w = 1.0
        self._add(S.TOPIC_MARKERS, t_ns, mk.SerializeToString())
        self._add(S.TOPIC_MARKER_POSES, t_ns, poses.SerializeToString())
        self.frames_written += 1
        if self.frames_written % self.flush_every == 0:
            self._w.flush()

    def flush(self) -> None:
        """Close the open chunk and flush it to the file."""
        self._w.flush()

    def event(self, t_ns: int, frame: int, event: str, action: str, target: str = "", episode: int = 0) -> None:
        """A segment start or end on `/session/events`."""
        msg = S.SegmentEvent(frame=frame, event=event, action=action, target=target, episode=episode)
        _set_stamp(msg.timestamp, t_ns)
        self._add(S.TOPIC_EVENTS, t_ns, msg.SerializeToString())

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
            self._w.add_metadata(S.METADATA_SESSION_END, session_end.encode())
            self._w.finish()
        except OSError as exc:
            raise RecordingError(f"cannot finish {str(self.path)!r}: {exc.strerror or exc}") from exc
        finally:
            self._stream.close()

