"""Resampling of asynchronous, gappy streams onto one fixed rate (DESIGN §5 "Foreign logs").

Positions are interpolated linearly, rotations by slerp (`ros_quat.slerp`: scipy's `Slerp`, with numpy); a grid
time is a gap when the two samples around it are further apart than the gap bound (or it lies outside the
samples): interpolation never spans a gap, and gap frames are marked (their values null, transitions never span
them).
"""

from __future__ import annotations

import numpy as np


def grid(t0: int, t1: int, fps: float) -> np.ndarray:
    """(n,) int64 ns: t0, t0 + 1/fps, ... up to t1."""
    n = int(np.floor((t1 - t0) * fps / 1e9 + 1e-9)) + 1
    return t0 + np.round(np.arange(n) * (1e9 / fps)).astype(np.int64)


MEDIAN_SAMPLE = 1 << 20  # intervals a median is taken over (evenly spread; all of them in a shorter stream)
_BLOCK = 1 << 16


def interval_stats(ts: np.ndarray, gap_ns: float = np.inf) -> tuple[float, float, int]:
    """(median, std, count over `gap_ns`) of the positive intervals (ns) of the increasing times `ts`, block by
    block (a file-mapped `ts` is read once, its pages given back): the median of up to `MEDIAN_SAMPLE` intervals
    evenly spread, exact for shorter streams. (0, 0, 0) without an interval."""
    from sensorimotor.datasets.ros_columns import release

    n = len(ts)
    step = (n - 2) // MEDIAN_SAMPLE + 1 if n > 1 else 1
    picks, s1, s2, count, over = [], 0.0, 0.0, 0, 0
    for a in range(0, max(n - 1, 0), _BLOCK):
        dt = np.diff(np.asarray(ts[a:min(n, a + _BLOCK + 1)], np.int64)).astype(np.float64)
        pos = dt > 0
        picks.append(dt[pos & ((np.arange(a, a + len(dt)) % step) == 0)])
        d = dt[pos]
        s1, s2, count, over = s1 + d.sum(), s2 + (d * d).sum(), count + len(d), over + int((d > gap_ns).sum())
        release(ts, a)
    if not count:
        return 0.0, 0.0, 0
    mean = s1 / count
    return float(np.median(np.concatenate(picks))), float(np.sqrt(max(s2 / count - mean * mean, 0.0))), over


def median_rate(ts: np.ndarray) -> float:
    """Hz: 1 / the median interval of the times `ts` (ns, increasing); 0 without an interval."""
    median, _, _ = interval_stats(ts)
    return float(1e9 / median) if median else 0.0


def _sorted(ts: np.ndarray, vs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if len(ts) < 2 or bool((ts[1:] > ts[:-1]).all()):  # already increasing (the planned streams): as is
        return ts, vs
    order = np.argsort(ts, kind="stable")
    ts, vs = ts[order], vs[order]
    keep = np.ones(len(ts), bool)
    keep[1:] = np.diff(ts) > 0  # a repeated stamp: the first sample counts
    return ts[keep], vs[keep]


def gaps(ts: np.ndarray, at: np.ndarray, gap_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """(n,) bool gap mask and (n,) index of the sample after each time of `at` (sorted `ts`)."""
    i = np.searchsorted(ts, at, side="right")
    inside = (i > 0) & (i < len(ts)) | (at == ts[-1])
    lo = np.clip(i - 1, 0, len(ts) - 1)
    hi = np.clip(i, 0, len(ts) - 1)
    exact = ts[lo] == at
    span = ts[hi] - ts[lo]
    return ~inside | (~exact & (span > gap_ns)), i


def linear(ts: np.ndarray, vs: np.ndarray, at: np.ndarray, gap_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, d) values of the (m, d) samples `vs` at times `at` by linear interpolation, and the (n,) gap mask
    (gap rows are NaN)."""
    ts, vs = _sorted(np.asarray(ts, np.int64), np.asarray(vs, np.float64))
    gap, _ = gaps(ts, at, gap_ns)
    x = (ts - ts[0]).astype(np.float64)
    xa = (at - ts[0]).astype(np.float64)
    out = np.column_stack([np.interp(xa, x, vs[:, j]) for j in range(vs.shape[1])]) if vs.shape[1] else \
        np.zeros((len(at), 0))
    out[gap] = np.nan
    return out, gap


def poses(ts: np.ndarray, vs: np.ndarray, at: np.ndarray, gap_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, 7) poses [x y z qx qy qz qw] of the (m, 7) samples at `at`: translation linear, rotation slerp;
    and the gap mask (gap rows NaN). One sample stands for all times (a static transform: pass it with ts=[-1])."""
    from sensorimotor.datasets.ros_quat import slerp

    vs = np.asarray(vs, np.float64)
    if len(ts) == 1 and ts[0] == -1:
        return np.repeat(vs[:1], len(at), axis=0), np.zeros(len(at), bool)
    ts, vs = _sorted(np.asarray(ts, np.int64), vs)
    out = np.full((len(at), 7), np.nan)
    if len(ts) < 2:
        hit = at == ts[0]
        out[hit] = vs[0]
        return out, ~hit
    xyz, gap = linear(ts, vs[:, :3], at, gap_ns)
    ok = ~gap
    out[:, :3] = xyz
    if ok.any():
        out[ok, 3:] = slerp((ts - ts[0]).astype(np.float64), vs[:, 3:], (at[ok] - ts[0]).astype(np.float64))
    return out, gap


def chain(edges: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """(n, 3) position of the last frame's origin in the first frame of a chain of (n, 7) edge poses
    (each edge: the child's pose in its parent, ordered from the base down); NaN where any edge is."""
    from sensorimotor.datasets.ros_quat import rotate

    n = len(edges[0][0])
    p = np.zeros((n, 3))
    bad = np.zeros(n, bool)
    for pose, gap in reversed(edges):
        bad |= gap | ~np.isfinite(pose).all(axis=1)
        q = np.where(bad[:, None], [0, 0, 0, 1], pose[:, 3:])
        p = rotate(q, p) + np.where(bad[:, None], 0, pose[:, :3])
    p[bad] = np.nan
    return p


def hold(ts: np.ndarray, vs: np.ndarray, at: np.ndarray) -> np.ndarray:
    """(n, d) the last sample at or before each time of `at` (a command stays in force until the next); NaN
    before the first."""
    ts, vs = _sorted(np.asarray(ts, np.int64), np.asarray(vs, np.float64))
    i = np.searchsorted(ts, at, side="right") - 1
    out = vs[np.clip(i, 0, len(ts) - 1)].copy()
    out[i < 0] = np.nan
    return out
