"""`datasets.ros_quat` (numpy slerp and rotations) against scipy's `Rotation`/`Slerp`, bit for bit: random
quaternions (also unnormalised, w = 0, antipodal neighbours, tiny steps that take the Taylor branches), random
query times; and the resampler's poses and tf chains against the scipy versions they replaced."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from sensorimotor.datasets import ros_quat as rq
from sensorimotor.datasets import ros_resample as rs


def same(a, b) -> bool:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def quats(rng: np.random.Generator, n: int, kind: int) -> np.ndarray:
    """n quaternions: random (0), a slow walk (1: small steps, the Taylor branches), with w = 0 and sign flips (2)."""
    if kind == 0:
        return rng.normal(size=(n, 4)) * rng.uniform(0.1, 10)
    if kind == 1:
        q = np.cumsum(rng.normal(scale=rng.choice([1e-9, 1e-5, 1e-3]), size=(n, 4)), axis=0) + [0, 0, 0, 1]
        return q * rng.choice([-1.0, 1.0], size=(n, 1))
    q = rng.normal(size=(n, 4))
    q[rng.random(n) < 0.3, 3] = 0.0
    q[rng.random(n) < 0.2, :2] = 0.0
    return q * rng.choice([-1.0, 1.0], size=(n, 1))


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 60), st.integers(0, 2), st.integers(1, 80))
def test_slerp_is_scipys_bit_for_bit(seed, m, kind, k):
    rng = np.random.default_rng(seed)
    q = quats(rng, m, kind)
    times = np.cumsum(rng.uniform(1e-3, 1.0, size=m)) * rng.choice([1.0, 1e6, 1e9])
    at = np.concatenate([rng.uniform(times[0], times[-1], size=k), times[rng.integers(0, m, size=3)]])
    ref = Slerp(times, Rotation.from_quat(q))(at).as_quat()
    assert same(rq.slerp(times, q, at), ref)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 50), st.integers(0, 2))
def test_compose_rotvec_and_rotate_are_scipys_bit_for_bit(seed, n, kind):
    rng = np.random.default_rng(seed)
    p, q = quats(rng, n, kind), quats(rng, n, kind)
    pn, qn = Rotation.from_quat(p), Rotation.from_quat(q)
    assert same(rq.normalized(p), pn.as_quat())
    assert same(rq.compose(rq.normalized(p), rq.normalized(q)), (pn * qn).as_quat())
    assert same(rq.as_rotvec(rq.normalized(p)), pn.as_rotvec())
    v = rng.normal(size=(n, 3)) * rng.choice([1e-6, 1.0, 1e3])
    assert same(rq.from_rotvec(v), Rotation.from_rotvec(v).as_quat())
    assert same(rq.rotate(p, v), pn.apply(v))


def test_refusals_are_scipys():
    with pytest.raises(ValueError, match="zero norm"):
        rq.slerp(np.array([0.0, 1.0]), np.array([[0, 0, 0, 1.0], [0, 0, 0, 0]]), np.array([0.5]))
    with pytest.raises(ValueError, match="zero norm"):
        rq.normalized(np.array([[np.nan, 0, 0, 1.0]]))
    with pytest.raises(ValueError, match="increasing"):
        rq.slerp(np.array([1.0, 1.0]), np.array([[0, 0, 0, 1.0], [0, 0, 1, 0]]), np.array([1.0]))
    with pytest.raises(ValueError, match="within the range"):
        rq.slerp(np.array([0.0, 1.0]), np.array([[0, 0, 0, 1.0], [0, 0, 1, 0]]), np.array([1.5]))


def scipy_poses(ts, vs, at, gap_ns):
    """`ros_resample.poses` as it was (scipy's Slerp): the oracle."""
    vs = np.asarray(vs, np.float64)
    if len(ts) == 1 and ts[0] == -1:
        return np.repeat(vs[:1], len(at), axis=0), np.zeros(len(at), bool)
    ts, vs = rs._sorted(np.asarray(ts, np.int64), vs)
    out = np.full((len(at), 7), np.nan)
    xyz, gap = rs.linear(ts, vs[:, :3], at, gap_ns)
    ok = ~gap
    rot = Slerp((ts - ts[0]).astype(np.float64), Rotation.from_quat(vs[:, 3:]))
    out[:, :3] = xyz
    if ok.any():
        out[ok, 3:] = rot((at[ok] - ts[0]).astype(np.float64)).as_quat()
    return out, gap


def scipy_chain(edges):
    n = len(edges[0][0])
    p = np.zeros((n, 3))
    bad = np.zeros(n, bool)
    for pose, gap in reversed(edges):
        bad |= gap | ~np.isfinite(pose).all(axis=1)
        q = np.where(bad[:, None], [0, 0, 0, 1], pose[:, 3:])
        p = Rotation.from_quat(q).apply(p) + np.where(bad[:, None], 0, pose[:, :3])
    p[bad] = np.nan
    return p


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 3), st.integers(1, 300))
def test_poses_and_chains_are_the_scipy_versions(seed, n_edges, frames):
    """Gappy tf edges (dropped samples, repeated and unsorted stamps) resampled and chained: the same bits as
    the scipy-based resampler of before (so an import's dataset is unchanged)."""
    rng = np.random.default_rng(seed)
    at = 10**9 + np.arange(frames, dtype=np.int64) * 10_000_000
    edges_new, edges_old = [], []
    for _ in range(n_edges):
        m = int(rng.integers(2, 120))
        ts = np.sort(10**9 + rng.integers(-5 * 10**7, frames * 10**7 + 5 * 10**7, size=m)).astype(np.int64)
        if rng.random() < 0.3:
            ts = rng.permutation(ts)
        vs = np.column_stack([rng.normal(size=(m, 3)), quats(rng, m, int(rng.integers(0, 3)))])
        gap_ns = int(rng.choice([5 * 10**7, 10**8, 10**12]))
        new, old = rs.poses(ts, vs, at, gap_ns), scipy_poses(ts, vs, at, gap_ns)
        assert same(new[0], old[0]) and np.array_equal(new[1], old[1])
        edges_new.append(new)
        edges_old.append(old)
    assert same(rs.chain(edges_new), scipy_chain(edges_old))
