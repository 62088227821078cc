"""`recorder.log.read_ahead`: a bag's records read and inflated on a worker thread give what the plain
record loop gives (also for a cut or damaged file: the same samples kept, the same damage at the same place),
the queue stays within its byte bound, and a reader that stops early leaves no thread behind."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import rosbag_factory as rf  # noqa: E402

from sensorimotor.recorder.log import bulk_walk, read_ahead  # noqa: E402


def plain(reader, f, keep=()):
    """The records as the loop without the worker reads them (chunks inflated in the caller)."""
    for op, body, offset in reader._top_level(f, keep):
        yield op, reader._inflate(body, offset) if op == 0x06 else body, offset


def samples(bag: Path, **kw):
    from sensorimotor.datasets.ros_mapping import parse_mapping
    from sensorimotor.datasets.ros_read import read_bag

    s = read_bag(bag, parse_mapping(rf.MAPPING), joints=("joint1", "joint2"), **kw)
    return s, [s.js_t.array(), s.js_q.array(), *(c.array() for cols in s.tf.values() for c in cols),
               *(c.array() for c in s.times.values())]


def workers() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "sensorimotor-read-ahead"]


@pytest.mark.parametrize("damage", ["none", "cut", "flip"])
def test_the_worker_reads_what_the_plain_loop_reads(tmp_path, monkeypatch, damage):
    bag = rf.write_bag(tmp_path / "b.mcap", 4.0, command=True)
    data = bytearray(bag.read_bytes())
    if damage == "cut":
        data = data[:len(data) * 2 // 3]
    elif damage == "flip":
        data[len(data) // 2] ^= 0xFF
    bag.write_bytes(bytes(data))
    monkeypatch.setattr(read_ahead, "AHEAD_BYTES", 1)  # at most one record waiting: the queue's bound is used
    fast, a = samples(bag, recover=True)
    assert not workers()
    monkeypatch.setattr(bulk_walk, "read_ahead", plain)
    slow, b = samples(bag, recover=True)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    assert fast.damage == slow.damage and (fast.damage is None) == (damage == "none")
    assert len(fast.js_t) > 100


def test_a_reader_that_stops_early_stops_the_worker(tmp_path):
    from sensorimotor.datasets.ros_mapping import parse_mapping
    from sensorimotor.datasets.ros_read import read_description

    bag = rf.write_bag(tmp_path / "b.mcap", 6.0)
    assert "twolink" in read_description(bag, parse_mapping(rf.MAPPING))  # returns at the first message
    assert not workers()


def test_the_queue_stays_within_its_bound(tmp_path, monkeypatch):
    """The worker never has more than AHEAD_BYTES (plus one record) waiting, however slow the reader."""
    from sensorimotor.recorder.log.log_reader import SessionReader

    bag = rf.write_bag(tmp_path / "b.mcap", 6.0)
    monkeypatch.setattr(read_ahead, "AHEAD_BYTES", 20_000)
    reader = SessionReader(bag, foreign=True)
    waiting: list[int] = []
    real_put = read_ahead.queue.Queue.put

    def put(self, item, *a, **k):
        real_put(self, item, *a, **k)
        waiting.append(sum(len(x[1]) for x in list(self.queue) if isinstance(x, tuple)))

    monkeypatch.setattr(read_ahead.queue.Queue, "put", put)
    got = []
    with open(bag, "rb") as f:
        for op, body, _ in read_ahead.read_ahead(reader, f):
            got.append((op, len(body)))
            time.sleep(0.002)  # a slow reader: the worker runs ahead up to its bound
    biggest = max(n for _, n in got)
    assert len(got) > 10 and 20_000 <= max(waiting) <= 20_000 + biggest
    with open(bag, "rb") as f:
        assert got == [(op, len(body)) for op, body, _ in plain(reader, f)]
