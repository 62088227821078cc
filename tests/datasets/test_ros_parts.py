"""Foreign logs (issue 19), the optional parts: object frames, segment labels (topic or CSV), joint commands of
JointTrajectory / Float64MultiArray (bags written by `rosbags`), the PoseStamped effector's frame, and the
bad-input lines not covered in test_ros_import.py."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import rosbag_factory as rf  # noqa: E402

from sensorimotor.datasets.convert import ConvertConfig, convert  # noqa: E402

LABELS = ((0.5, "reach:cup"), (1.5, ""), (2.5, "wave"))


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    return rf.write_bag(tmp_path_factory.mktemp("bag") / "arm.mcap", duration=3.0, gap=None, objects=True,
                        labels=LABELS)


def _convert(bag: Path, tmp: Path, mapping: str = rf.MAPPING, name: str = "ds", **kw):
    (tmp / "map.toml").write_text(mapping)
    return convert(ConvertConfig((bag,), tmp / name, mapping=tmp / "map.toml", **kw))


def _one_line_nothing_written(rep, tmp: Path, message: str, name: str = "ds") -> None:
    o = rep.files[0]
    assert o.status == "failed" and message in (o.reason or ""), o.reason
    assert "\n" not in o.reason and not (tmp / name).exists()


def _frames(ds: Path) -> dict:
    return pq.read_table(next((ds / "frames").glob("*/*.parquet"))).to_pydict()


def test_object_frames_become_markers(bag, tmp_path):
    rep = _convert(bag, tmp_path, rf.MAPPING + '[objects]\nframes = ["cup", "shelf"]\n')
    assert rep.files[0].status == "added", rep.files[0].reason
    from sensorimotor.datasets import open_dataset

    ds = open_dataset(tmp_path / "ds")
    sid = ds.session_ids[0]
    assert ds.session_row(sid)["markers"] == ["tool0", "cup", "shelf"]
    t = (np.asarray(_frames(tmp_path / "ds")["t"]) - rf.T0) / 1e9
    mk = ds.markers(sid).to_pydict()
    by = {name: (np.array([f for f, m in zip(mk["frame"], mk["marker"]) if m == name]),
                 np.array([x for x, m in zip(mk["xyz"], mk["marker"]) if m == name]),
                 np.array([d for d, m in zip(mk["detected"], mk["marker"]) if m == name])) for name in ("cup", "shelf")}
    frame, xyz, det = by["cup"]
    assert list(frame) == list(range(len(t)))
    last_tf = np.arange(0, 3.0 + 1e-9, 1 / 30)[-1]
    assert np.array_equal(det, t <= last_tf + 1e-9)  # detected while /tf covers the frame
    np.testing.assert_allclose(xyz[det], rf.cup_true(t[det]), atol=1e-9)  # linear motion: interpolation exact
    frame, xyz, det = by["shelf"]
    assert det.all()
    np.testing.assert_allclose(xyz, np.tile(rf.SHELF, (len(t), 1)), atol=1e-12)  # the static transform


def test_objects_without_a_complete_chain_are_one_line(bag, tmp_path):
    rep = _convert(bag, tmp_path, rf.MAPPING + '[objects]\nframes = ["mug"]\n')
    _one_line_nothing_written(rep, tmp_path, "the tf chain from 'base_link' to the object 'mug' is never complete")


def _expected(t: np.ndarray, spans: list[tuple[float, float, str, str | None]]) -> list:
    """Oracle: per frame (action, target) of the span holding its time, else (None, None)."""
    out = []
    for x in t:
        hit = [(a, g) for s, e, a, g in spans if s <= x + 1e-12 < e]
        out.append(hit[0] if hit else (None, None))
    return out


def test_segment_labels_from_a_string_topic(bag, tmp_path):
    rep = _convert(bag, tmp_path, rf.MAPPING + '[segments]\ntopic = "/label"\n')
    assert rep.files[0].status == "added", rep.files[0].reason
    from sensorimotor.datasets import open_dataset

    ds = open_dataset(tmp_path / "ds")
    f = _frames(tmp_path / "ds")
    t = (np.asarray(f["t"]) - rf.T0) / 1e9
    expect = _expected(t, [(0.5, 1.5, "reach", "cup"), (2.5, np.inf, "wave", None)])
    assert list(zip(f["action"], f["target"])) == expect
    segs = ds.segments.to_pylist()
    assert [(s["segment"], s["action"], s["target"]) for s in segs] == [(0, "reach", "cup"), (1, "wave", None)]
    assert segs[0]["start_frame"] == int(np.argmax(t >= 0.5)) and segs[0]["end_frame"] == int(np.argmax(t >= 1.5))
    assert segs[1]["end_frame"] == len(t)
    assert f["segment"][segs[0]["start_frame"]] == 0 and f["segment"][0] is None
    sel = ds.select("action = 'reach'")[ds.session_ids[0]]  # the labels filter like our own logs'
    assert list(sel) == list(range(segs[0]["start_frame"], segs[0]["end_frame"]))


def test_segment_labels_from_a_csv(bag, tmp_path):
    (tmp_path / "labels.csv").write_text("start,end,action,target,episode\n0.2,0.8,reach,cup,1\n1.0,1.6,push,,2\n")
    rep = _convert(bag, tmp_path, rf.MAPPING + '[segments]\ncsv = "labels.csv"\n')
    assert rep.files[0].status == "added", rep.files[0].reason
    f = _frames(tmp_path / "ds")
    t = (np.asarray(f["t"]) - f["t"][0]) / 1e9
    assert list(zip(f["action"], f["target"])) == _expected(t, [(0.2, 0.8, "reach", "cup"), (1.0, 1.6, "push", None)])
    assert {e for e, a in zip(f["episode"], f["action"]) if a == "push"} == {2}


@pytest.mark.parametrize("text, message", [
    ("start,end,action\n0.2,0.8,reach\n0.5,1.0,push\n", "the ranges of lines 2 and 3 overlap"),
    ("begin,end,action\n0.2,0.8,reach\n", "it needs start,end,action and may add target,episode"),
    ("start,end,action\n0.2,x,reach\n", "line 2: start/end must be numbers"),
    ("start,end,action\n0.8,0.2,reach\n", "line 2: end 0.2 s must be after start 0.8 s"),
])
def test_a_bad_segments_csv_is_one_line(bag, tmp_path, text, message):
    (tmp_path / "labels.csv").write_text(text)
    rep = _convert(bag, tmp_path, rf.MAPPING + '[segments]\ncsv = "labels.csv"\n')
    _one_line_nothing_written(rep, tmp_path, message)


@pytest.fixture(scope="module")
def rosbags_bag(tmp_path_factory) -> Path:
    pytest.importorskip("rosbags")
    root = tmp_path_factory.mktemp("rosbags")
    (root / "arm.urdf").write_text(rf.URDF)
    return rf.write_rosbags(root / "rb", 1.0, commands=True, pose_frame="base_link")


ROSBAGS_MAPPING = rf.MAPPING.replace('description_topic = "/robot_description"', 'urdf = "../arm.urdf"')


@pytest.mark.parametrize("topic", ["/cmd_traj", "/cmd_array"])
def test_commands_of_joint_trajectory_and_float64_multi_array(rosbags_bag, tmp_path, topic):
    mapping = ROSBAGS_MAPPING.replace("../arm.urdf", str(rosbags_bag.parent / "arm.urdf"))
    rep = _convert(rosbags_bag, tmp_path, mapping + f'[joint_commands]\ntopic = "{topic}"\n')
    assert rep.files[0].status == "added", rep.files[0].reason
    f = _frames(tmp_path / "ds")
    t = (np.asarray(f["t"]) - rf.T0) / 1e9
    # oracle: messages at every 10 ms sample, so each frame holds the target sent at its own time
    np.testing.assert_allclose(np.array(f["twolink_joint_command"]), rf.q_true(t + 0.02), atol=1e-9)


def test_a_pose_stamped_effector_in_another_frame_is_refused(rosbags_bag, tmp_path):
    mapping = ROSBAGS_MAPPING.replace("../arm.urdf", str(rosbags_bag.parent / "arm.urdf"))
    pose = mapping.replace('frame = "tool0"\nbase = "base_link"', 'pose_topic = "/hand_pose"\nbase = "base_link"')
    rep = _convert(rosbags_bag, tmp_path, pose)
    assert rep.files[0].status == "added", rep.files[0].reason
    rep = _convert(rosbags_bag, tmp_path, pose.replace('base = "base_link"', 'base = "world"'), "ds2")
    _one_line_nothing_written(rep, tmp_path, "/hand_pose poses are in frame 'base_link', not the mapping's "
                                             "effector.base 'world'", "ds2")


def test_a_message_type_it_cannot_decode_is_named(tmp_path):
    from mcap.writer import Writer

    bag = tmp_path / "flat.mcap"
    with open(bag, "wb") as fh:
        w = Writer(fh)
        w.start("", "test")
        sid = w.register_schema("my_msgs/msg/Joints", "flatbuffer", b"\0" * 8)
        cid = w.register_channel("/joint_states", "flatbuffer", sid)
        w.add_message(cid, 1, b"\0" * 8, 1)
        w.finish()
    (tmp_path / "arm.urdf").write_text(rf.URDF)
    rep = _convert(bag, tmp_path, '[joint_states]\ntopic = "/joint_states"\n[robot]\nurdf = "arm.urdf"\n')
    _one_line_nothing_written(rep, tmp_path, "cannot decode /joint_states of type 'my_msgs/msg/Joints' "
                                             "(encoding 'flatbuffer')")


def test_a_tf_chain_that_never_completes_at_the_same_time(tmp_path):
    """Both edges exist, but never within the gap bound of a frame: refused (not a session of undetected hands)."""
    from mcap_ros2.writer import Writer

    bag = tmp_path / "split.mcap"
    with open(bag, "wb") as fh:
        w = Writer(fh)
        js = w.register_msgdef("sensor_msgs/msg/JointState", rf.JOINT_STATE)
        tf = w.register_msgdef("tf2_msgs/msg/TFMessage", rf.TF_MESSAGE)
        st = w.register_msgdef("std_msgs/msg/String", rf.STRING)
        w.write_message("/robot_description", st, {"data": rf.URDF}, log_time=rf.T0)
        for i in range(100):
            ns = rf.T0 + i * 10_000_000
            w.write_message("/joint_states", js, {"header": {"stamp": rf._stamp(ns), "frame_id": ""},
                                                  "name": ["joint1", "joint2"], "position": [0.0, 0.0],
                                                  "velocity": [], "effort": []}, log_time=ns)
            if i in (0, 1):  # base_link -> link1 only in the first 10 ms, link1 -> tool0 only in the last
                w.write_message("/tf", tf, {"transforms": [rf._tf(ns, "base_link", "link1", (0, 0, rf.H), 0.0)]},
                                log_time=ns)
            if i in (98, 99):
                w.write_message("/tf", tf, {"transforms": [rf._tf(ns, "link1", "tool0", (rf.L1, 0, 0), 0.0)]},
                                log_time=ns)
        w.finish()
    rep = _convert(bag, tmp_path)
    _one_line_nothing_written(rep, tmp_path, "the tf chain from 'base_link' to the effector 'tool0' is never "
                                             "complete at any frame")


@pytest.mark.parametrize("change, message", [
    (("[time]", '[objects]\nframes = ["cup", "cup"]\n[time]'), "objects.frames names 'cup' twice"),
    (("[time]", '[segments]\ntopic = "/l"\ncsv = "l.csv"\n[time]'), "segments.topic and segments.csv exclude"),
    (("[time]", "[objects]\nframes = [\"cup\"]\nbase = 3\n[time]"), "objects.base must be a non-empty string"),
])
def test_bad_optional_parts_of_a_mapping(change, message):
    from sensorimotor.datasets.ros_mapping import parse_mapping
    from sensorimotor.errors import ConfigError

    with pytest.raises(ConfigError, match=message):
        parse_mapping(rf.MAPPING.replace(*change))


def test_windows_give_the_same_session_as_one_pass(bag, tmp_path):
    """The grid is computed window by window (flat memory): windows of 7 frames (each cut between two samples, a
    gap, a label change) write the same frames and markers as one window of the whole session."""
    cmd = rf.write_bag(tmp_path / "all.mcap", duration=3.0, gap=(1.0, 1.3), objects=True, labels=LABELS,
                       command=True, pose=True)
    mapping = (rf.MAPPING + '[objects]\nframes = ["cup", "shelf"]\n[segments]\ntopic = "/label"\n'
               '[joint_commands]\ntopic = "/joint_command"\n')
    tables = []
    for name, size in (("one", 1 << 20), ("sevens", 7)):
        rep = _convert(cmd, tmp_path, mapping, name, batch_frames=size)
        assert rep.files[0].status == "added", rep.files[0].reason
        tables.append((_frames(tmp_path / name),
                       pq.read_table(next((tmp_path / name / "markers").glob("*/*.parquet"))).to_pydict()))
    (f1, m1), (f7, m7) = tables
    assert f1.keys() == f7.keys() and m1.keys() == m7.keys()
    for key in f1:
        assert f1[key] == f7[key], key
    # marker rows come window by window (each window: the effector's, then each object's): the same rows
    rows = [sorted(zip(*(m[k] for k in m)), key=lambda r: (r[2], r[1])) for m in (m1, m7)]
    assert rows[0] == rows[1] and len(rows[0]) == 3 * len(f1["t"])
    assert sum(v is None for v in f1["twolink_joint_position"]) >= 20  # the gap is in there
    assert {a for a in f1["action"]} == {None, "reach", "wave"}


def test_many_bags_fan_out_over_jobs(tmp_path):
    """`convert --jobs 2` with a mapping: three bags in two worker processes give the sessions one process does."""
    bags = [rf.write_bag(tmp_path / f"b{i}.mcap", duration=1.0, seed=i, gap=None) for i in range(3)]
    (tmp_path / "map.toml").write_text(rf.MAPPING)
    reps = {jobs: convert(ConvertConfig(tuple(bags), tmp_path / f"ds{jobs}", mapping=tmp_path / "map.toml",
                                        jobs=jobs)) for jobs in (1, 2)}
    assert [o.status for o in reps[2].files] == ["added"] * 3, [o.reason for o in reps[2].files]
    assert [(o.session, o.frames) for o in reps[2].files] == [(o.session, o.frames) for o in reps[1].files]
    assert len({o.session for o in reps[2].files}) == 3
    for o in reps[1].files:
        a = pq.read_table(tmp_path / "ds1" / "frames" / f"session={o.session}").to_pydict()
        b = pq.read_table(tmp_path / "ds2" / "frames" / f"session={o.session}").to_pydict()
        assert a == b


def test_import_mapping_offers_the_objects_and_the_label_topic(bag, tmp_path):
    from sensorimotor.datasets.ros_template import starting_mapping

    text = starting_mapping([bag])
    assert '# frames = ["cup", "shelf"]  # the other tf frames seen' in text
    assert '# topic = "/label"  # string topics seen: /label' in text
    edited = text.replace("# [objects]", "[objects]").replace("# frames =", "frames =") \
        .replace("# [segments]", "[segments]").replace('# topic = "/label"', 'topic = "/label"')
    rep = _convert(bag, tmp_path, edited)
    assert rep.files[0].status == "added", rep.files[0].reason
    from sensorimotor.datasets import open_dataset

    ds = open_dataset(tmp_path / "ds")
    assert ds.session_row(ds.session_ids[0])["markers"] == ["tool0", "cup", "shelf"]
    assert [s["action"] for s in ds.segments.to_pylist()] == ["reach", "wave"]


def test_samples_spilled_to_disk_give_the_same_session(bag, tmp_path, monkeypatch):
    """Columns of more than `BLOCK` rows go to a temp file and are read back mapped (flat memory): with blocks
    of 50 rows every stream spills, and the session is the one kept in memory."""
    from sensorimotor.datasets import ros_columns

    mapping = rf.MAPPING + '[objects]\nframes = ["cup", "shelf"]\n[segments]\ntopic = "/label"\n'
    _convert(bag, tmp_path, mapping, "memory")
    monkeypatch.setattr(ros_columns, "BLOCK", 50)
    col = ros_columns.Column(np.int64)
    for i in range(120):
        col.append(i)
    assert isinstance(col.array(), np.memmap) and list(col.array()) == list(range(120)) and col.increasing
    ros_columns.release(col.array(), 100)  # pages given back are read again from the file
    assert list(col.array()) == list(range(120))
    rep = _convert(bag, tmp_path, mapping, "disk", batch_frames=64)
    assert rep.files[0].status == "added", rep.files[0].reason
    assert _frames(tmp_path / "memory") == _frames(tmp_path / "disk")
    a, b = (pq.read_table(tmp_path / n / "sessions.parquet").to_pylist()[0] for n in ("memory", "disk"))
    assert a["params"] == b["params"] and a["frames"] == b["frames"]  # rates, jitter, gaps: the same
