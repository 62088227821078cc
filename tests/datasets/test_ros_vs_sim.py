"""Issue 19's check: a pair trained on an imported ROS 2 bag reaches the forward error (within 10 %) of one
trained on the same trajectory recorded by our simulator.

Our simulator babbles the two-link arm of a URDF (`record babble --robot-file`); its recorded joint positions and
effector estimates are then written as a ROS 2 bag the way a real robot's driver would publish them: JointState
at the frames' times with 5 % of the messages dropped (seeded), the hand as a PoseStamped in base_link (absent
where the simulator's camera did not see it), header stamps 3 ms before the log times. The import resamples them
onto the same 25 Hz grid; a dropped sample is interpolated."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import rosbag_factory as rf  # noqa: E402

MAPPING = """
[joint_states]
topic = "/joint_states"
[effector]
pose_topic = "/hand_pose"
base = "base_link"
[robot]
name = "twolink"
urdf = "arm.urdf"
[resample]
fps = 25
gap = 0.1
"""


def _bag_of(ds, path: Path, seed: int) -> Path:
    """The dataset's one session as a ROS 2 bag (see the module docstring)."""
    from mcap_ros2.writer import Writer

    rng = np.random.default_rng(seed)
    sid = ds.session_ids[0]
    f = ds.frames(sid, ["t", "frame", "twolink_joint_position"]).sort_by("frame").to_pydict()
    mk = ds.markers(sid).sort_by("frame").to_pydict()
    keep = rng.random(len(f["t"])) >= 0.05
    keep[0] = keep[-1] = True
    with open(path, "wb") as fh:
        w = Writer(fh)
        js = w.register_msgdef("sensor_msgs/msg/JointState", rf.JOINT_STATE)
        ps = w.register_msgdef("geometry_msgs/msg/PoseStamped", rf.POSE_STAMPED)
        for i, t in enumerate(f["t"]):
            ns = rf.T0 + int(t)
            head = {"stamp": rf._stamp(ns), "frame_id": "base_link"}
            if keep[i]:
                q = f["twolink_joint_position"][i]
                w.write_message("/joint_states", js, {"header": head, "name": ["joint2", "joint1"],
                                                      "position": [q[1], q[0]], "velocity": [], "effort": []},
                                log_time=ns + 3_000_000)
            if mk["detected"][i]:
                x = mk["xyz"][i]
                w.write_message("/hand_pose", ps, {"header": head, "pose": {
                    "position": dict(zip("xyz", x)), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}},
                    log_time=ns + 3_000_000)
        w.finish()
    return path


def test_a_pair_trained_on_the_import_matches_one_trained_on_the_simulator(tmp_path):
    from sensorimotor.datasets import ConvertConfig, convert, open_dataset
    from sensorimotor.recorder.loop.session import BabbleConfig, record_session
    from sensorimotor.training.jobs import JobConfig, run_job

    (tmp_path / "arm.urdf").write_text(rf.URDF_SIM)
    log = tmp_path / "sim.mcap"
    record_session(BabbleConfig(robot_file=str(tmp_path / "arm.urdf"), effector_link="link2", duration=40,
                                seed=0), log)
    assert convert(ConvertConfig((log,), tmp_path / "sim")).files[0].status == "added"
    sim = open_dataset(tmp_path / "sim")
    bag = _bag_of(sim, tmp_path / "arm.mcap", seed=1)
    (tmp_path / "map.toml").write_text(MAPPING)
    rep = convert(ConvertConfig((bag,), tmp_path / "imported", mapping=tmp_path / "map.toml"))
    assert rep.files[0].status == "added", rep.files[0].reason
    imp = open_dataset(tmp_path / "imported")
    assert imp.session_row(imp.session_ids[0])["frames"] == sim.session_row(sim.session_ids[0])["frames"]
    errors = []
    for name in ("sim", "imported"):
        r = run_job(JobConfig(dataset=str(tmp_path / name), state="hand_xyz", motor="robot_joints", history=0,
                              split="time"), tmp_path / f"pair-{name}")
        assert r.error is None, r.error
        errors.append(r.metrics["forward"]["mean"])
    assert errors[0] > 0 and abs(errors[1] - errors[0]) <= 0.10 * errors[0], errors
    # `evaluate` reads the imported pair back: on the imported dataset's held-out part it gives the training
    # report's error; it also scores it on the simulator's dataset (all of it: not the dataset it was trained on)
    import json

    from typer.testing import CliRunner

    from sensorimotor.cli import app

    got = []
    for name in ("imported", "sim"):
        res = CliRunner().invoke(app, ["evaluate", str(tmp_path / "pair-imported"), str(tmp_path / name), "--json"])
        assert res.exit_code == 0, res.output
        got.append(json.loads(res.output)["forward"]["mean"])
    assert got[0] == pytest.approx(errors[1], rel=1e-9)
    assert 0 < got[1] < got[0]  # mostly frames it was trained on
