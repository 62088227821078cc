"""Worlds composed from parts: the Nao alone is its own file, the PUMA's chain is its DH table, the teacher's grip
holds the hand; the teacher's paths have the shapes they are said to have."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.behaviours.minjerk import curved, straight
from sensorimotor.recorder.world.nao import NAO, base_mjcf
from sensorimotor.recorder.world.parts import ExtensionTool, MocapHand, compose
from sensorimotor.recorder.world.puma import Puma, dh_forward
from sensorimotor.recorder.world.world import World


def test_a_world_of_the_nao_alone_is_the_naos_file():
    assert compose(NAO) == base_mjcf()
    world = World(compose(NAO))
    assert world.joints == S.NAO_JOINTS and world.marker_ids == ("hand_left", "hand_right")
    tool = World(compose(NAO, [ExtensionTool(0.2)]))
    assert tool.marker_ids == ("hand_left", "hand_right", "tool_tip") and tool.joints == S.NAO_JOINTS


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_the_pumas_chain_is_its_dh_table(scale):
    """The MJCF chain built from the DH rows puts the effector where the DH product of transforms does."""
    puma = Puma(base=(0.7, 0.2, 0.1), yaw=2.0, scale=scale)
    world = World(compose(NAO, [puma]), [NAO, puma])
    assert world.joints == S.NAO_JOINTS + S.PUMA_JOINTS
    assert world.robot_slice("puma") == slice(10, 16)
    m, d = world.model, world.data
    adr = [m.joint(j).qposadr[0] for j in S.PUMA_JOINTS]
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(world.lower[10:], world.upper[10:])
        d.qpos[adr] = q
        mujoco.mj_kinematics(m, d)
        base = d.body("PumaBase")
        r0 = base.xmat.reshape(3, 3)
        t = dh_forward(q, scale)
        site = d.site("puma_effector")
        np.testing.assert_allclose(r0.T @ (site.xpos - base.xpos), t[:3, 3], atol=1e-9)
        np.testing.assert_allclose(r0.T @ site.xmat.reshape(3, 3), t[:3, :3], atol=1e-9)
    # published numbers: at q = 0 the arm is an "L", upper arm out along x0, forearm up along z0
    t = dh_forward(np.zeros(6))
    np.testing.assert_allclose(t[:3, 3], [0.4318 + 0.0203, -0.15005, 0.4318 + 0.06], atol=1e-9)


def test_the_teachers_grip_pulls_a_compliant_hand_onto_it():
    world = World(compose(NAO, [MocapHand("teacher_hand", weld_body="LHand", anchor=(0.05775, 0, -0.01231))]))
    world.set_compliant(("LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll"))
    world.set_pose(world.rest_pose())
    target = np.array([0.15, 0.12, 0.05])
    world.data.mocap_pos[world.mocap["teacher_hand"]] = target
    mujoco.mj_step(world.model, world.data, nstep=1500)
    mujoco.mj_kinematics(world.model, world.data)
    assert np.linalg.norm(world.data.site("hand_left").xpos - target) < 1e-3


def test_straight_movements_are_minimum_jerk():
    a, b = np.array([0.1, 0.1, 0.0]), np.array([0.2, 0.05, 0.05])
    path = straight(a, b, 1.0)
    t = np.linspace(0, 1, 101)
    x = path.position(t)
    np.testing.assert_allclose(x[[0, -1]], [a, b], atol=1e-12)
    s = np.linalg.norm(x - a, axis=1) / np.linalg.norm(b - a)
    np.testing.assert_allclose(s, 10 * t**3 - 15 * t**4 + 6 * t**5, atol=1e-12)  # Flash & Hogan's profile
    v = np.linalg.norm(path.velocity(t), axis=1)
    assert v[0] == v[-1] == 0 and np.argmax(v) == 50 and v[50] == pytest.approx(1.875 * np.linalg.norm(b - a))


def test_curved_movements_pass_the_via_point_and_follow_the_two_thirds_power_law():
    a, v, b = np.array([0.0, 0.0, 0.0]), np.array([0.05, 0.025, 0.0]), np.array([0.1, 0.0, 0.0])
    path = curved(a, v, b, 1.2, ramp=0.15)
    np.testing.assert_allclose(path.position([0.0, 0.6, 1.2]), [a, v, b], atol=1e-6)
    # between the ramps, log speed against log radius of curvature has the slope 1/3
    dt = 0.002
    t = np.arange(0.2, 1.0, dt)
    x = path.position(t)
    vel = (x[2:] - x[:-2]) / (2 * dt)
    acc = (x[2:] - 2 * x[1:-1] + x[:-2]) / dt**2
    speed = np.linalg.norm(vel, axis=1)
    radius = speed**3 / np.linalg.norm(np.cross(vel, acc), axis=1)
    slope = np.polyfit(np.log(radius), np.log(speed), 1)[0]
    assert slope == pytest.approx(1 / 3, abs=0.02)
    assert math.isclose(path.duration, 1.2)


@pytest.mark.parametrize("kind", ["nao", "tool+mocap", "puma"])
def test_local_poses_from_the_joints_equal_the_world_poses_undone(kind):
    """/tf's parent-frame poses, computed from qpos and the mocap poses, against undoing MuJoCo's world poses."""
    from sensorimotor.recorder.world.transforms import relative_transforms

    puma = Puma()
    parts, robots = {"nao": ([], [NAO]), "tool+mocap": ([ExtensionTool(0.2), MocapHand("t", pos=(0.1, 0.2, 0.3))],
                                                        [NAO]), "puma": ([puma], [NAO, puma])}[kind]
    world = World(compose(NAO, parts), robots)
    m, d = world.model, world.data
    rng = np.random.default_rng(1)
    for _ in range(5):
        d.qpos[:] = rng.uniform(-2, 2, m.nq)
        if m.nmocap:
            d.mocap_pos[:] = rng.normal(size=(m.nmocap, 3))
            q = rng.normal(size=(m.nmocap, 4))
            d.mocap_quat[:] = q / np.linalg.norm(q, axis=1, keepdims=True)
        mujoco.mj_kinematics(m, d)
        t1, q1 = relative_transforms(m.body_parentid, d.xpos, d.xquat, d.xmat)
        t2, q2 = world.local_poses()
        np.testing.assert_allclose(t2, t1, atol=1e-12)
        np.testing.assert_allclose(q2 * np.sign(np.sum(q1 * q2, axis=1))[:, None], q1, atol=1e-12)


@pytest.mark.parametrize("kind", ["nao", "tool+mocap", "puma"])
def test_local_poses_of_many_states_at_once_are_those_of_each_state_bit_for_bit(kind):
    """The recorder computes a second of frames' /tf poses together (`local_poses_many` of the states it kept)
    where it wrote them frame by frame before: the same bits, or the log's payloads would change."""
    puma = Puma()
    parts, robots = {"nao": ([], [NAO]), "tool+mocap": ([ExtensionTool(0.2), MocapHand("t", pos=(0.1, 0.2, 0.3))],
                                                        [NAO]), "puma": ([puma], [NAO, puma])}[kind]
    world = World(compose(NAO, parts), robots)
    m, d = world.model, world.data
    assert world.local_poses_batched
    rng = np.random.default_rng(2)
    states, expected = [], []
    for _ in range(7):
        d.qpos[:] = rng.uniform(-3, 3, m.nq)
        if m.nmocap:
            d.mocap_pos[:] = rng.normal(size=(m.nmocap, 3))
            d.mocap_quat[:] = rng.normal(size=(m.nmocap, 4))
        states.append(world.local_pose_state().copy())
        t, q = world.local_poses()
        expected.append((t.copy(), q.copy()))
    trans, quat = world.local_poses_many(np.array(states))
    assert trans.shape == (7, m.nbody - 1, 3) and quat.shape == (7, m.nbody - 1, 4)
    for (t, q), t2, q2 in zip(expected, trans, quat):
        assert t.tobytes() == t2.tobytes() and q.tobytes() == q2.tobytes()
    assert not np.array_equal(quat[0], quat[1])  # the states differ: the comparison compares something
    # Without mocap bodies the state is a run of qpos, handed out as a view of it (no copy per frame).
    assert np.shares_memory(world.local_pose_state(), d.qpos) == (m.nmocap == 0)
