"""Quaternion slerp and rotation of vectors with numpy, the same numbers as scipy's `Rotation` / `Slerp`.

scipy 1.17's Cython backend composes and converts one quaternion at a time (≈ 1 µs each: a memoryview per
cross product), which made rotations most of a bag import's time. These are the same formulas, term for term in
the same order (quaternions x y z w; `_normalize4`, `_compose_quat_single`, `as_rotvec`, `from_rotvec`,
`as_matrix`, `apply` of `scipy/spatial/transform/_rotation_cy.pyx`), over whole arrays: IEEE arithmetic in the
same order gives the same bits, and numpy's sin/cos/atan2/sqrt are the C library's
(`tests/datasets/test_ros_quat.py` checks every function bit for bit against scipy). Quaternions are (n, 4) float64.
"""

from __future__ import annotations

import numpy as np


def normalized(q: np.ndarray) -> np.ndarray:
    """(n, 4) each quaternion over its norm (`Rotation.from_quat`). Raises ValueError for a zero or NaN norm, as
    scipy does."""
    q = np.asarray(q, np.float64)
    x, y, z, w = q.T
    norm = np.sqrt((x * x + y * y + z * z) + w * w)
    if ((norm == 0) | np.isnan(norm)).any():
        raise ValueError("Found zero norm quaternions in `quat`.")
    return q / norm[:, None]


def compose(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(n, 4) p * q, normalised (`Rotation.__mul__`)."""
    p0, p1, p2, p3 = p.T
    q0, q1, q2, q3 = q.T
    c0 = p1 * q2 - p2 * q1
    c1 = p2 * q0 - p0 * q2
    c2 = p0 * q1 - p1 * q0
    r = np.empty((max(len(p), len(q)), 4))
    r[:, 0] = p3 * q0 + q3 * p0 + c0
    r[:, 1] = p3 * q1 + q3 * p1 + c1
    r[:, 2] = p3 * q2 + q3 * p2 + c2
    r[:, 3] = p3 * q3 - p0 * q0 - p1 * q1 - p2 * q2
    return normalized(r)


def inverse(q: np.ndarray) -> np.ndarray:
    out = np.array(q, np.float64)
    out[:, :3] *= -1
    return out


def as_rotvec(q: np.ndarray) -> np.ndarray:
    """(n, 3) rotation vectors of unit quaternions (canonical: w ≥ 0; Taylor series below 1e-3 rad)."""
    x, y, z, w = q.T
    flip = (w < 0) | ((w == 0) & (x < 0)) | ((w == 0) & (x == 0) & (y < 0)) | \
        ((w == 0) & (x == 0) & (y == 0) & (z < 0))
    q = np.where(flip[:, None], q * -1.0, q)
    x, y, z, w = q.T
    angle = 2 * np.arctan2(np.sqrt(x * x + y * y + z * z), w)
    small = angle <= 1e-3
    angle2 = angle * angle
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(small, 2 + angle2 / 12 + 7 * angle2 * angle2 / 2880, angle / np.sin(angle / 2))
    return scale[:, None] * q[:, :3]


def from_rotvec(v: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions of rotation vectors (not normalised again, as scipy)."""
    x, y, z = v.T
    angle = np.sqrt(x * x + y * y + z * z)
    small = angle <= 1e-3
    angle2 = angle * angle
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(small, 0.5 - angle2 / 48 + angle2 * angle2 / 3840, np.sin(angle / 2) / angle)
    out = np.empty((len(v), 4))
    out[:, :3] = scale[:, None] * v
    out[:, 3] = np.cos(angle / 2)
    return out


def slerp(times: np.ndarray, quats: np.ndarray, at: np.ndarray) -> np.ndarray:
    """(k, 4) `Slerp(times, Rotation.from_quat(quats))(at).as_quat()`: times (m,) increasing float64, m ≥ 2;
    `at` (k,) within [times[0], times[-1]]. Raises ValueError where scipy does (times not increasing, a time
    outside, a zero quaternion)."""
    q = normalized(quats)
    times = np.asarray(times, np.float64)
    dt = np.diff(times)
    if (dt <= 0).any():
        raise ValueError("Times must be in strictly increasing order.")
    rotvecs = as_rotvec(compose(inverse(q[:-1]), q[1:]))
    at = np.asarray(at, np.float64)
    ind = np.searchsorted(times, at) - 1
    ind[at == times[0]] = 0
    if ((ind < 0) | (ind > len(q) - 2)).any():
        raise ValueError(f"Interpolation times must be within the range [{times[0]}, {times[-1]}], both inclusive.")
    alpha = (at - times[ind]) / dt[ind]
    return compose(q[:-1][ind], from_rotvec(rotvecs[ind] * alpha[:, None]))


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(n, 3) `Rotation.from_quat(q).apply(v)` for (n, 4) quaternions and (n, 3) vectors."""
    q = normalized(q)
    x, y, z, w = q.T
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    m = np.empty((len(q), 3, 3))
    m[:, 0, 0] = x2 - y2 - z2 + w2
    m[:, 1, 0] = 2 * (xy + zw)
    m[:, 2, 0] = 2 * (xz - yw)
    m[:, 0, 1] = 2 * (xy - zw)
    m[:, 1, 1] = - x2 + y2 - z2 + w2
    m[:, 2, 1] = 2 * (yz + xw)
    m[:, 0, 2] = 2 * (xz + yw)
    m[:, 1, 2] = 2 * (yz - xw)
    m[:, 2, 2] = - x2 - y2 + z2 + w2
    v = np.asarray(v, np.float64)
    if len(q) == 1 and len(v) == 1:
        return np.matmul(m, v[0])
    return np.einsum("ijk,ik->ij", m, v)
