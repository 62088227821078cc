"""The recorder's hot path against the libraries it stands in for: template-encoded payloads decode like the
protobuf classes' own messages, and frames appended straight into the chunk give the same file byte for byte as
`mcap.writer.Writer.add_message`."""

from __future__ import annotations

import math
import struct

import pytest

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from sensorimotor.recorder.log import schemas as S
from sensorimotor.errors import RecordingError
from sensorimotor.engine import WORKERS_ENV
from sensorimotor.recorder.log.chunk_worker import use_thread
from sensorimotor.recorder.log.frame_records import FrameBatch, FrameRecords
from sensorimotor.recorder.log.log_writer import SessionLog
from sensorimotor.recorder.log.metadata import SessionEnd
from sensorimotor.recorder.log.pb_encode import (
    FrameTransformsEncoder, JointStatesEncoder, MarkerObservationsEncoder, PosesInFrameEncoder, varint,
)

doubles = st.floats(allow_nan=True, allow_infinity=True, width=64)
times = st.integers(0, 10**13)


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b and math.copysign(1, a) == math.copysign(1, b)


@settings(max_examples=50, deadline=None)
@given(t=times, trans=hnp.arrays(np.float64, (3, 3), elements=doubles),
       quat=hnp.arrays(np.float64, (3, 4), elements=doubles))
def test_frame_transforms_decode_to_their_values(t, trans, quat):
    frames = [("world", "torso"), ("torso", "LHand"), ("world", "PumaBase")]
    msg = FrameTransforms.FromString(FrameTransformsEncoder(frames).encode(t, trans, quat))
    assert [(tr.parent_frame_id, tr.child_frame_id) for tr in msg.transforms] == frames
    for tr, v, q in zip(msg.transforms, trans, quat):
        assert tr.timestamp.seconds * 10**9 + tr.timestamp.nanos == t
        got = [tr.translation.x, tr.translation.y, tr.translation.z, tr.rotation.w, tr.rotation.x, tr.rotation.y,
               tr.rotation.z]
        assert all(same(a, b) for a, b in zip(got, [*v, *q]))


@settings(max_examples=50, deadline=None)
@given(t=times, values=hnp.arrays(np.float64, (3, 4), elements=doubles))
def test_joint_states_decode_to_their_values(t, values):
    names = ["HeadYaw", "PumaWaist", "LElbowRoll", "x"]
    full = JointStates.FromString(JointStatesEncoder(names).encode(t, values[0], values[1], values[2]))
    cmd = JointStates.FromString(JointStatesEncoder(names, position_only=True).encode(t, values[0]))
    for msg in (full, cmd):
        assert [j.name for j in msg.joints] == names
        assert msg.timestamp.seconds * 10**9 + msg.timestamp.nanos == t
        assert all(same(j.position, p) for j, p in zip(msg.joints, values[0]))
    assert all(same(j.velocity, v) and same(j.effort, e) for j, v, e in zip(full.joints, values[1], values[2]))
    assert len(JointStates.FromString(JointStatesEncoder.empty(t)).joints) == 0


@settings(max_examples=50, deadline=None)
@given(t=times, frame=st.integers(0, 2**40), values=hnp.arrays(np.float64, (2, 8), elements=doubles),
       flags=hnp.arrays(np.bool_, (2, 2)))
def test_marker_observations_and_poses_decode_to_their_values(t, frame, values, flags):
    ids = ["hand_left", "puma_effector"]
    enc = MarkerObservationsEncoder(ids, "torso")
    msg = S.MarkerObservations.FromString(enc.encode(t, frame, flags[:, 0], flags[:, 1], values[:, :2],
                                                     values[:, 2:5], values[:, 5:]))
    assert msg.frame == frame and msg.frame_id == "torso" and [m.id for m in msg.markers] == ids
    for m, v, f in zip(msg.markers, values, flags):
        assert (m.detected, m.in_image) == tuple(f)
        got = [m.u, m.v, m.x, m.y, m.z, m.x_true, m.y_true, m.z_true]
        assert all(same(a, b) for a, b in zip(got, v))
    points = [tuple(v[2:5]) for v, f in zip(values, flags) if f[0]]
    poses = PosesInFrame.FromString(PosesInFrameEncoder("torso").encode(t, points))
    assert poses.frame_id == "torso" and len(poses.poses) == len(points)
    for p, xyz in zip(poses.poses, points):
        assert all(same(a, b) for a, b in zip((p.position.x, p.position.y, p.position.z), xyz))
        assert p.orientation.w == 1.0


@settings(max_examples=60, deadline=None)
@given(seq=st.integers(0, 2**32 - 1), t=times, frame=st.integers(0, 2**40),
       values=hnp.arrays(np.float64, (62,), elements=doubles), flags=hnp.arrays(np.bool_, (2, 3)),
       commanded=st.booleans())
def test_frame_records_hold_the_encoders_payloads_in_mcap_message_records(seq, t, frame, values, flags, commanded):
    """A frame's five records, gathered from one template, against each topic's own encoder (and the head
    `Writer.add_message` writes: opcode 5, record length, channel, sequence, log time, publish time)."""
    frames, joints, ids = [("world", "torso"), ("torso", "LHand")], ["HeadYaw", "x", "PumaWaist"], ["a", "bb", "c"]
    trans, quat = values[:6].reshape(2, 3), values[6:14].reshape(2, 4)
    q, qd, effort, command = values[14:17], values[17:20], values[20:23], values[23:26] if commanded else None
    uv, xyz, true = values[26:32].reshape(3, 2), values[32:41].reshape(3, 3), values[41:50].reshape(3, 3)
    detected, in_image = flags
    enc = FrameRecords(frames, joints, ids, "torso", channels=(3, 4, 5, 6, 7))
    for _ in range(2):  # the second time from the cached template
        data, offsets = enc.encode(seq, t, frame, trans, quat, q, qd, effort, command, detected, in_image, uv, xyz,
                                   true)
        data = data.tobytes()
        expected = [FrameTransformsEncoder(frames).encode(t, trans, quat),
                    JointStatesEncoder(joints).encode(t, q, qd, effort),
                    JointStatesEncoder.empty(t) if command is None
                    else JointStatesEncoder(joints, position_only=True).encode(t, command),
                    MarkerObservationsEncoder(ids, "torso").encode(t, frame, detected, in_image, uv, xyz, true),
                    PosesInFrameEncoder("torso").encode(t, [tuple(p) for p in xyz[detected].tolist()])]
        assert offsets[0] == 0 and offsets[-1] == len(data)
        for channel, payload, a, b in zip((3, 4, 5, 6, 7), expected, offsets, offsets[1:]):
            head = struct.pack("<BQHIQQ", 5, 22 + len(payload), channel, seq, t, t)
            assert data[a:b] == head + payload


_frame = st.tuples(st.integers(0, 2**32 - 1), times, st.integers(0, 2**21),
                   hnp.arrays(np.float64, (62,), elements=doubles), hnp.arrays(np.bool_, (2, 3)), st.booleans())


@settings(max_examples=40, deadline=None)
@given(frames=st.lists(_frame, min_size=1, max_size=9))
def test_a_batch_of_frames_is_each_frame_encoded_alone_one_after_the_other(frames):
    """`FrameBatch` (a second of frames encoded together, one gather per layout) against `FrameRecords.encode`
    of each frame in turn: the same bytes and offsets, whatever mix of layouts (time stamp and frame number
    varint lengths, command or none, detected markers, poses given or computed from a state) the batch holds."""
    names, joints, ids = [("world", "torso"), ("torso", "LHand")], ["HeadYaw", "x", "PumaWaist"], ["a", "bb", "c"]
    alone = FrameRecords(names, joints, ids, "torso", channels=(3, 4, 5, 6, 7))
    # Frames of odd sequence number give their poses as a state that the batch turns into poses when it drains.
    batch = FrameBatch(FrameRecords(names, joints, ids, "torso", channels=(3, 4, 5, 6, 7)), capacity=9,
                       poses=lambda s: (s[:, :6].reshape(-1, 2, 3), s[:, 6:].reshape(-1, 2, 4)), state_size=14)
    expected, layout = [], []
    for seq, t, frame, values, flags, commanded in frames:
        args = (seq, t, frame, values[:6].reshape(2, 3), values[6:14].reshape(2, 4), values[14:17], values[17:20],
                values[20:23], values[23:26] if commanded else None, flags[0], flags[1], values[26:32].reshape(3, 2),
                values[32:41].reshape(3, 3), values[41:50].reshape(3, 3))
        data, offsets = alone.encode(*args)
        expected.append(data.tobytes())
        layout.append((t, offsets))
        if seq % 2:
            batch.add(*args[:3], None, None, *args[5:], pose_state=values[:14])
        else:
            batch.add(*args)
        values[:] = 0.0  # the batch holds copies: the caller may reuse its arrays
    data, placed = batch.drain()
    assert data == b"".join(expected)
    assert [(t, offsets) for t, _, offsets in placed] == layout
    assert [at for _, at, _ in placed] == list(np.cumsum([0] + [len(e) for e in expected[:-1]]))
    assert len(batch) == 0 and batch.drain() == (b"", [])


def _random_frames(rng: np.random.Generator, n: int, *, no_command_every: int) -> list[tuple]:
    """`n` frames of `FrameBatch.add` arguments for one link, two joints and two markers (random numbers; every
    `no_command_every`-th frame without a command)."""
    return [(i, i * 40_000_000, i, rng.normal(size=(1, 3)), rng.normal(size=(1, 4)), rng.normal(size=2),
             rng.normal(size=2), rng.normal(size=2), None if i % no_command_every == 0 else rng.normal(size=2),
             rng.random(2) < 0.5, rng.random(2) < 0.8, rng.normal(size=(2, 2)), rng.normal(size=(2, 3)),
             rng.normal(size=(2, 3))) for i in range(n)]


def test_a_taken_batch_encodes_elsewhere_while_the_batch_goes_on_and_its_buffers_come_back():
    """The log writer takes each second of frames out of the batch and encodes it on the chunk worker's thread
    while the recording fills the batch again: each taken second encodes to what `drain` gives for those frames
    alone, whatever was added after it, and a recycled second's buffers are filled again."""
    import threading

    names, joints, ids = [("world", "torso")], ["a", "b"], ["m1", "m2"]
    rng = np.random.default_rng(3)
    frames = _random_frames(rng, 15, no_command_every=4)

    def batch():
        return FrameBatch(FrameRecords(names, joints, ids, "torso", channels=(1, 2, 3, 4, 5)), capacity=5)

    expected = []
    alone = batch()
    for k in range(3):
        for f in frames[5 * k:5 * k + 5]:
            alone.add(*f)
        expected.append(alone.drain())
    b = batch()
    taken, got = [], {}
    for k in range(3):
        for f in frames[5 * k:5 * k + 5]:
            b.add(*f)
        taken.append(b.take())
        if k == 0:  # the first second is encoded on another thread while the second one is added
            worker = threading.Thread(target=lambda: got.setdefault(0, b.encode(taken[0])))
            worker.start()
        if k == 1:
            worker.join()
            b.recycle(taken[0])
    got[1], got[2] = b.encode(taken[1]), b.encode(taken[2])
    assert [got[k] for k in range(3)] == expected
    b.add(*frames[0])
    assert b.take() is taken[0]  # the next second is held in the first one's buffers, given back


def test_varint_matches_protobuf():
    for n in (1, 127, 128, 300, 2**31, 2**63 - 1):  # (protobuf omits a 0)
        msg = S.MarkerObservations(frame=n)
        assert msg.SerializeToString() == b"\x18" + varint(n)


def _write(path, fast: bool, n: int = 80, chunk_size: int = 6000, thread: bool | None = None) -> None:
    rng = np.random.default_rng(5)
    frames = [("world", "torso"), ("torso", "LHand")]
    log = SessionLog(path, metadata={"kind": "x"}, mjcf="<mujoco/>", urdf="<robot/>", frames=frames,
                     joints=("a", "b"), markers=("m1", "m2"), flush_every=25, chunk_size=chunk_size, fast=fast,
                     images=True, poses=lambda s: (s[:, :6].reshape(-1, 2, 3), s[:, 6:].reshape(-1, 2, 4)),
                     pose_state_size=14, thread=thread)
    if fast and thread is not None:
        assert log._worker.threaded is thread
    for i in range(n):
        det = rng.random(2) < 0.5
        state = rng.normal(size=14)
        poses = {"pose_state": state} if i % 3 else {"trans": state[:6].reshape(2, 3), "quat": state[6:].reshape(2, 4)}
        log.write_frame(i, i * 40_000_000, **poses,
                        q=rng.normal(size=2), qd=rng.normal(size=2), effort=rng.normal(size=2),
                        command=None if i % 7 == 0 else rng.normal(size=2), detected=det, in_image=det | True,
                        uv=rng.normal(size=(2, 2)), xyz=rng.normal(size=(2, 3)), xyz_true=rng.normal(size=(2, 3)))
        if i == 30:
            log.event(i * 40_000_000, i, "start", "a")
        if i % 10 == 3:  # between the frames a batch holds, and (chunk size 6000) filling chunks by themselves
            log.image(i * 40_000_000, "cam", rng.bytes(int(rng.integers(10, 7000))), {"width": 4, "height": 3})
        if i == 51:
            log.log(i * 40_000_000, "a line")
    log.close(SessionEnd(False, n, n / 25, 3))


@pytest.mark.parametrize("chunk_size", [6000, 4 << 20])
def test_appending_frames_to_the_chunk_writes_the_same_file_as_add_message(tmp_path, chunk_size):
    """The fast path (frames batched a second at a time, appended straight into the chunk, chunks compressed
    and written on a worker thread) against `Writer.add_message` and `Writer.flush` of each message. A small
    chunk size makes chunks fill up inside frames and batches too (the finaliser runs after every message)."""
    _write(tmp_path / "fast.mcap", fast=True, chunk_size=chunk_size, thread=True)
    _write(tmp_path / "inline.mcap", fast=True, chunk_size=chunk_size, thread=False)
    _write(tmp_path / "slow.mcap", fast=False, chunk_size=chunk_size)
    slow = (tmp_path / "slow.mcap").read_bytes()
    assert (tmp_path / "fast.mcap").read_bytes() == slow
    assert (tmp_path / "inline.mcap").read_bytes() == slow  # the worker's jobs on the recording's thread


@pytest.mark.parametrize("cores, workers, env, thread", [
    (2, None, None, True), (2, None, "1", True), (2, None, "2", False), (4, None, "2", True), (1, None, None, False),
    (2, 2, "1", False), (2, None, "x", True), (2, None, "0", True)])
def test_a_worker_thread_only_when_a_core_is_free_beyond_one_per_recording(monkeypatch, cores, workers, env, thread):
    if env is None:
        monkeypatch.delenv(WORKERS_ENV, raising=False)
    else:
        monkeypatch.setenv(WORKERS_ENV, env)
    assert use_thread(cores, workers) is thread


def _workers_env(_: int) -> str | None:
    import os

    return os.environ.get(WORKERS_ENV)


def test_the_local_engine_tells_its_workers_how_many_run_at_once(monkeypatch):
    from sensorimotor.engine import LocalEngine

    monkeypatch.delenv(WORKERS_ENV, raising=False)
    assert list(LocalEngine(2).map(_workers_env, [0, 1, 2])) == ["2", "2", "2"]
    assert list(LocalEngine(4).map(_workers_env, [0, 1])) == ["2", "2"]  # two items: two workers
    assert list(LocalEngine(1).map(_workers_env, [0, 1])) == [None, None]  # in this process, alone


def test_with_two_recordings_per_two_cores_the_log_is_written_inline(tmp_path, monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "2")
    monkeypatch.setattr("os.sched_getaffinity", lambda pid: {0, 1})
    log = SessionLog(tmp_path / "x.mcap", metadata={"kind": "x"}, mjcf="<mujoco/>", urdf="<robot/>",
                     frames=[("world", "torso")], joints=("a",), markers=("m",), flush_every=5)
    assert log._worker is not None and not log._worker.threaded
    log.close(SessionEnd(False, 0, 0.0, 0))
    assert log._worker._thread is None


class _FullDisk:
    def write(self, data):
        raise OSError(28, "No space left on device")

    def tell(self):
        return 0

    def flush(self):
        pass


@pytest.mark.parametrize("thread", [True, False])
def test_a_failure_of_the_chunk_worker_is_raised_on_the_recording_thread_as_one_line(tmp_path, thread):
    log = SessionLog(tmp_path / "full.mcap", metadata={"kind": "x"}, mjcf="<mujoco/>", urdf="<robot/>",
                     frames=[("world", "torso")], joints=("a",), markers=("m",), flush_every=5, thread=thread)
    assert log._worker is not None and log._worker.threaded is thread
    log._worker._stream = _FullDisk()  # the worker's writes fail as on a full disk
    for i in range(5 if thread else 4):  # inline, the fifth frame's flush raises at once
        log.write_frame(i, i * 40_000_000, trans=np.zeros((1, 3)), quat=np.zeros((1, 4)), q=np.zeros(1),
                        qd=np.zeros(1), effort=np.zeros(1), command=None, detected=np.zeros(1, bool),
                        in_image=np.zeros(1, bool), uv=np.zeros((1, 2)), xyz=np.zeros((1, 3)),
                        xyz_true=np.zeros((1, 3)))
    with pytest.raises(RecordingError, match="cannot write .*full.mcap.*No space left on device"):
        if thread:
            log.wait()
        else:
            log.write_frame(4, 4 * 40_000_000, trans=np.zeros((1, 3)), quat=np.zeros((1, 4)), q=np.zeros(1),
                            qd=np.zeros(1), effort=np.zeros(1), command=None, detected=np.zeros(1, bool),
                            in_image=np.zeros(1, bool), uv=np.zeros((1, 2)), xyz=np.zeros((1, 3)),
                            xyz_true=np.zeros((1, 3)))
    with pytest.raises(RecordingError, match="No space left on device"):
        log.close(SessionEnd(False, 5, 0.2, 0))


def test_sessions_of_the_same_layout_share_its_records_and_others_do_not(monkeypatch):
    """The compiled records are shared by the FrameRecords of the same names and channels in a process: a second
    session's frame is the first one's bytes (built once), and a session on other channels gets its own, whose
    bytes differ from the first's in the channel ids alone; the shared table stays bounded."""
    from sensorimotor.recorder.log import frame_records

    monkeypatch.setattr(frame_records, "_RECORDS", {})
    names, joints, ids = [("world", "torso")], ["a", "b"], ["m1", "m2"]
    rng = np.random.default_rng(8)
    args = (3, 120_000_000, 3, rng.normal(size=(1, 3)), rng.normal(size=(1, 4)), rng.normal(size=2),
            rng.normal(size=2), rng.normal(size=2), rng.normal(size=2), np.array([True, False]),
            np.array([True, True]), rng.normal(size=(2, 2)), rng.normal(size=(2, 3)), rng.normal(size=(2, 3)))
    first = FrameRecords(names, joints, ids, "torso", channels=(1, 2, 3, 4, 5))
    a, offsets = first.encode(*args)
    a = a.tobytes()
    built = dict(first._records)
    second = FrameRecords(names, joints, ids, "torso", channels=(1, 2, 3, 4, 5))
    assert second._records is first._records and second.encode(*args)[0].tobytes() == a
    assert {k: v for k, v in second._records.items()} == built  # nothing built again
    other = FrameRecords(names, joints, ids, "torso", channels=(6, 7, 8, 9, 10))
    b, other_offsets = other.encode(*args)
    b = b.tobytes()
    assert other._records is not first._records and other_offsets == offsets
    # record k: opcode (1), length (8), channel id (2, little-endian) then the rest, identical
    for k, (start, end) in enumerate(zip(offsets, offsets[1:])):
        assert a[start + 9:start + 11] == struct.pack("<H", k + 1)
        assert b[start + 9:start + 11] == struct.pack("<H", k + 6)
        assert a[start:start + 9] + a[start + 11:end] == b[start:start + 9] + b[start + 11:end]
    for c in range(frame_records._MAX_SHARED + 5):
        FrameRecords(names, joints, ids, "torso", channels=(c, 2, 3, 4, 5))
    assert len(frame_records._RECORDS) <= frame_records._MAX_SHARED


def test_a_batch_encoded_with_pauses_is_the_same_bytes():
    """The worker's pauses (between the steps of a second's encoding) are called and change nothing."""
    names, joints, ids = [("world", "torso")], ["a", "b"], ["m1", "m2"]
    rng = np.random.default_rng(9)
    frames = _random_frames(rng, 12, no_command_every=3)
    out, calls = [], []
    for pause in (None, lambda: calls.append(1)):
        b = FrameBatch(FrameRecords(names, joints, ids, "torso", channels=(1, 2, 3, 4, 5)), capacity=12)
        for f in frames:
            b.add(*f)
        out.append(b.encode(b.take(), pause))
    assert out[0] == out[1] and len(calls) >= 3  # after the time stamps, and after each layout's gather
