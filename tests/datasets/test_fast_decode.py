"""The bulk decoder of our per-frame messages (`datasets.fast_decode`) against the protobuf decoder it stands in for.

Random valid messages (the recorder's template encoder), messages of the protobuf library's serializer (what older
recorders wrote) and damaged ones (a byte changed, cut, or grown) go through both: where the bulk decoder takes a
message its values are the protobuf decoder's bit for bit, and a message the protobuf decoder refuses is always
left to it (so the reader refuses it the same way, in one line)."""

from __future__ import annotations

import numpy as np
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from google.protobuf.message import DecodeError
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from sensorimotor.datasets import fast_decode as fd
from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.log.pb_encode import FrameTransformsEncoder, JointStatesEncoder, MarkerObservationsEncoder

JOINTS = ("HeadYaw", "LShoulderPitch", "LElbowRoll")
MARKERS = ("hand_left", "ball_1")
doubles = st.floats(allow_nan=True, allow_infinity=True, width=64)
times = st.integers(0, 10**13)


def bits(values: object) -> list[int]:
    return np.asarray(values, np.float64).reshape(-1).view(np.uint64).tolist()


# -- what each path makes of one message ------------------------------------------------------------------------
def general_joints(data: bytes) -> object:
    try:
        msg = JointStates.FromString(data)
    except DecodeError:
        return "refused"
    js = list(msg.joints)
    return (tuple(j.name for j in js), bits([j.position for j in js]), bits([j.velocity for j in js]),
            bits([j.effort for j in js]))


def bulk_joints(row: fd.Row) -> object:
    b, i = row.batch, row.index
    assert isinstance(b, fd.JointBatch)
    return b.names, bits(b.values("position")[i]), bits(b.values("velocity")[i]), bits(b.values("effort")[i])


def general_markers(data: bytes) -> object:
    try:
        msg = S.MarkerObservations.FromString(data)
    except DecodeError:
        return "refused"
    ms = list(msg.markers)
    return (msg.frame, tuple(m.id for m in ms), [m.detected for m in ms], [m.in_image for m in ms],
            bits([(m.u, m.v) for m in ms]), bits([(m.x, m.y, m.z) for m in ms]),
            bits([(m.x_true, m.y_true, m.z_true) for m in ms]))


def bulk_markers(row: fd.Row) -> object:
    b, i = row.batch, row.index
    assert isinstance(b, fd.MarkerBatch)
    return (int(b.frame[i]), b.ids, b.detected[i].tolist(), b.in_image[i].tolist(), bits(b.uv[i]), bits(b.xyz[i]),
            bits(b.xyz_true[i]))


# -- messages ---------------------------------------------------------------------------------------------------
mutations = st.one_of(
    st.just(("none",)),
    st.tuples(st.just("set"), st.integers(0, 10**6), st.integers(0, 255)),
    st.tuples(st.just("cut"), st.integers(1, 40)),
    st.tuples(st.just("grow"), st.binary(min_size=1, max_size=12)),
    st.just(("library",)),
)


def mutate(data: bytes, library: bytes, how: tuple) -> bytes:
    if how[0] == "set":
        b = bytearray(data)
        b[how[1] % len(b)] = how[2]
        return bytes(b)
    if how[0] == "cut":
        return data[:max(0, len(data) - how[1])]
    if how[0] == "grow":
        return data + how[1]
    if how[0] == "library":
        return library
    return data


def through_both(decoder: fd.BulkDecoder, messages: list[bytes], general, bulk, gaps: list[int]) -> list:
    """Decode `messages` laid out in one buffer (with gaps between them) both ways; check they agree."""
    buf, starts, ends = bytearray(), [], []
    for data, gap in zip(messages, gaps):
        buf += bytes(gap)
        starts.append(len(buf))
        buf += data
        ends.append(len(buf))
    rows = decoder.decode(np.frombuffer(bytes(buf), np.uint8), np.array(starts, np.intp), np.array(ends, np.intp))
    assert len(rows) == len(messages)
    for data, row in zip(messages, rows):
        want = general(data)
        if row is not None:
            assert want != "refused", data.hex()
            assert bulk(row) == want, data.hex()
    return rows


def joint_message(t: int, values: np.ndarray, command: bool) -> tuple[bytes, bytes]:
    """(template-encoded, library-serialized) joint states (command: positions only)."""
    enc = JointStatesEncoder(JOINTS, position_only=command)
    data = enc.encode(t, values[0]) if command else enc.encode(t, values[0], values[1], values[2])
    lib = JointStates()
    lib.timestamp.seconds, lib.timestamp.nanos = divmod(t, 10**9)
    for k, name in enumerate(JOINTS):
        if command:
            lib.joints.add(name=name, position=values[0, k])
        else:
            lib.joints.add(name=name, position=values[0, k], velocity=values[1, k], effort=values[2, k])
    return data, lib.SerializeToString()


@settings(max_examples=150, deadline=None)
@given(command=st.booleans(),
       items=st.lists(st.tuples(times, hnp.arrays(np.float64, (3, len(JOINTS)), elements=doubles), mutations,
                                st.integers(0, 9)), min_size=1, max_size=6))
def test_joint_messages_decode_alike_both_ways(command, items):
    decoder = fd.BulkDecoder(S.TOPIC_JOINT_COMMAND if command else S.TOPIC_JOINT_STATES, JOINTS, MARKERS)
    messages = [mutate(*joint_message(t, v, command), how) for t, v, how, _ in items]
    rows = through_both(decoder, messages, general_joints, bulk_joints, [g for *_, g in items])
    for (_, _, how, _), row in zip(items, rows):
        if how[0] == "none":  # the recorder's own messages take the fast path
            assert row is not None


@settings(max_examples=150, deadline=None)
@given(items=st.lists(st.tuples(times, st.integers(0, 2**40), hnp.arrays(np.float64, (len(MARKERS), 8),
                                                                          elements=doubles),
                                hnp.arrays(np.bool_, (2, len(MARKERS))), mutations, st.integers(0, 9)),
                      min_size=1, max_size=6))
def test_marker_messages_decode_alike_both_ways(items):
    decoder = fd.BulkDecoder(S.TOPIC_MARKERS, JOINTS, MARKERS)
    enc = MarkerObservationsEncoder(MARKERS, S.FRAME_TORSO)
    messages = []
    for t, frame, v, flags, how, _ in items:
        data = enc.encode(t, frame, flags[0], flags[1], v[:, :2], v[:, 2:5], v[:, 5:])
        lib = S.MarkerObservations(frame_id=S.FRAME_TORSO, frame=frame)
        lib.timestamp.seconds, lib.timestamp.nanos = divmod(t, 10**9)
        for k, mid in enumerate(MARKERS):
            lib.markers.add(id=mid, detected=bool(flags[0, k]), in_image=bool(flags[1, k]), u=v[k, 0], v=v[k, 1],
                            x=v[k, 2], y=v[k, 3], z=v[k, 4], x_true=v[k, 5], y_true=v[k, 6], z_true=v[k, 7])
        messages.append(mutate(data, lib.SerializeToString(), how))
    rows = through_both(decoder, messages, general_markers, bulk_markers, [it[-1] for it in items])
    for it, row in zip(items, rows):
        if it[4][0] == "none":
            assert row is not None


def test_an_empty_command_is_no_joints_and_other_names_are_left_to_the_general_decoder():
    decoder = fd.BulkDecoder(S.TOPIC_JOINT_COMMAND, JOINTS, MARKERS)
    other = JointStatesEncoder(("HeadYaw", "LShoulderPitch", "LElbowRolX"), position_only=True).encode(5, np.ones(3))
    empty = JointStatesEncoder.empty(123_456_789_000)
    rows = through_both(decoder, [empty, other], general_joints, bulk_joints, [0, 0])
    assert rows[0] is not None and rows[0].batch.names == () and rows[1] is None


@settings(max_examples=60, deadline=None)
@given(raw=st.binary(min_size=0, max_size=300))
def test_random_bytes_are_never_taken_unless_they_decode_alike(raw):
    for topic, general, bulk in ((S.TOPIC_JOINT_STATES, general_joints, bulk_joints),
                                 (S.TOPIC_MARKERS, general_markers, bulk_markers)):
        through_both(fd.BulkDecoder(topic, JOINTS, MARKERS), [raw], general, bulk, [0])


def test_runs_of_rows_and_protobuf_messages_gather_in_order():
    decoder = fd.BulkDecoder(S.TOPIC_JOINT_STATES, JOINTS, MARKERS)
    rng = np.random.default_rng(0)
    values = rng.normal(size=(4, 3, 3))
    msgs = [joint_message(i, values[i], False)[0] for i in range(4)]
    rows = decoder.decode(np.frombuffer(b"".join(msgs), np.uint8),
                          np.cumsum([0] + [len(m) for m in msgs[:-1]]).astype(np.intp),
                          np.cumsum([len(m) for m in msgs]).astype(np.intp))
    mixed = [rows[0], rows[1], JointStates.FromString(msgs[2]).joints, rows[3]]
    got = fd.joint_values(mixed, "velocity", 3)
    np.testing.assert_array_equal(got, values[:, 1])


# -- /tf: the layout is learnt from the first message (the session record does not list the transforms) ---------
FRAMES = (("torso", "LShoulder"), ("LShoulder", "l_wrist"), ("world", "teacher_hand"))


def general_tf(data: bytes) -> object:
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

    try:
        msg = FrameTransforms.FromString(data)
    except DecodeError:
        return "refused"
    trs = list(msg.transforms)
    return (tuple(t.child_frame_id for t in trs), bits([(t.translation.x, t.translation.y, t.translation.z)
                                                         for t in trs]),
            bits([(t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z) for t in trs]))


def bulk_tf(row: fd.Row) -> object:
    b, i = row.batch, row.index
    assert isinstance(b, fd.TfBatch)
    return b.children, bits(b.trans[i]), bits(b.quat[i])


def tf_message(t: int, v: np.ndarray) -> tuple[bytes, bytes]:
    """(template-encoded, library-serialized) transforms of FRAMES (v: (F, 7) translation, wxyz)."""
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

    data = FrameTransformsEncoder(FRAMES).encode(t, v[:, :3], v[:, 3:])
    lib = FrameTransforms()
    for (parent, child), row in zip(FRAMES, v):
        tr = lib.transforms.add(parent_frame_id=parent, child_frame_id=child)
        tr.timestamp.seconds, tr.timestamp.nanos = divmod(t, 10**9)
        tr.translation.x, tr.translation.y, tr.translation.z = row[:3]
        tr.rotation.w, tr.rotation.x, tr.rotation.y, tr.rotation.z = row[3:]
    return data, lib.SerializeToString()


@settings(max_examples=150, deadline=None)
@given(items=st.lists(st.tuples(times, hnp.arrays(np.float64, (len(FRAMES), 7), elements=doubles), mutations,
                                st.integers(0, 9)), min_size=1, max_size=6),
       first=st.sampled_from(["template", "library", "damaged"]))
def test_tf_messages_decode_alike_both_ways(items, first):
    """Whatever message the layout is learnt from (ours, the library's, a damaged one), a message is taken only
    when the protobuf decoder reads the same numbers from it; ours are taken once a message of ours was seen."""
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

    decoder = fd.TfBulkDecoder(FrameTransforms.FromString)
    t0, v0, _, _ = items[0]
    lead = {"template": tf_message(t0, v0)[0], "library": tf_message(t0, v0)[1],
            "damaged": tf_message(t0, v0)[0][:-3]}[first]
    through_both(decoder, [lead], general_tf, bulk_tf, [0])
    messages = [mutate(*tf_message(t, v), how) for t, v, how, _ in items]
    rows = through_both(decoder, messages, general_tf, bulk_tf, [g for *_, g in items])
    if first != "damaged":  # the frames were learnt: the recorder's own messages take the fast path
        for (_, _, how, _), row in zip(items, rows):
            if how[0] == "none":
                assert row is not None


@settings(max_examples=60, deadline=None)
@given(raw=st.binary(min_size=0, max_size=300))
def test_random_tf_bytes_are_never_taken_unless_they_decode_alike(raw):
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

    decoder = fd.TfBulkDecoder(FrameTransforms.FromString)
    through_both(decoder, [tf_message(5, np.ones((len(FRAMES), 7)))[0]], general_tf, bulk_tf, [0])  # (learnt)
    through_both(decoder, [raw], general_tf, bulk_tf, [0])
