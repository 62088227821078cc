"""Goal babbling (thesis 5.1 as outlook; Rolf, Steil & Gienger 2010, "Goal babbling permits direct learning of
inverse kinematics"): babbling in hand space instead of joint space.

After a short random walk to gather first experience (`bootstrap_s`), the babbler picks goals uniformly in the
bounding box of the hand positions detected so far, widened by `box_margin_m` on every side (the box grows
as the hand reaches farther, so goals lead outwards; it is recomputed at every new goal). It moves towards each
goal along a straight path in hand space (`goal_s` per goal), one sub-goal per command period; the command for a
sub-goal is the inverse estimate from this session's own experience — the distance-weighted mean of the arm
commands of the `k` detections nearest to it — plus Gaussian exploration noise (`noise_deg` per joint), the
step per period limited to `step_deg` (the head must keep the hand in view), clipped to the babbling ranges.

Every parameter is in the session metadata (`params.goal`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from sensorimotor.errors import UsageError


@dataclass(frozen=True)
class GoalParams:
    """Every parameter of goal babbling.

    Attributes:
        bootstrap_s: simulated s of random walk (RW) before the first goal.
        goal_s: simulated s per goal (the path to it has goal_s / period sub-goals).
        k: nearest detections in the inverse estimate.
        noise_deg: standard deviation of the exploration noise per joint (deg).
        box_margin_m: the goal box is the detected hand positions' bounding box widened by this on every side (m).
        min_samples: detections needed before goals start (else the random walk goes on).
    """

    bootstrap_s: float = 5.0
    goal_s: float = 2.0
    k: int = 5
    noise_deg: float = 4.0
    box_margin_m: float = 0.02
    min_samples: int = 10

    def check(self) -> GoalParams:
        for name in ("bootstrap_s", "goal_s", "noise_deg", "box_margin_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise UsageError(f"invalid goal babbling {name} {v!r}: use a number >= 0")
        if not (isinstance(self.k, int) and 1 <= self.k <= 1000):
            raise UsageError(f"invalid goal babbling k {self.k!r}: use an integer from 1 to 1000")
        if self.goal_s <= 0:
            raise UsageError(f"invalid goal babbling goal_s {self.goal_s!r}: it must be greater than 0")
        return self

    def to_dict(self) -> dict:
        return asdict(self)


class GoalBabbler:
    """Arm commands (n,) rad towards goals in hand space, from this session's detections.

    Args:
        lower, upper: (n,) rad babbling ranges; start: (n,) rad first command; period_s: s between commands;
        step_deg: largest change per joint and period (deg); params: `GoalParams`; rng: the behaviour's generator.
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray, start: np.ndarray, period_s: float, step_deg: float,
                 params: GoalParams, rng: np.random.Generator, capacity: int):
        self.lower, self.upper, self.p, self.rng = lower, upper, params, rng
        self.period = period_s
        self.step = math.radians(step_deg)
        self.noise = math.radians(params.noise_deg)
        self.target = start.copy()
        self.next_change = 0.0
        n = len(start)
        # Experience: (command in force, detected hand position) per detection, preallocated (frames bound it).
        self.q = np.empty((capacity, n))
        self.x = np.empty((capacity, 3))
        self.size = 0
        self.path: np.ndarray | None = None  # (m, 3) sub-goals of the current goal
        self.path_i = 0
        self.goals = 0

    def observe(self, xyz: np.ndarray | None) -> None:
        """Record a detection of the hand (3,) m (None: not detected this frame) under the command in force."""
        if xyz is None or self.size >= len(self.x) or not np.all(np.isfinite(xyz)):
            return
        self.q[self.size] = self.target
        self.x[self.size] = xyz
        self.size += 1

    def update(self, t: float) -> np.ndarray:
        """The command in force at simulated time `t` (s)."""
        while t + 1e-9 >= self.next_change:
            self.next_change += self.period
            self.target = self._next(t)
        return self.target

    def _clip_step(self, want: np.ndarray) -> np.ndarray:
        d = np.minimum(np.maximum(want - self.target, -self.step), self.step)
        return np.minimum(np.maximum(self.target + d, self.lower), self.upper)

    def _next(self, t: float) -> np.ndarray:
        if t < self.p.bootstrap_s or self.size < max(self.p.min_samples, self.p.k):
            u = self.rng.uniform(-self.step, self.step, size=len(self.target))  # RW until there is experience
            return np.minimum(np.maximum(self.target + u, self.lower), self.upper)
        if self.path is None or self.path_i >= len(self.path):
            self._new_goal()
        assert self.path is not None
        sub = self.path[self.path_i]
        self.path_i += 1
        want = self.inverse(sub) + self.rng.normal(0.0, self.noise, size=len(self.target))
        return self._clip_step(want)

    def _new_goal(self) -> None:
        x = self.x[:self.size]
        lo, hi = x.min(axis=0) - self.p.box_margin_m, x.max(axis=0) + self.p.box_margin_m
        goal = self.rng.uniform(lo, hi)
        here = x[-1]  # the last detected hand position: where the path starts
        m = max(1, round(self.p.goal_s / self.period))
        self.path = here + (goal - here) * (np.arange(1, m + 1)[:, None] / m)
        self.path_i = 0
        self.goals += 1

    def inverse(self, goal: np.ndarray) -> np.ndarray:
        """Inverse estimate (n,) rad for a hand position (3,) m: the inverse-distance-weighted mean command of
        the k nearest detections of this session."""
        x, q = self.x[:self.size], self.q[:self.size]
        d = np.sqrt(((x - goal) ** 2).sum(axis=1))
        k = min(self.p.k, self.size)
        idx = np.argpartition(d, k - 1)[:k]
        w = 1.0 / np.maximum(d[idx], 1e-4)
        return (w[:, None] * q[idx]).sum(axis=0) / w.sum()
