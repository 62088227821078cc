"""Replay of an imported ROS 2 bag (issue 19, item 4): the robot is drawn from the URDF, its links posed by the
imported joint positions; read back from the .rrd."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "datasets"))
import rosbag_factory as rf  # noqa: E402


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    from sensorimotor.datasets import ConvertConfig, convert, open_dataset

    root = tmp_path_factory.mktemp("ros-replay")
    bag = rf.write_bag(root / "arm.mcap", duration=2.0, gap=(1.0, 1.2))
    (root / "map.toml").write_text(rf.MAPPING)
    rep = convert(ConvertConfig((bag,), root / "ds", mapping=root / "map.toml"))
    assert rep.files[0].status == "added", rep.files[0].reason
    return root / "ds", open_dataset(root / "ds")


def test_the_model_is_the_urdfs_tree_and_compiles(imported):
    import mujoco

    from sensorimotor.replay.geometry import load_model

    ds_dir, ds = imported
    sid = ds.session_ids[0]
    model = load_model(ds.model_file(sid).read_text())  # the replay's own checks (no file named) and compile
    names = [model.body(i).name for i in range(model.nbody)]
    assert names == ["world", "base_link", "link1", "link2", "tool0"]
    assert [model.joint(i).name for i in range(model.njnt)] == ["joint1", "joint2"]
    np.testing.assert_allclose(model.jnt_range, [[-1.5, 1.5], [-2, 2]])
    # oracle: the arm's closed-form kinematics at one pose against MuJoCo's of the stored model
    data = mujoco.MjData(model)
    data.qpos[:] = [0.3, -0.7]
    mujoco.mj_kinematics(model, data)
    x = rf.L1 * np.cos(0.3) + rf.L2 * np.cos(-0.4), rf.L1 * np.sin(0.3) + rf.L2 * np.sin(-0.4), rf.H
    np.testing.assert_allclose(data.xpos[names.index("tool0")], x, atol=1e-9)


def test_replay_draws_the_imported_robot(imported, rrd, tmp_path):
    from scipy.spatial.transform import Rotation

    from sensorimotor.replay.recording import ReplayConfig, replay

    ds_dir, ds = imported
    out = tmp_path / "ros.rrd"
    replay(ReplayConfig(ds_dir, out=out))
    paths = rrd.entity_paths(out)
    assert {"/world/base_link", "/world/base_link/link1", "/world/base_link/link1/link2",
            "/world/base_link/link1/link2/tool0", "/world/base_link/link1/geom_capsules"} <= paths
    frames = ds.frames(ds.session_ids[0], ["frame", "twolink_joint_position"]).to_pydict()
    q = np.array([v if v is not None else [np.nan, np.nan] for v in frames["twolink_joint_position"]])
    for entity, joint, offset in (("/world/base_link/link1", 0, (0, 0, rf.H)),
                                  ("/world/base_link/link1/link2", 1, (rf.L1, 0, 0))):
        frame, quat = rrd.column(out, entity, "Transform3D:quaternion")
        _, trans = rrd.column(out, entity, "Transform3D:translation")
        assert list(frame) == frames["frame"]
        yaw = Rotation.from_quat(np.array([v[0] for v in quat])).as_rotvec()[:, 2]
        ok = np.isfinite(q[:, joint])
        assert (~ok).sum() >= 15  # the gap frames keep the last pose
        np.testing.assert_allclose(yaw[ok], q[ok, joint], atol=1e-6)  # each link turned by its joint's angle
        np.testing.assert_allclose(np.array([v[0] for v in trans]), np.tile(offset, (len(frame), 1)), atol=1e-9)
    # the hand drawn (the imported tf's tool0) sits on the drawn robot's tool0 (URDF kinematics of the imported
    # joint positions), composed from the .rrd's own transforms
    poses = {}
    for entity in ("/world/base_link", "/world/base_link/link1", "/world/base_link/link1/link2",
                   "/world/base_link/link1/link2/tool0"):
        _, tr = rrd.column(out, entity, "Transform3D:translation")
        _, qu = rrd.column(out, entity, "Transform3D:quaternion")
        poses[entity] = (np.array([v[0] for v in tr]), Rotation.from_quat(np.array([v[0] for v in qu])))
    pos, rot = np.zeros((len(q), 3)), Rotation.identity(len(q))
    for t, r in poses.values():
        pos, rot = pos + rot.apply(t), rot * r
    frame, points = rrd.column(out, "/world/markers", "Points3D:positions")
    ok = np.isfinite(q).all(axis=1)
    drawn = {int(f): np.array(p[0]) for f, p in zip(frame, points) if len(p) == 1}
    hit = [f for f in range(len(q)) if ok[f] and f in drawn]
    assert len(hit) > 0.8 * len(q)
    np.testing.assert_allclose(np.array([drawn[f] for f in hit]), pos[hit], atol=2e-3)  # tf vs URDF: 30 Hz slerp
    assert rrd.verify(out).returncode == 0


def test_the_base_frame_is_the_models_world(tmp_path):
    """A URDF whose root ("world") holds the base link by a fixed offset: the model puts the base link at the
    world origin, where replay draws the session's positions (they are in effector.base)."""
    import mujoco

    from sensorimotor.datasets.ros_model import urdf_to_mjcf
    from sensorimotor.replay.geometry import load_model

    urdf = rf.URDF.replace('<link name="base_link"/>', '<link name="world"/><link name="base_link"/><joint '
                           'name="fix" type="fixed"><parent link="world"/><child link="base_link"/><origin '
                           'xyz="0.2 -0.1 0.7" rpy="0 0 1.0"/></joint>')
    for base, expect in (("base_link", (0, 0, 0)), (None, (0.2, -0.1, 0.7))):
        model = load_model(urdf_to_mjcf(urdf, "arm.urdf", base))
        data = mujoco.MjData(model)
        data.qpos[:] = [0.3, -0.7]
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(data.xpos[model.body("base_link").id], expect, atol=1e-9)
    # with base_link at the origin, tool0 is where the closed-form kinematics put it in base_link
    x = rf.L1 * np.cos(0.3) + rf.L2 * np.cos(-0.4), rf.L1 * np.sin(0.3) + rf.L2 * np.sin(-0.4), rf.H
    model = load_model(urdf_to_mjcf(urdf, "arm.urdf", "base_link"))
    data = mujoco.MjData(model)
    data.qpos[:] = [0.3, -0.7]
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.xpos[model.body("tool0").id], x, atol=1e-9)
