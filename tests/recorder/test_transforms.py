"""Quaternion helpers and relative transforms against scipy and MuJoCo's own kinematics."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from sensorimotor.recorder.world.nao import build_mjcf
from sensorimotor.recorder.world.world import World
from sensorimotor.recorder.world.transforms import quat_mul, quat_to_mat, relative_transforms


def wxyz(r: Rotation) -> np.ndarray:
    return np.roll(r.as_quat(), 1, axis=-1)


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_product_and_matrix_match_scipy(seed):
    a, b = Rotation.random(5, random_state=seed), Rotation.random(5, random_state=seed + 1)
    got = quat_mul(wxyz(a), wxyz(b))
    np.testing.assert_allclose(Rotation.from_quat(np.roll(got, -1, axis=1)).as_matrix(), (a * b).as_matrix(),
                               atol=1e-12)
    np.testing.assert_allclose(quat_to_mat(wxyz(a)), a.as_matrix(), atol=1e-12)


def test_relative_transforms_rebuild_world_poses():
    w = World(build_mjcf(tool=True))
    rng = np.random.default_rng(3)
    w.set_pose(rng.uniform(w.lower, w.upper))
    d, m = w.data, w.model
    for xmat in (d.xmat, None):  # from MuJoCo's matrices, or computed from the quaternions
        trans, quat = relative_transforms(m.body_parentid, d.xpos, d.xquat, xmat)
        for b in range(1, m.nbody):
            p = m.body_parentid[b]
            rp = d.xmat[p].reshape(3, 3)
            np.testing.assert_allclose(d.xpos[p] + rp @ trans[b - 1], d.xpos[b], atol=1e-12)
            rel = Rotation.from_quat(np.roll(quat[b - 1], -1))
            np.testing.assert_allclose((Rotation.from_matrix(rp) * rel).as_matrix(), d.xmat[b].reshape(3, 3),
                                       atol=1e-9)
