"""Foreign logs (issue 19): ROS 2 bags of a known trajectory, read through a mapping into the dataset."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import rosbag_factory as rf  # noqa: E402

from sensorimotor.datasets.convert import ConvertConfig, convert  # noqa: E402
from sensorimotor.datasets.ros_mapping import parse_mapping  # noqa: E402
from sensorimotor.errors import ConfigError, InputFileError  # noqa: E402


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    return rf.write_bag(tmp_path_factory.mktemp("bag") / "arm.mcap")


def _convert(bag: Path, tmp: Path, mapping: str = rf.MAPPING, name: str = "ds", **kw):
    (tmp / "map.toml").write_text(mapping)
    return convert(ConvertConfig((bag,), tmp / name, mapping=tmp / "map.toml", **kw))


def _tables(ds: Path):
    frames = pq.read_table(next((ds / "frames").glob("*/*.parquet"))).to_pydict()
    markers = pq.read_table(next((ds / "markers").glob("*/*.parquet"))).to_pydict()
    sessions = pq.read_table(ds / "sessions.parquet").to_pylist()
    return frames, markers, sessions


def test_positions_and_effector_match_the_known_trajectory(bag, tmp_path):
    rep = _convert(bag, tmp_path)
    assert [o.status for o in rep.files] == ["added"], rep.files[0].reason
    frames, markers, sessions = _tables(tmp_path / "ds")
    t = (np.asarray(frames["t"]) - rf.T0) / 1e9
    q = frames["twolink_joint_position"]
    ok = np.array([v is not None for v in q])
    # Linear interpolation's error is at most h^2/8 * max|q''| for the longest interval h interpolated over
    # (single drops make h up to ~3 intervals of 1/95 s); max|q''| = 0.6 (2 pi 0.5)^2 for joint2.
    ts = rf.joint_times(4.0, 0)
    dt = np.diff(ts)
    h = dt[dt < 0.05].max()
    bound = h ** 2 / 8 * 0.6 * (2 * np.pi * 0.5) ** 2
    err = np.abs(np.array([v for v in q if v is not None]) - rf.q_true(t[ok]))
    assert err.max() <= bound * 1.001
    assert err.max() > 0  # it did interpolate (the grid is not the sample times)
    # The effector: tf at 30 Hz, slerp + linear translation; chord error of the two links' arcs bounded by
    # (l1 + l2) * (h w)^2 / 8 with h = 1/30 s and w the largest joint speed sum (0.8*0.6pi + 0.6*pi rad/s).
    det = np.asarray(markers["detected"])
    xyz = np.array(markers["xyz"])[det]
    w = 0.8 * 2 * np.pi * 0.3 + 0.6 * 2 * np.pi * 0.5
    hbound = (rf.L1 + rf.L2) * (w / 30) ** 2 / 8
    herr = np.linalg.norm(xyz - rf.hand_true(t[det]), axis=1)
    assert herr.max() <= hbound
    assert det.all()  # tf never gaps (33 ms < the 50 ms gap bound)
    assert set(markers["marker"]) == {"tool0"}
    s = sessions[0]
    assert s["robot"] == "twolink" and s["effector"] == "tool0" and s["kind"] == "rosbag"
    assert 95 < s["fps"] < 105  # the joint states' median rate
    assert s["frames"] == len(t)


def test_gap_frames_are_marked_and_reported(bag, tmp_path):
    _convert(bag, tmp_path)
    frames, _, sessions = _tables(tmp_path / "ds")
    t = (np.asarray(frames["t"]) - rf.T0) / 1e9
    gap = np.array([v is None for v in frames["twolink_joint_position"]])
    ts = rf.joint_times(4.0, 0)
    # oracle: a grid time is a gap iff the samples around it are more than 50 ms apart
    i = np.searchsorted(ts, t, side="right")
    expect = np.array([not (ts[k - 1] == x) and (ts[min(k, len(ts) - 1)] - ts[k - 1] > 0.05) for k, x in zip(i, t)])
    assert np.array_equal(gap, expect)
    assert gap.sum() >= 15 and (t[gap] > 1.99).all() and (t[gap] < 2.21).all()
    assert frames["frame"] == list(range(len(t)))
    params = json.loads(sessions[0]["params"])
    assert params["gap_frames"] == int(gap.sum())
    js = params["topics"]["/joint_states"]
    assert 95 < js["rate_hz"] < 105 and js["gaps"] == 1 and js["messages"] == len(ts)
    assert 29.5 < params["topics"]["/tf"]["rate_hz"] < 30.5


def test_fps_log_time_and_idempotence(bag, tmp_path):
    rep = _convert(bag, tmp_path, fps=50.0)
    ts = rf.joint_times(4.0, 0)
    assert rep.files[0].frames == int(np.floor((ts[-1] - ts[0]) * 50)) + 1  # the samples' span at 50 Hz
    again = convert(ConvertConfig((bag,), tmp_path / "ds", mapping=tmp_path / "map.toml", fps=50.0))
    assert [o.status for o in again.files] == ["skipped"]
    # log time: the stamps' 4-5 ms offset shifts the grid; positions then lag the trajectory by that much
    rep = _convert(bag, tmp_path, rf.MAPPING.replace('source = "header"', 'source = "log"'), "ds_log")
    frames, _, _ = _tables(tmp_path / "ds_log")
    t = (np.asarray(frames["t"]) - rf.T0) / 1e9
    assert 0.004 <= t[0] <= 0.005


def test_a_truncated_bag_needs_recover(bag, tmp_path):
    cut = tmp_path / "cut.mcap"
    data = bag.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    rep = _convert(cut, tmp_path)
    assert rep.files[0].status == "failed" and "truncated" in rep.files[0].reason
    assert not (tmp_path / "ds").exists()  # nothing written
    rep = _convert(cut, tmp_path, recover=True)
    assert rep.files[0].status == "added" and rep.files[0].recovered
    assert 0 < rep.files[0].frames < 396


def test_a_rosbag2_folder_with_split_files(tmp_path):
    folder = tmp_path / "bag"
    folder.mkdir()
    rf.write_bag(folder / "bag_0.mcap", duration=2.0)
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
                                          "  relative_file_paths:\n    - bag_0.mcap\n  duration: {}\n")
    rep = _convert(folder, tmp_path)
    assert rep.files[0].status == "added", rep.files[0].reason
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  relative_file_paths:\n    - ../x.mcap\n")
    rep = _convert(folder, tmp_path, name="ds2")
    assert rep.files[0].status == "failed" and not (tmp_path / "ds2").exists()


def test_an_unknown_mapping_key_is_one_line_with_the_valid_keys():
    with pytest.raises(ConfigError) as e:
        parse_mapping(rf.MAPPING.replace("frame = ", "frme = "))
    assert str(e.value) == "mapping key effector.frme does not exist; valid keys of [effector]: frame, base, pose_topic, link"
    with pytest.raises(ConfigError, match="section 'efector' does not exist; valid sections: joint_states"):
        parse_mapping(rf.MAPPING.replace("[effector]", "[efector]"))


@pytest.mark.parametrize("change, message", [
    (('topic = "/joint_states"', 'topic = "/js"'), "has no topic /js (the mapping's joint states); its topics: "
                                                   "/joint_states (sensor_msgs/msg/JointState)"),
    (('frame = "tool0"', 'frame = "hand"'), "the tf chain from 'base_link' to the effector 'hand' is never "
                                            "complete"),
    (('topic = "/joint_states"', 'topic = "/joint_states"\njoints = ["joint1", "elbow"]'),
     "the mapping's joint(s) elbow are not in the URDF"),
])
def test_bad_mappings_are_one_line_and_write_nothing(bag, tmp_path, change, message):
    rep = _convert(bag, tmp_path, rf.MAPPING.replace(*change))
    o = rep.files[0]
    assert o.status == "failed" and message in o.reason and "\n" not in o.reason
    assert not (tmp_path / "ds").exists()


def test_huge_or_malformed_definitions_and_outside_meshes(tmp_path):
    from mcap_ros2.writer import Writer

    huge = tmp_path / "huge.mcap"
    with open(huge, "wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", rf.JOINT_STATE + "#" * (2 << 20) + "\n")
        st = w.register_msgdef("std_msgs/msg/String", rf.STRING)
        w.write_message("/robot_description", st, {"data": rf.URDF}, log_time=1)
        w.write_message("/joint_states", js, {"name": [], "position": [], "velocity": [], "effort": []}, log_time=1)
        w.finish()
    rep = _convert(huge, tmp_path)
    assert "over the limit of 1,048,576 bytes" in rep.files[0].reason
    bad = tmp_path / "bad.mcap"
    from mcap.writer import Writer as McapWriter

    with open(bad, "wb") as f:
        w = McapWriter(f)
        w.start("ros2", "test")
        did = w.register_schema("std_msgs/msg/String", "ros2msg", rf.STRING.encode())
        from mcap_ros2._dynamic import serialize_dynamic

        enc = serialize_dynamic("std_msgs/msg/String", rf.STRING)["std_msgs/msg/String"]
        w.add_message(w.register_channel("/robot_description", "cdr", did), 1, enc({"data": rf.URDF}), 1)
        sid = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", b"no_such/Type header\nfloat64[ x\n")
        cid = w.register_channel("/joint_states", "cdr", sid)
        w.add_message(cid, 1, b"\0\1\0\0", 1)
        w.finish()
    rep = _convert(bad, tmp_path, name="ds2")
    # a definition mcap_ros2 cannot parse, or (it parses leniently) messages it cannot decode: one line, the topic
    reason = rep.files[0].reason
    assert "/joint_states" in reason and "cannot be" in reason and "\n" not in reason
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(rf.URDF.replace('<link name="link1"/>', '<link name="link1"><visual><geometry><mesh '
                                    'filename="../../etc/passwd.stl"/></geometry></visual></link>'))
    rep = _convert(rf.write_bag(tmp_path / "b.mcap", 1.0), tmp_path,
                   rf.MAPPING.replace('description_topic = "/robot_description"', 'urdf = "arm.urdf"'), "ds3")
    assert "points outside the URDF's folder" in rep.files[0].reason
    assert not any((tmp_path / n).exists() for n in ("ds", "ds2", "ds3"))


def test_import_mapping_gives_a_working_mapping(bag, tmp_path):
    from sensorimotor.datasets.ros_template import starting_mapping

    text = starting_mapping([bag])
    m = parse_mapping(text)
    assert (m.joint_states, m.effector_frame, m.effector_base, m.description_topic) == \
        ("/joint_states", "tool0", "base_link", "/robot_description")
    rep = _convert(bag, tmp_path, text)
    assert rep.files[0].status == "added"
    none = tmp_path / "none.mcap"
    from mcap_ros2.writer import Writer

    with open(none, "wb") as f:
        w = Writer(f)
        st = w.register_msgdef("std_msgs/msg/String", rf.STRING)
        w.write_message("/chatter", st, {"data": "hi"}, log_time=1)
        w.finish()
    with pytest.raises(InputFileError, match=r"no joint states .*; its topics: /chatter \(std_msgs/msg/String\)"):
        starting_mapping([none])


OWN_LOG_MAPPING = """
[joint_states]
topic = "/robot/joint_states"   # foxglove.JointStates (protobuf)
[joint_commands]
topic = "/robot/joint_command"
[transforms]
topics = ["/tf"]                # foxglove.FrameTransforms
[effector]
frame = "LHand"
base = "torso"
[robot]
name = "nao"
description_topic = "/robot_description"
[time]
source = "log"
[session]
arm = "left"
"""


def test_our_own_log_read_as_foreign_gives_the_same_frames(record, tmp_path):
    """A Foxglove-protobuf MCAP (our session log) through a mapping: the same times and joint positions as
    `convert` without a mapping (its rate is the joint states' median rate = the session's fps)."""
    log = record(duration=2.0)
    native = convert(ConvertConfig((log,), tmp_path / "native"))
    assert native.files[0].status == "added"
    rep = _convert(log, tmp_path, OWN_LOG_MAPPING, "foreign")
    assert rep.files[0].status == "added", rep.files[0].reason
    fa, _, sa = _tables(tmp_path / "native")
    fb, mb, sb = _tables(tmp_path / "foreign")
    ja = json.loads((tmp_path / "native" / "dataset.json").read_text())["robots"]["nao"]["joints"]
    jb = json.loads((tmp_path / "foreign" / "dataset.json").read_text())["robots"]["nao"]["joints"]
    assert sorted(ja) == sorted(jb)
    assert fa["t"] == fb["t"] and fa["frame"] == fb["frame"]
    qa = np.array(fa["joint_position"])[:, [ja.index(n) for n in jb]]
    np.testing.assert_allclose(np.array(fb["joint_position"]), qa, atol=1e-12)
    assert sb[0]["fps"] == pytest.approx(sa[0]["fps"])
    assert all(mb["detected"])  # the hand from /tf at every frame
    np.testing.assert_allclose(np.array(fb["joint_command"]),
                               np.array(fa["joint_command"])[:, [ja.index(n) for n in jb]], atol=1e-12)
    # a pair trained on the import reaches the forward error of one trained on the same recording converted
    # as our own log (within 10 %; the frames are the same, so it is the same error)
    from sensorimotor.training.jobs import JobConfig, run_job

    errors = []
    for name in ("native", "foreign"):
        r = run_job(JobConfig(dataset=str(tmp_path / name), state="arm_joints", motor="arm_targets", split="time"),
                    tmp_path / f"pair-{name}")
        assert r.error is None, r.error
        errors.append(r.metrics["forward"]["mean"])
    assert errors[0] > 0 and abs(errors[1] - errors[0]) <= 0.10 * errors[0]


def test_a_bag_written_by_rosbags(tmp_path):
    """A rosbag2 folder written by another library (`rosbags`, pure Python, its own CDR serializer and message
    definitions): import-mapping finds its parts and convert reads the joint positions exactly."""
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from sensorimotor.datasets.ros_template import starting_mapping

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    folder = tmp_path / "rb"
    times = np.arange(0, 1.0, 0.01)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(rf.URDF)
    with Writer(folder, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        js = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        tf = w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=ts)
        for t in times:
            ns = rf.T0 + int(round(t * 1e9))
            q = rf.q_true(np.array([t]))[0]
            head = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9,
                                                                                  nanosec=ns % 10**9), frame_id="")
            msg = T["sensor_msgs/msg/JointState"](header=head, name=["joint1", "joint2"], position=q,
                                                  velocity=np.zeros(2), effort=np.zeros(2))
            w.write(js, ns, ts.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
            trs = []
            for parent, child, xyz, yaw in (("base_link", "link1", (0, 0, rf.H), q[0]),
                                            ("link1", "tool0", (rf.L1, 0, 0), q[1])):
                h = T["std_msgs/msg/Header"](stamp=head.stamp, frame_id=parent)
                tr = T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=np.sin(yaw / 2), w=np.cos(yaw / 2)))
                trs.append(T["geometry_msgs/msg/TransformStamped"](header=h, child_frame_id=child, transform=tr))
            w.write(tf, ns, ts.serialize_cdr(T["tf2_msgs/msg/TFMessage"](transforms=trs), "tf2_msgs/msg/TFMessage"))
    text = starting_mapping([folder])
    assert 'topic = "/joint_states"' in text and 'frame = "tool0"' in text and 'urdf = "ROBOT.urdf"' in text
    rep = _convert(folder, tmp_path, text.replace("ROBOT.urdf", "arm.urdf"))
    assert rep.files[0].status == "added", rep.files[0].reason
    frames, markers, _ = _tables(tmp_path / "ds")
    t = (np.asarray(frames["t"]) - rf.T0) / 1e9
    np.testing.assert_allclose(np.array(frames["robot_joint_position"]), rf.q_true(t), atol=1e-6)
    assert len(t) == len(times)


def test_the_effector_from_a_pose_stamped_topic(tmp_path):
    bag = rf.write_bag(tmp_path / "pose.mcap", 2.0, gap=None, pose=True)
    mapping = rf.MAPPING.replace('frame = "tool0"\nbase = "base_link"', 'pose_topic = "/hand_pose"')
    rep = _convert(bag, tmp_path, mapping)
    assert rep.files[0].status == "added", rep.files[0].reason
    frames, markers, sessions = _tables(tmp_path / "ds")
    t = (np.asarray(frames["t"]) - rf.T0) / 1e9
    assert set(markers["marker"]) == {"effector"} and sessions[0]["effector"] == "effector"
    # linear interpolation of the hand's 30 Hz positions: the chord error of its arcs (as for tf, without slerp)
    w = 0.8 * 2 * np.pi * 0.3 + 0.6 * 2 * np.pi * 0.5
    err = np.linalg.norm(np.array(markers["xyz"]) - rf.hand_true(t), axis=1)
    assert err.max() <= (rf.L1 + rf.L2) * (w / 30) ** 2 / 8 and all(markers["detected"])


def test_constant_header_stamps_say_to_use_log_time(tmp_path):
    from mcap_ros2.writer import Writer

    bag = tmp_path / "zero.mcap"
    with open(bag, "wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", rf.JOINT_STATE)
        st = w.register_msgdef("std_msgs/msg/String", rf.STRING)
        w.write_message("/robot_description", st, {"data": rf.URDF}, log_time=1)
        for i in range(5):
            w.write_message("/joint_states", js, {"name": ["joint1", "joint2"], "position": [0.1 * i, 0.0],
                                                  "velocity": [], "effort": []}, log_time=10_000_000 * (i + 1))
        w.finish()
    mapping = rf.MAPPING.replace('[effector]\nframe = "tool0"\nbase = "base_link"\n', "")
    rep = _convert(bag, tmp_path, mapping)
    assert "has the same time 0 ns" in rep.files[0].reason and 'time.source = "log"' in rep.files[0].reason
    rep = _convert(bag, tmp_path, mapping.replace('source = "header"', 'source = "log"'))
    frames, _, sessions = _tables(tmp_path / "ds")
    assert sessions[0]["fps"] == pytest.approx(100.0)
    np.testing.assert_allclose(np.array(frames["twolink_joint_position"])[:, 0], [0, 0.1, 0.2, 0.3, 0.4])


def test_each_file_decodes_with_its_own_definitions(bag, tmp_path):
    """Schema ids are per file: a second bag whose ids name other types decodes with its own definitions."""
    from mcap_ros2.writer import Writer

    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        st = w.register_msgdef("std_msgs/msg/String", rf.STRING)  # id 1: JointState's id in `bag`
        js = w.register_msgdef("sensor_msgs/msg/JointState", rf.JOINT_STATE)
        w.write_message("/robot_description", st, {"data": rf.URDF}, log_time=1)
        for i in range(5):
            ns = rf.T0 + 10_000_000 * i
            w.write_message("/joint_states", js, {"header": {"stamp": rf._stamp(ns), "frame_id": ""},
                                                  "name": ["joint1", "joint2"], "position": [0.1 * i, 0.0],
                                                  "velocity": [], "effort": []}, log_time=ns)
        w.finish()
    (tmp_path / "map.toml").write_text(rf.MAPPING.replace('[effector]\nframe = "tool0"\nbase = "base_link"\n', ""))
    rep = convert(ConvertConfig((bag, other), tmp_path / "ds", mapping=tmp_path / "map.toml"))
    assert [o.status for o in rep.files] == ["added", "added"], [o.reason for o in rep.files]


def test_joint_commands_are_held_until_the_next(tmp_path):
    bag = rf.write_bag(tmp_path / "cmd.mcap", 1.0, gap=None, command=True)
    rep = _convert(bag, tmp_path, rf.MAPPING + '[joint_commands]\ntopic = "/joint_command"\n')
    assert rep.files[0].status == "added", rep.files[0].reason
    frames, _, _ = _tables(tmp_path / "ds")
    t = (np.asarray(frames["t"]) - rf.T0) / 1e9
    sent = np.arange(0, 1.0 + 1e-9, 1 / 30)
    # oracle: the last command sent at or before each frame time
    last = sent[np.searchsorted(sent, t + 1e-12, side="right") - 1]
    np.testing.assert_allclose(np.array(frames["twolink_joint_command"]), rf.q_true(last + 0.02), atol=1e-12)


def test_the_cli_path_and_its_one_line_errors(bag, tmp_path):
    from typer.testing import CliRunner

    from sensorimotor.cli import app

    run = CliRunner().invoke
    m = tmp_path / "m.toml"
    res = run(app, ["import-mapping", str(bag), "-o", str(m)])
    assert res.exit_code == 0 and m.is_file(), res.output
    res = run(app, ["import-mapping", str(bag), "-o", str(m)])
    assert res.exit_code == 2 and "pass --force" in res.output
    res = run(app, ["inspect", str(bag), "--mapping", str(m), "--json"])
    assert res.exit_code == 0, res.output
    report = json.loads(res.output)
    assert report["gap_frames"] > 0 and 95 < report["topics"]["/joint_states"]["rate_hz"] < 105
    res = run(app, ["convert", str(bag), "-o", str(tmp_path / "ds"), "--mapping", str(m), "-q"])
    assert res.exit_code == 0 and (tmp_path / "ds" / "dataset.json").is_file(), res.output
    bad = tmp_path / "bad.toml"
    bad.write_text(m.read_text().replace("[resample]", "[resampling]"))
    res = run(app, ["convert", str(bag), "-o", str(tmp_path / "ds2"), "--mapping", str(bad)])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1 and "section 'resampling' does not exist" in lines[0]
    assert not (tmp_path / "ds2").exists()


def test_the_effector_by_forward_kinematics_of_the_urdf(tmp_path):
    bag = rf.write_bag(tmp_path / "fk.mcap", 2.0)
    mapping = rf.MAPPING.replace('frame = "tool0"', 'link = "tool0"')
    rep = _convert(bag, tmp_path, mapping)
    assert rep.files[0].status == "added", rep.files[0].reason
    frames, markers, _ = _tables(tmp_path / "ds")
    q = frames["twolink_joint_position"]
    ok = np.array([v is not None for v in q])
    det = np.asarray(markers["detected"])
    assert np.array_equal(det, ok)  # the hand gaps where the joints do
    t = (np.asarray(frames["t"]) - rf.T0) / 1e9
    qv = np.array([v for v in q if v is not None])
    # oracle: the arm's closed-form kinematics of the stored joint positions
    a = qv[:, 0] + qv[:, 1]
    expect = np.column_stack([rf.L1 * np.cos(qv[:, 0]) + rf.L2 * np.cos(a), rf.L1 * np.sin(qv[:, 0]) +
                              rf.L2 * np.sin(a), np.full(len(a), rf.H)])
    np.testing.assert_allclose(np.array(markers["xyz"])[det], expect, atol=1e-12)
    assert np.abs(np.array(markers["xyz"])[det] - rf.hand_true(t[ok])).max() < 1e-3
    rep = _convert(bag, tmp_path, mapping.replace('link = "tool0"', 'link = "nowhere"'), "ds2")
    assert "no chain from 'base_link' to the effector link 'nowhere'" in rep.files[0].reason


def test_json_joint_states(tmp_path):
    """A Foxglove JSON channel (foxglove.JointStates shape) with the URDF from a file."""
    from mcap.writer import Writer as McapWriter

    bag = tmp_path / "json.mcap"
    with open(bag, "wb") as f:
        w = McapWriter(f)
        w.start("", "test")
        sid = w.register_schema("foxglove.JointStates", "jsonschema", b'{"type": "object"}')
        cid = w.register_channel("/joints", "json", sid)
        for i in range(11):
            msg = {"joints": [{"name": "joint2", "position": -0.05 * i}, {"name": "joint1", "position": 0.1 * i}]}
            w.add_message(cid, 20_000_000 * i, json.dumps(msg).encode(), 20_000_000 * i)
        w.finish()
    (tmp_path / "arm.urdf").write_text(rf.URDF)
    mapping = ('[joint_states]\ntopic = "/joints"\n[robot]\nname = "twolink"\nurdf = "arm.urdf"\n'
               '[time]\nsource = "log"\n[resample]\nfps = 100\n')
    rep = _convert(bag, tmp_path, mapping)
    assert rep.files[0].status == "added", rep.files[0].reason
    frames, _, sessions = _tables(tmp_path / "ds")
    q = np.array(frames["twolink_joint_position"])
    assert len(q) == 21 and sessions[0]["fps"] == 100.0
    np.testing.assert_allclose(q[:, 0], 0.05 * np.arange(21), atol=1e-12)  # halfway samples interpolated
    np.testing.assert_allclose(q[:, 1], -0.025 * np.arange(21), atol=1e-12)
