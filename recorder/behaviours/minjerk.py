"""The simulated teacher's hand paths: pure numpy. Positions in m, times in s.

- `straight`: point to point minimum jerk (Flash & Hogan 1985), x(t) = a + (b - a) (10 s^3 - 15 s^4 + 6 s^5),
  s = t / T: a straight line with a symmetric bell-shaped speed profile.
- `curved`: a curve through a via point timed by the two-thirds power law (Lacquaniti, Terzuolo & Viviani
  1983): tangential speed v = K R^(1/3), R the radius of curvature, so the hand slows where the path bends
  most and speeds up where it straightens; the gain K rises and falls smoothly over the first and last
  `ramp` of the movement, which starts and ends at rest. The curve is an arch through v at its middle (as when
  carrying something over an obstacle): it leaves the chord, runs across it and comes back, bending most near
  its ends, so the speed peaks in the middle, where it is straightest. (The minimum-jerk solution through a via point does not give this: on
  these paths its speed falls as the radius of curvature grows, Spearman's rho about -0.5 to -0.9.)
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


@dataclass(frozen=True)
class SampledPath:
    """A movement sampled finely in time: positions (m, 3) at times (m,) from 0 to `duration`, interpolated."""

    duration: float
    times: np.ndarray
    points: np.ndarray

    def position(self, t: np.ndarray) -> np.ndarray:
        """(n, 3) m at times t (n,) s, clipped to [0, T]."""
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        return np.column_stack([np.interp(t, self.times, self.points[:, k]) for k in range(3)])


def _ramp_integral(t: np.ndarray, T: float, ramp: float) -> np.ndarray:
    """G(t) = integral of the gain profile g, g rising as 3x^2 - 2x^3 over the first `ramp` * T, 1 in between,
    falling symmetrically over the last `ramp` * T."""
    r = ramp * T

    def rise(x: np.ndarray) -> np.ndarray:  # integral of 3x^2 - 2x^3 from 0 to x, times r
        return r * (x**3 - x**4 / 2)

    t = np.asarray(t, float)
    full = rise(np.ones(1))[0]
    out = np.where(t < r, rise(np.clip(t / r, 0, 1)), full + (t - r))
    tail = T - r
    end = full + (tail - r) + full
    return np.where(t > tail, end - rise(np.clip((T - t) / r, 0, 1)), out)


def curved(a: np.ndarray, v: np.ndarray, b: np.ndarray, duration: float, *, ramp: float = 0.15,
           dt: float = 0.001) -> SampledPath:
    """From `a` through `v` to `b` (3,) m in `duration` s, timed by the two-thirds power law (see above)."""
    a, v, b = (np.asarray(x, float) for x in (a, v, b))
    T = float(duration)
    # An arch: the cubic Bezier leaving a and reaching b across the chord, its control points a + h n and
    # b + h n; B(1/2) = (a + b) / 2 + 3/4 h n, so h = |v - mid| / 0.75 puts v at its middle.
    mid = (a + b) / 2
    h = (v - mid) / 0.75
    ctrl = np.stack([a, a + h, b + h, b])
    u = np.linspace(0.0, 1.0, 4001)
    basis = np.stack([(1 - u) ** 3, 3 * u * (1 - u) ** 2, 3 * u**2 * (1 - u), u**3], axis=1)
    d1 = 3 * (((1 - u) ** 2)[:, None] * (ctrl[1] - ctrl[0]) + (2 * u * (1 - u))[:, None] * (ctrl[2] - ctrl[1])
              + (u**2)[:, None] * (ctrl[3] - ctrl[2]))
    d2 = 6 * ((1 - u)[:, None] * (ctrl[2] - 2 * ctrl[1] + ctrl[0]) + u[:, None] * (ctrl[3] - 2 * ctrl[2] + ctrl[1]))
    speed_u = np.linalg.norm(d1, axis=1)
    kappa = np.linalg.norm(np.cross(d1, d2), axis=1) / np.maximum(speed_u, 1e-12) ** 3
    pts = basis @ ctrl
    # sigma(u) = integral of kappa^(1/3) ds: d sigma / dt = K g(t) gives v = ds/dt = K g(t) R^(1/3)
    w = np.maximum(kappa, 1e-9) ** (1 / 3) * speed_u
    sigma = np.concatenate([[0.0], np.cumsum((w[1:] + w[:-1]) / 2 * np.diff(u))])
    times = np.arange(0.0, T + dt / 2, dt)
    times[-1] = T
    G = _ramp_integral(times, T, ramp)
    target = sigma[-1] * G / G[-1]
    points = np.column_stack([np.interp(np.interp(target, sigma, u), u, pts[:, k]) for k in range(3)])
    return SampledPath(T, times, points)
