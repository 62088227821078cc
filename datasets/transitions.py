"""Transitions `[S(t-k..t-1), M(t-1), S(t)]`: the training sets of the internal models."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sensorimotor.errors import FeatureError, UsageError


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


def build_transitions(dataset: Any, state: str, motor: str, history: int = 1, *, where: str | None = None,
                      object: str | None = None, detected_only: bool = True) -> Transitions:
    """Build `Transitions` from a `Dataset` (see `Dataset.transitions` for the arguments).

    A transition ending at frame t uses S(t-k) .. S(t) and the motor value of row t (the convention of
    `features`); it is kept only if frames t-k .. t are consecutive (no gap), all valid for both sets, and
    all satisfy `where`. Transitions never cross a session boundary (each session is windowed alone).
    """
    from sensorimotor.datasets.features import get_feature_set, marker_ids_needed

    s_set, m_set = get_feature_set(state), get_feature_set(motor)
    if not isinstance(history, int) or history < 0:
        raise UsageError(f"invalid history {history!r}: use an integer k >= 0")
    if (s_set.needs_object or m_set.needs_object) and not object:
        raise FeatureError(f"feature set {state if s_set.needs_object else motor!r} needs object=<marker id>")
    k = history
    selected = dataset.select(where)
    parts: dict[str, list[np.ndarray]] = {"hist": [], "motor": [], "next": [], "session": [], "frame": []}
    names: dict[str, tuple[tuple[str, ...], str]] = {}  # set -> (names, first session), the same in every session
    for sid, keep_frames in selected.items():
        row = dataset.session_row(sid)
        needed = marker_ids_needed([state, motor], row["effector"], object)
        arr = dataset.session_arrays(sid, needed, detected_only=detected_only)
        S, vs = s_set.compute(arr, object)
        M, vm = m_set.compute(arr, object)
        for fs in (s_set, m_set):
            got = fs.names_for(arr)
            first = names.setdefault(fs.name, (got, sid))
            if first[0] != got:
                raise FeatureError(f"feature set {fs.name} differs between sessions {first[1]} ({len(first[0])}: "
                                   f"{', '.join(first[0])}) and {sid} ({len(got)}: {', '.join(got)}): select one "
                                   "robot's sessions, e.g. where \"robot = 'puma'\"")
        ok_state = vs & np.isin(arr.frame, keep_frames)
        n = len(arr.frame)
        if n <= k:
            continue
        bad = np.concatenate([[0], np.cumsum(~ok_state)])
        idx = np.arange(k, n)
        window_bad = bad[idx + 1] - bad[idx - k]  # invalid rows among t-k .. t
        contiguous = arr.frame[idx] - arr.frame[idx - k] == k
        keep = idx[(window_bad == 0) & contiguous & vm[idx]]
        parts["hist"].append(np.stack([S[keep - k + j] for j in range(k)], axis=1) if k
                             else np.empty((len(keep), 0, S.shape[1])))
        parts["motor"].append(M[keep])
        parts["next"].append(S[keep])
        parts["session"].append(np.full(len(keep), sid, dtype="O"))
        parts["frame"].append(arr.frame[keep].astype(np.int64))

    def cat(key: str, shape: tuple[int, ...], dtype: Any = np.float64) -> np.ndarray:
        return np.concatenate(parts[key]) if parts[key] else np.empty(shape, dtype)

    s_names = names.get(state, (s_set.names, ""))[0]
    m_names = names.get(motor, (m_set.names, ""))[0]
    return Transitions(state, motor, k, object,
                       cat("hist", (0, k, len(s_names))).astype(np.float64),
                       cat("motor", (0, len(m_names))).astype(np.float64),
                       cat("next", (0, len(s_names))).astype(np.float64),
                       cat("session", (0,), "O"), cat("frame", (0,), np.int64),
                       s_names, m_names)
