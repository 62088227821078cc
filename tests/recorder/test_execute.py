"""The robot executor: commanded configurations reach the forward-kinematics position, up to gravity sag."""

from __future__ import annotations

import numpy as np
import pytest

from sensorimotor.errors import UsageError
from sensorimotor.recorder.world.execute import SimExecutor
from sensorimotor.recorder.world.nao import build_mjcf
from sensorimotor.recorder.world.world import World


def test_reached_positions_match_kinematics_within_the_servo_sag():
    ex = SimExecutor("left", settle_s=0.5)
    rng = np.random.default_rng(0)
    # Inside the babbling ranges (roll outward); rolled inward the arm can meet the torso and stop there.
    lo, hi = ex.world.lower[2:6].copy(), ex.world.upper[2:6]
    lo[1] = 0.0
    q = rng.uniform(lo, hi, size=(8, 4))
    reached = ex.execute(q, motor_set="arm_targets")
    w = World(build_mjcf())
    for qi, r in zip(q, reached):
        full = np.zeros(10)
        full[2:6] = qi
        w.set_pose(full)
        assert np.linalg.norm(r - w.data.site("hand_left").xpos) < 0.02  # under 2 cm of sag
    assert np.ptp(reached, axis=0).min() > 0.05  # different commands reach different places


def test_only_configuration_sets_can_be_executed():
    with pytest.raises(UsageError, match="choose one of arm_joints, arm_targets"):
        SimExecutor("right").execute(np.zeros((1, 4)), motor_set="joint_velocity")
