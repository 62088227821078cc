"""The bulk CDR decoder of JointState and TFMessage (`datasets.cdr_bulk`) against `mcap_ros2`'s decoder of the
embedded definition: random messages of a few name sets, and damaged ones (a byte changed, cut, grown), laid out
in one buffer; where the bulk decoder takes a message its values are the general decoder's bit for bit, and a
message the general decoder refuses is always left to it. Then a bag imported both ways gives the same samples."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

sys.path.insert(0, str(Path(__file__).parent))
import rosbag_factory as rf  # noqa: E402

from sensorimotor.datasets import cdr_bulk as cb  # noqa: E402

ENCODE_JS = serialize_dynamic(cb.JOINT_STATE, rf.JOINT_STATE)[cb.JOINT_STATE]
DECODE_JS = generate_dynamic(cb.JOINT_STATE, rf.JOINT_STATE)[cb.JOINT_STATE]
ENCODE_TF = serialize_dynamic(cb.TF_MESSAGE, rf.TF_MESSAGE)[cb.TF_MESSAGE]
DECODE_TF = generate_dynamic(cb.TF_MESSAGE, rf.TF_MESSAGE)[cb.TF_MESSAGE]

doubles = st.floats(allow_nan=True, allow_infinity=True, width=64)
stamps = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))
names = st.sampled_from([["joint1", "joint2"], ["a"], ["shoulder_pan", "elbow", "wrist_3_joint"], []])
frames = st.sampled_from(["", "base_link", "odom"])
mutations = st.one_of(
    st.just(("none",)),
    st.tuples(st.just("set"), st.integers(0, 10**6), st.integers(0, 255)),
    st.tuples(st.just("cut"), st.integers(1, 20)),
    st.tuples(st.just("grow"), st.binary(min_size=1, max_size=12)),
)


def bits(values) -> bytes:
    return np.asarray(list(values), np.float64).tobytes()


def mutate(data: bytes, how: tuple) -> bytes:
    if how[0] == "set":
        b = bytearray(data)
        b[how[1] % len(b)] = how[2]
        return bytes(b)
    if how[0] == "cut":
        return data[:max(0, len(data) - how[1])]
    if how[0] == "grow":
        return data + how[1]
    return data


def general(decode, data: bytes):
    try:
        return decode(data)
    except Exception:
        return None


def through_both(decoder: cb.CdrBulkDecoder, messages: list[bytes], decode, same) -> list:
    buf, starts, ends = b"", [], []
    for data in messages:
        starts.append(len(buf))
        buf += data
        ends.append(len(buf))
    rows = decoder.decode(np.frombuffer(buf, np.uint8), np.array(starts, np.intp), np.array(ends, np.intp))
    for data, row in zip(messages, rows):
        if row is not None:
            msg = general(decode, data)
            assert msg is not None, data.hex()
            assert same(row, msg), data.hex()
    return rows


def same_js(row: cb.CdrRow, msg) -> bool:
    b, i = row.batch, row.index
    return (list(msg.name) == b.names and msg.header.frame_id == b.frame_id
            and msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == int(b.stamp[i])
            and bits(msg.position) == b.position[i].tobytes() and bits(msg.velocity) == b.velocity[i].tobytes()
            and bits(msg.effort) == b.effort[i].tobytes())


def same_tf(row: cb.CdrRow, msg) -> bool:
    b, i = row.batch, row.index
    trs = list(msg.transforms)
    if [(tr.header.frame_id, tr.child_frame_id) for tr in trs] != b.edges:
        return False
    for k, tr in enumerate(trs):
        t, r = tr.transform.translation, tr.transform.rotation
        if tr.header.stamp.sec * 10**9 + tr.header.stamp.nanosec != int(b.stamp[i, k]) or \
                bits([t.x, t.y, t.z, r.x, r.y, r.z, r.w]) != b.values[i, k].tobytes():
            return False
    return True


@settings(max_examples=120, deadline=None)
@given(joint_names=names, frame=frames, full=st.booleans(), data=st.data(),
       items=st.lists(st.tuples(stamps, mutations), min_size=1, max_size=8))
def test_joint_states_decode_alike_both_ways(joint_names, frame, full, data, items):
    n = len(joint_names)
    messages = []
    for (sec, nsec), how in items:
        values = data.draw(st.lists(doubles, min_size=3 * n, max_size=3 * n))
        msg = {"header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame}, "name": joint_names,
               "position": values[:n], "velocity": values[n:2 * n] if full else [],
               "effort": values[2 * n:] if full else []}
        messages.append(mutate(ENCODE_JS(msg), how))
    rows = through_both(cb.CdrBulkDecoder(cb.JOINT_STATE, DECODE_JS), messages, DECODE_JS, same_js)
    # the undamaged messages after the first of their length take the fast path
    clean = [r for (_, how), r in zip(items, rows) if how[0] == "none"]
    if len(clean) and items[0][1][0] == "none":
        assert all(r is not None for r in clean)


@settings(max_examples=120, deadline=None)
@given(edges=st.lists(st.tuples(frames, st.sampled_from(["link1", "link2", "tool0"])), min_size=0, max_size=3),
       data=st.data(), items=st.lists(st.tuples(mutations), min_size=1, max_size=8))
def test_transforms_decode_alike_both_ways(edges, data, items):
    messages = []
    for (how,) in items:
        transforms = []
        for parent, child in edges:
            (sec, nsec), v = data.draw(stamps), data.draw(st.lists(doubles, min_size=7, max_size=7))
            transforms.append({"header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": parent},
                               "child_frame_id": child,
                               "transform": {"translation": dict(zip("xyz", v[:3])),
                                             "rotation": dict(zip(("x", "y", "z", "w"), v[3:]))}})
        messages.append(mutate(ENCODE_TF({"transforms": transforms}), how))
    rows = through_both(cb.CdrBulkDecoder(cb.TF_MESSAGE, DECODE_TF), messages, DECODE_TF, same_tf)
    clean = [r for (how,), r in zip(items, rows) if how[0] == "none"]
    if len(clean) and items[0][0][0] == "none":
        assert all(r is not None for r in clean)


def test_a_bag_imports_to_the_same_samples_both_ways(tmp_path, monkeypatch):
    from sensorimotor.datasets.ros_mapping import load_mapping
    from sensorimotor.datasets.ros_read import read_bag

    taken = [0]
    decode = cb.CdrBulkDecoder.decode_indexed

    def counting(self, buf, starts, ends):
        batches, which, index = decode(self, buf, starts, ends)
        taken[0] += int((which >= 0).sum())
        return batches, which, index

    monkeypatch.setattr(cb.CdrBulkDecoder, "decode_indexed", counting)

    bag = rf.write_bag(tmp_path / "b.mcap", 3.0, command=True, pose=True)
    (tmp_path / "m.toml").write_text(rf.MAPPING)
    mapping = load_mapping(tmp_path / "m.toml")
    fast = read_bag(bag, mapping, joints=("joint1", "joint2"), fast=True)
    slow = read_bag(bag, mapping, joints=("joint1", "joint2"), fast=False)
    assert taken[0] > 250  # joint states and transforms took the bulk path
    def arr(v):
        return v.array() if hasattr(v, "array") else np.asarray(v)

    assert len(arr(fast.js_t)) > 250 and np.array_equal(arr(fast.js_t), arr(slow.js_t))
    assert np.array_equal(arr(fast.js_q), arr(slow.js_q))
    assert fast.tf.keys() == slow.tf.keys() and fast.static == slow.static
    for key in fast.tf:
        assert np.array_equal(arr(fast.tf[key][0]), arr(slow.tf[key][0]))
        assert np.array_equal(arr(fast.tf[key][1]), arr(slow.tf[key][1]))
    assert fast.times.keys() == slow.times.keys()
    for topic in fast.times:  # message times per topic (rates, gaps) and the columns' order flags
        a, b = fast.times[topic], slow.times[topic]
        assert np.array_equal(arr(a), arr(b)) and (a.increasing, a.ordered) == (b.increasing, b.ordered)
    assert (fast.js_t.increasing, fast.js_t.ordered) == (slow.js_t.increasing, slow.js_t.ordered)
    assert np.array_equal(arr(fast.cmd_t), arr(slow.cmd_t)) and np.array_equal(arr(fast.cmd_q), arr(slow.cmd_q))
    assert np.array_equal(arr(fast.pose_t), arr(slow.pose_t)) and np.array_equal(arr(fast.pose_v), arr(slow.pose_v))


@pytest.mark.parametrize("block", [4, 1 << 16])
@pytest.mark.parametrize("width", [0, 3])
def test_column_extend_is_append_of_each_row(monkeypatch, block, width):
    """`Column.extend` (the bulk runs) gives the column `append` of each row gives: contents, order flags,
    spilled blocks (a tiny BLOCK spills many times)."""
    from sensorimotor.datasets import ros_columns

    monkeypatch.setattr(ros_columns, "BLOCK", block)
    rng = np.random.default_rng(7)
    for trial in range(20):
        sizes = rng.integers(0, 9, size=rng.integers(1, 8))
        if width:
            rows = [rng.normal(size=(n, width)) for n in sizes]
            one, many = ros_columns.Column(), ros_columns.Column()
        else:  # times: increasing, with ties and steps back now and then
            steps = rng.choice([-3, 0, 1, 5], size=int(sizes.sum()), p=[0.05, 0.05, 0.45, 0.45] if trial % 2 else
                               [0, 0, 0.5, 0.5])
            flat = np.cumsum(steps).astype(np.int64) + 10**18
            rows = np.split(flat, np.cumsum(sizes)[:-1])
            one, many = ros_columns.Column(np.int64), ros_columns.Column(np.int64)
        for r in rows:
            for x in r:
                one.append(x if width else int(x))
            many.extend(r)
        assert len(one) == len(many)
        assert np.array_equal(one.array(), many.array())
        assert (one.increasing, one.ordered) == (many.increasing, many.ordered)


def test_interleaved_layouts_give_the_same_samples_both_ways(tmp_path):
    """Messages of one topic in several layouts in turn (name sets, edge sets: several bulk batches per chunk,
    so a topic's runs alternate between batches): the same samples both ways."""
    from mcap_ros2.writer import Writer

    from sensorimotor.datasets.ros_mapping import load_mapping
    from sensorimotor.datasets.ros_read import read_bag

    rng = np.random.default_rng(3)
    bag = tmp_path / "mixed.mcap"
    with open(bag, "wb") as f:
        w = Writer(f, chunk_size=1 << 20)
        js = w.register_msgdef(cb.JOINT_STATE, rf.JOINT_STATE)
        tf = w.register_msgdef(cb.TF_MESSAGE, rf.TF_MESSAGE)
        edges = [("base_link", "link1"), ("link1", "link2")]
        for k in range(400):
            ns = rf.T0 + k * 10_000_000
            stamp = {"sec": ns // 10**9, "nanosec": ns % 10**9}
            names = [["joint1", "joint2"], ["joint2", "extra", "joint1"], ["joint2", "joint1"]][int(rng.integers(3))]
            msg = {"header": {"stamp": stamp, "frame_id": ""}, "name": names,
                   "position": rng.normal(size=len(names)).tolist(), "velocity": [], "effort": []}
            w.write_message("/joint_states", js, msg, log_time=ns + 1000, publish_time=ns)
            if k % 3 == 0:
                use = edges if rng.random() < 0.5 else edges[int(rng.integers(2)):][:1]
                w.write_message("/tf", tf, {"transforms": [
                    {"header": {"stamp": stamp, "frame_id": p}, "child_frame_id": c,
                     "transform": {"translation": dict(zip("xyz", rng.normal(size=3).tolist())),
                                   "rotation": dict(zip("xyzw", rng.normal(size=4).tolist()))}} for p, c in use]},
                    log_time=ns + 2000, publish_time=ns)
        w.finish()
    (tmp_path / "m.toml").write_text(rf.MAPPING)
    mapping = load_mapping(tmp_path / "m.toml")
    fast = read_bag(bag, mapping, joints=("joint1", "joint2"), fast=True)
    slow = read_bag(bag, mapping, joints=("joint1", "joint2"), fast=False)
    assert len(fast.js_t) == 400
    for a, b in [(fast.js_t, slow.js_t), (fast.js_q, slow.js_q), *zip(fast.tf.values(), slow.tf.values()),
                 *zip(fast.times.values(), slow.times.values())]:
        if isinstance(a, tuple):
            assert all(np.array_equal(x.array(), y.array()) for x, y in zip(a, b))
        else:
            assert np.array_equal(a.array(), b.array())
    assert fast.tf.keys() == slow.tf.keys() and fast.times.keys() == slow.times.keys()
