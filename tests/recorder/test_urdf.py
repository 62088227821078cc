"""The URDF's roll-pitch-yaw angles describe the same rotations as the MJCF's quaternions."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from sensorimotor.recorder.world.transforms import quat_to_mat
from sensorimotor.recorder.world.urdf import rpy


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's convention, written out: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), \
        math.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def test_random_rotations_round_trip():
    q = np.random.default_rng(0).standard_normal((200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for quat, mat in zip(q, quat_to_mat(q)):
        np.testing.assert_allclose(_rpy_matrix(*rpy(quat)), mat, atol=1e-9)


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2])
@pytest.mark.parametrize("roll", [0.0, 0.7, -2.0])
def test_gimbal_lock_still_gives_the_rotation(pitch, roll):
    mat = _rpy_matrix(roll, pitch, 0.3)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mat.ravel())
    angles = rpy(quat)
    assert angles[1] == pytest.approx(pitch)
    np.testing.assert_allclose(_rpy_matrix(*angles), mat, atol=1e-7)
