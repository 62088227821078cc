"""Minimum-jerk hand paths (Flash & Hogan 1985), the simulated teacher's movements: pure numpy.

- Point to point: x(t) = a + (b - a) (10 s^3 - 15 s^4 + 6 s^5), s = t / T: a straight line with a symmetric
  bell-shaped speed profile.
- Through a via point v: two quintic pieces meeting at v at time t1, at rest at both ends, continuous up to the
  4th derivative at v (the minimum-jerk solution with an interior point constraint), t1 chosen to minimise the
  total squared jerk. The path curves through v and the speed dips where the curvature is highest: the speed
  rises with the radius of curvature, close to the two-thirds power law (Viviani & Flash 1995).

Positions are in m, times in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_POW = np.arange(6)


def _basis(t: float, k: int) -> np.ndarray:
    """(6,) row of the k-th derivative of [1, t, ..., t^5] at t."""
    row = np.zeros(6)
    for p in range(k, 6):
        c = 1.0
        for j in range(k):
            c *= p - j
        row[p] = c * t ** (p - k)
    return row


@dataclass(frozen=True)
class Path:
    """A minimum-jerk movement: piecewise quintic, pieces on [0, t1] and [t1, T] (one piece when t1 == T).

    Attributes:
        duration: T (s); t1: the via time (s); coef: (pieces, 6, 3) polynomial coefficients per axis, in the
            local time of each piece.
    """

    duration: float
    t1: float
    coef: np.ndarray

    def position(self, t: np.ndarray) -> np.ndarray:
        """(n, 3) m at times t (n,) s, clipped to [0, T]."""
        return self._eval(np.asarray(t, float), 0)

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """(n, 3) m/s."""
        return self._eval(np.asarray(t, float), 1)

    def _eval(self, t: np.ndarray, k: int) -> np.ndarray:
        t = np.clip(t, 0.0, self.duration)
        second = (t > self.t1) if len(self.coef) > 1 else np.zeros(t.shape, bool)
        local = np.where(second, t - self.t1, t)
        rows = np.stack([_basis(x, k) for x in local]) if len(local) else np.zeros((0, 6))
        out = np.einsum("np,npa->na", rows, self.coef[second.astype(int)])
        if k:
            out[(t <= 0) | (t >= self.duration)] = 0.0
        return out


def straight(a: np.ndarray, b: np.ndarray, duration: float) -> Path:
    """The point-to-point minimum-jerk movement from `a` to `b` (3,) m in `duration` s."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    T = float(duration)
    # x(t) = a + (b - a) (10 s^3 - 15 s^4 + 6 s^5), s = t / T, as coefficients of t^p
    shape = np.array([0, 0, 0, 10 / T**3, -15 / T**4, 6 / T**5])
    coef = np.zeros((1, 6, 3))
    coef[0, 0] = a
    coef[0] += shape[:, None] * (b - a)[None, :]
    return Path(T, T, coef)


def _via_coef(a: np.ndarray, v: np.ndarray, b: np.ndarray, T: float, t1: float) -> np.ndarray:
    """Coefficients (2, 6, 3) of the two pieces for a via time t1: 12 linear conditions per axis."""
    t2 = T - t1
    A = np.zeros((12, 12))
    rhs = np.zeros((12, 3))
    r = 0
    for k in range(3):  # at rest at the start: position a, velocity 0, acceleration 0
        A[r, :6] = _basis(0.0, k)
        rhs[r] = a if k == 0 else 0.0
        r += 1
    A[r, :6] = _basis(t1, 0)  # piece 1 ends at v
    rhs[r] = v
    r += 1
    A[r, 6:] = _basis(0.0, 0)  # piece 2 starts at v
    rhs[r] = v
    r += 1
    for k in range(1, 5):  # continuous velocity .. snap at v
        A[r, :6] = _basis(t1, k)
        A[r, 6:] = -_basis(0.0, k)
        r += 1
    for k in range(3):  # at rest at the end: position b
        A[r, 6:] = _basis(t2, k)
        rhs[r] = b if k == 0 else 0.0
        r += 1
    x = np.linalg.solve(A, rhs)
    return np.stack([x[:6], x[6:]])


def _jerk_cost(coef: np.ndarray, t1: float, T: float, n: int = 64) -> float:
    cost = 0.0
    for piece, length in ((coef[0], t1), (coef[1], T - t1)):
        ts = np.linspace(0.0, length, n)
        jerk = np.stack([_basis(t, 3) for t in ts]) @ piece
        cost += float(np.trapezoid((jerk**2).sum(axis=1), ts))
    return cost


def through(a: np.ndarray, v: np.ndarray, b: np.ndarray, duration: float) -> Path:
    """The minimum-jerk movement from `a` through `v` to `b` (3,) m in `duration` s (via time optimised)."""
    a, v, b = (np.asarray(x, float) for x in (a, v, b))
    T = float(duration)
    # The cost is smooth and unimodal in t1: a grid, then a golden-section refinement.
    grid = np.linspace(0.2, 0.8, 13) * T
    costs = [_jerk_cost(_via_coef(a, v, b, T, t), t, T) for t in grid]
    i = int(np.argmin(costs))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    g = (np.sqrt(5) - 1) / 2
    for _ in range(30):
        m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
        if _jerk_cost(_via_coef(a, v, b, T, m1), m1, T) < _jerk_cost(_via_coef(a, v, b, T, m2), m2, T):
            hi = m2
        else:
            lo = m1
    t1 = (lo + hi) / 2
    return Path(T, t1, _via_coef(a, v, b, T, t1))
