"""`recorder.log.record_scan`: a chunk's records found from its message indexes, against a plain walk of the
records from the chunk's first byte (the oracle). With the bag's own indexes the fast path is taken and finds
exactly the walk's records; with indexes that lie (entries dropped, shifted, added, pointing at a 0x05 byte
inside a payload, duplicated, malformed) it finds the same records or declines (None), never other ones. A bag
read with lying indexes gives the samples of one read without them."""

from __future__ import annotations

import struct
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
import rosbag_factory as rf  # noqa: E402

from sensorimotor.recorder.log import bulk_walk, record_scan  # noqa: E402
from sensorimotor.recorder.log.mcap_records import _RECORD_TYPES  # noqa: E402


def chunks_of(path: Path) -> list[tuple[bytes, list[bytes]]]:
    """(inflated records, message index bodies) of each chunk of an MCAP file."""
    from sensorimotor.recorder.log.log_reader import SessionReader

    reader = SessionReader(path, foreign=True)
    out: list[tuple[bytes, list[bytes]]] = []
    with open(path, "rb") as f:
        for op, body, offset in reader._top_level(f, keep=(record_scan.OP_MESSAGE_INDEX,)):
            if op == 0x06:
                out.append((reader._inflate(body, offset), []))
            elif op == record_scan.OP_MESSAGE_INDEX:
                out[-1][1].append(body)
    return out


def walk(buf: bytes) -> tuple[list[int], list[tuple[int, int, int]]]:
    """The oracle: message record offsets and other records, walking from the first byte."""
    pos, msgs, others = 0, [], []
    while pos < len(buf):
        op, length = struct.unpack_from("<BQ", buf, pos)
        if op == 0x05:
            msgs.append(pos)
        elif op in _RECORD_TYPES:
            others.append((op, pos + 9, pos + 9 + length))
        pos += 9 + length
    return msgs, others


@pytest.fixture(scope="module")
def chunks(tmp_path_factory) -> list[tuple[bytes, list[bytes]]]:
    bag = rf.write_bag(tmp_path_factory.mktemp("scan") / "b.mcap", 3.0, command=True, pose=True, objects=True)
    got = chunks_of(bag)
    assert len(got) > 5 and all(idx for _, idx in got)
    return got


def test_the_bags_own_indexes_give_the_walks_records(chunks):
    for buf, idx in chunks:
        arr = np.frombuffer(buf, np.uint8)
        found = record_scan.scan_chunk(arr, 0, len(buf), record_scan.index_offsets(idx, len(buf)))
        assert found is not None  # the fast path is taken
        msgs, others = walk(buf)
        assert found[0].tolist() == msgs and found[1] == others


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_lying_indexes_give_the_same_records_or_none(chunks, data):
    buf, idx = chunks[data.draw(st.integers(0, len(chunks) - 1))]
    arr = np.frombuffer(buf, np.uint8)
    true = record_scan.index_offsets(idx, len(buf))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    hints = true.copy()
    for how in data.draw(st.lists(st.sampled_from(["drop", "shift", "add", "five", "dup", "all-but-first"]),
                                  min_size=1, max_size=3)):
        if how == "drop":
            hints = hints[rng.random(len(hints)) < rng.uniform(0.1, 0.9)]
        elif how == "shift" and len(hints):
            k = rng.integers(len(hints))
            hints[k] = max(0, hints[k] + int(rng.choice([-9, -1, 1, 8, 22, 31])))
        elif how == "add":
            hints = np.append(hints, rng.integers(0, len(buf) - 31, size=int(rng.integers(1, 4))))
        elif how == "five":  # an offset at a 0x05 byte inside some record (a plausible opcode)
            fives = np.flatnonzero(arr[:len(buf) - 31] == 5)
            if len(fives):
                hints = np.append(hints, rng.choice(fives))
        elif how == "dup" and len(hints):
            hints = np.append(hints, hints[:3])
        elif how == "all-but-first":
            hints = hints[1:]
    hints = np.unique(hints.astype(np.int64))
    found = record_scan.scan_chunk(arr, 0, len(buf), hints)
    if found is not None:
        msgs, others = walk(buf)
        assert found[0].tolist() == msgs and found[1] == others


def test_malformed_index_bodies_are_not_hints(chunks):
    buf, idx = chunks[0]
    body = idx[0]
    assert record_scan.index_offsets([], len(buf)) is None
    assert record_scan.index_offsets([body[:5]], len(buf)) is None  # shorter than its header
    assert record_scan.index_offsets([body[:-1]], len(buf)) is None  # a pair cut
    assert record_scan.index_offsets([body + b"\0" * 16], len(buf)) is None  # more bytes than declared
    huge = struct.pack("<HI", 1, 16 * (len(buf) // 31 + 2)) + b"\0" * 16 * (len(buf) // 31 + 2)
    assert record_scan.index_offsets([huge], len(buf)) is None  # more entries than the chunk can hold
    far = body[:6] + struct.pack("<QQ", 0, len(buf) - 30)
    assert record_scan.index_offsets([far[:6 + 16]], len(buf)) is None  # an offset too near the end


def test_a_bag_read_with_lying_indexes_gives_the_same_samples(tmp_path, monkeypatch):
    from sensorimotor.datasets.ros_mapping import parse_mapping
    from sensorimotor.datasets.ros_read import read_bag

    bag = rf.write_bag(tmp_path / "b.mcap", 4.0, command=True, pose=True)
    mapping = parse_mapping(rf.MAPPING)
    honest = read_bag(bag, mapping, joints=("joint1", "joint2"))
    rng = np.random.default_rng(5)
    real = record_scan.index_offsets
    taken = [0, 0]

    def lying(bodies, length):
        off = real(bodies, length)
        taken[0] += 1
        if off is None or rng.random() < 0.2:
            return off
        bad = off[rng.random(len(off)) < 0.7]
        return np.unique(np.append(bad, rng.integers(0, length - 31, size=2)))

    def counting(*args):
        got = scan(*args)
        taken[1] += got is not None
        return got

    scan = record_scan.scan_chunk
    monkeypatch.setattr(bulk_walk, "index_offsets", lying)
    monkeypatch.setattr(bulk_walk, "scan_chunk", counting)
    liar = read_bag(bag, mapping, joints=("joint1", "joint2"))
    assert taken[0] > 5 and taken[1] > 0  # some chunks still took the fast path
    for a, b in [(honest.js_t, liar.js_t), (honest.js_q, liar.js_q), *zip(honest.tf.values(), liar.tf.values())]:
        if isinstance(a, tuple):
            assert all(np.array_equal(x.array(), y.array()) for x, y in zip(a, b))
        else:
            assert np.array_equal(a.array(), b.array())
    assert honest.tf.keys() == liar.tf.keys() and honest.times.keys() == liar.times.keys()
    for topic in honest.times:
        assert np.array_equal(honest.times[topic].array(), liar.times[topic].array())
    assert np.array_equal(honest.pose_t.array(), liar.pose_t.array())
    assert np.array_equal(honest.cmd_q.array(), liar.cmd_q.array())


def _record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


fake = _record(0x05, struct.pack("<HIQQ", 1, 0, 7, 7))  # a message record, 31 bytes, to hide in payloads
payloads = st.lists(st.sampled_from([b"", b"\x00" * 8, fake, b"\x05\x16" + b"\x00" * 7, b"xyz"]), max_size=4)
records = st.lists(st.one_of(
    st.tuples(st.just(0x05), payloads),  # a message whose payload may hold fake records
    st.tuples(st.sampled_from([0x03, 0x04, 0x0C, 0x42]), payloads),  # schema, channel, metadata, unknown op
), min_size=1, max_size=12)


@settings(max_examples=400, deadline=None)
@given(records, st.data())
def test_crafted_chunks_with_records_hidden_in_payloads(recs, data):
    """Payloads that hold well-formed fake records, hints that point at them or at records that are not
    messages: the walk's records or None."""
    parts, true, fakes, pos = [], [], [], 0
    for op, pieces in recs:
        payload = b"".join(pieces)
        body = (struct.pack("<HIQQ", 1, 0, 5, 5) if op == 0x05 else b"") + payload
        rec = _record(op, body)
        if op == 0x05:
            true.append(pos)
        elif len(rec) >= 31:
            fakes.append(pos)  # a record that is not a message
        at = rec.find(fake, 1)
        while at > 0:
            fakes.append(pos + at)
            at = rec.find(fake, at + 1)
        parts.append(rec)
        pos += len(rec)
    buf = b"".join(parts)
    arr = np.frombuffer(buf, np.uint8)
    msgs, others = walk(buf)
    if true:
        found = record_scan.scan_chunk(arr, 0, len(buf), np.array(true, np.int64))
        assert found is not None and found[0].tolist() == msgs and found[1] == others
    keep = data.draw(st.lists(st.booleans(), min_size=len(true), max_size=len(true)))
    hints = [t for t, k in zip(true, keep) if k] + data.draw(st.lists(st.sampled_from(fakes), max_size=3)
                                                             if fakes else st.just([]))
    hints = np.unique(np.array(hints, np.int64)) if hints else None
    if hints is not None and int(hints[-1]) > len(buf) - 31:
        return
    found = record_scan.scan_chunk(arr, 0, len(buf), hints)
    if found is not None:
        assert found[0].tolist() == msgs and found[1] == others


def test_a_damaged_record_inside_a_chunk_stops_both_walks_at_the_same_message(tmp_path, monkeypatch):
    """A channel record registered mid-chunk and then damaged (its chunk's CRC zeroed, so the record itself is
    what fails): the fast path keeps the messages before it and reports the same damage as the walk."""
    from mcap.writer import CompressionType, Writer
    from mcap_ros2._dynamic import serialize_dynamic

    from sensorimotor.datasets.ros_mapping import parse_mapping
    from sensorimotor.datasets.ros_read import read_bag

    path = tmp_path / "mid.mcap"
    enc = serialize_dynamic("sensor_msgs/msg/JointState", rf.JOINT_STATE)["sensor_msgs/msg/JointState"]
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=1 << 20, compression=CompressionType.NONE)
        w.start("ros2", "test")
        sid = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", rf.JOINT_STATE.encode())
        js = w.register_channel("/joint_states", "cdr", sid)
        for k in range(200):
            ns = rf.T0 + k * 10_000_000
            if k == 120:  # a channel in the middle of the chunk, its topic text to be damaged below
                w.register_channel("/zzzz_marker_topic", "cdr", sid)
            data = bytes(enc({"header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": ""},
                              "name": ["joint1", "joint2"], "position": [k * 0.01, -k * 0.01],
                              "velocity": [], "effort": []}))
            w.add_message(js, ns, data, ns)
        w.finish()
    data = bytearray(path.read_bytes())
    at = data.find(b"/zzzz_marker_topic")
    data[at - 4:at] = struct.pack("<I", 10**6)  # the topic's length runs past the record: the channel cannot be read
    chunk = data.find(b"\x06", 8)  # the first chunk record (after magic and header)
    while data[chunk] != 0x06:
        chunk = data.find(b"\x06", chunk + 1)
    data[chunk + 9 + 24:chunk + 9 + 28] = b"\0\0\0\0"  # no CRC: the damaged record is what fails
    path.write_bytes(bytes(data))
    urdf = f'urdf = "{tmp_path}/a.urdf"'
    mapping = parse_mapping(rf.MAPPING.replace('description_topic = "/robot_description"', urdf))
    (tmp_path / "a.urdf").write_text(rf.URDF)
    taken = [0]
    scan = record_scan.scan_chunk

    def counting(*args):
        got = scan(*args)
        taken[0] += got is not None
        return got

    monkeypatch.setattr(bulk_walk, "scan_chunk", counting)
    fast = read_bag(path, mapping, joints=("joint1", "joint2"), recover=True)
    assert taken[0] == 1
    monkeypatch.setattr(bulk_walk, "index_offsets", lambda bodies, length: None)
    slow = read_bag(path, mapping, joints=("joint1", "joint2"), recover=True)
    assert fast.damage is not None and fast.damage == slow.damage
    assert len(fast.js_t) == len(slow.js_t) == 120
    assert np.array_equal(fast.js_q.array(), slow.js_q.array())
