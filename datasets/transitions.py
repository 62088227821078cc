"""Transitions `[S(t-k..t-1), M(t-1), S(t)]`: the training sets of the internal models."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Transitions:
    """Aligned transitions for one state set, one motor set and one history depth.

    Attributes:
        state: name of the state feature set (e.g. ``"hand_xyz"``).
        motor: name of the motor feature set (e.g. ``"arm_targets"``).
        history: k, the number of past states (0 = the motor alone predicts S(t), a body map).
        object: marker id of the object for the object sets, else None.
        state_hist: (n, k, ds) float64, S(t-k) .. S(t-1), oldest first.
        motor_prev: (n, dm) float64, M(t-1), the motor value that takes S(t-1) to S(t).
        state_next: (n, ds) float64, S(t).
        session: (n,) str, session id of each row.
        frame: (n,) int64, frame index of S(t) in its session.
        state_names / motor_names: per-dimension names.
    """

    state: str
    motor: str
    history: int
    object: str | None
    state_hist: np.ndarray
    motor_prev: np.ndarray
    state_next: np.ndarray
    session: np.ndarray
    frame: np.ndarray
    state_names: tuple[str, ...] = ()
    motor_names: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.state_next.shape[0])

    @property
    def state_hist_flat(self) -> np.ndarray:
        """(n, k*ds) float64, the history flattened oldest first."""
        n = self.state_next.shape[0]
        return self.state_hist.reshape(n, -1)

    def forward_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """X = [S(t-k..t-1), M(t-1)] (n, k*ds+dm), y = S(t) (n, ds)."""
        return np.hstack([self.state_hist_flat, self.motor_prev]), self.state_next

    def inverse_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """X = [S(t-k..t-1), S(t)] (n, k*ds+ds), y = M(t-1) (n, dm)."""
        return np.hstack([self.state_hist_flat, self.state_next]), self.motor_prev

    def select(self, mask: np.ndarray) -> Transitions:
        """The rows where `mask` (n,) bool or an index array selects."""
        return Transitions(self.state, self.motor, self.history, self.object, self.state_hist[mask],
                           self.motor_prev[mask], self.state_next[mask], self.session[mask], self.frame[mask],
                           self.state_names, self.motor_names)
