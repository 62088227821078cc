"""Competition between internal simulations (thesis Fig. 4.8, 4.25, 4.30).

Several pairs simulate the same observations (action selection, self-other, behaviour recognition), or one pair
simulates each candidate object's hand-object observations (target recognition). Per frame, the candidate with
the lowest simulation error wins.

Probabilities are the normalised inverse errors, p_i = (1/e_i) / sum_j (1/e_j): they sum to 1 per frame, the
lowest error gets the highest probability, and they do not depend on the error's unit or scale (mm or m,
Euclidean or Mahalanobis), which a softmax of -e/τ would. A frame where some candidates have error 0 splits the
probability equally among them. `method="softmax"` with a `temperature` (in error units) is offered as well.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sensorimotor.errors import ConfigError, ModelError
from sensorimotor.training._pair import ModelPair

METHODS = ("inverse", "softmax")


@dataclass(frozen=True)
class Competition:
    """Per-frame outcome of a competition between p candidates over n frames.

    Attributes:
        errors: (n, p) simulation errors (smoothed when a window was given).
        winner: (n,) int index of the candidate with the lowest error.
        probabilities: (n, p) normalised, each row sums to 1.
        names: (p,) candidate names.
    """

    errors: np.ndarray
    winner: np.ndarray
    probabilities: np.ndarray
    names: tuple[str, ...]

    @property
    def winner_names(self) -> np.ndarray:
        """(n,) name of each frame's winner."""
        return np.asarray(self.names, dtype=object)[self.winner]

    def shares(self) -> dict[str, float]:
        """Fraction of frames each candidate wins."""
        counts = np.bincount(self.winner, minlength=len(self.names)) / max(len(self.winner), 1)
        return dict(zip(self.names, counts.tolist()))


def moving_average(errors: np.ndarray, window: int, groups: np.ndarray | None = None) -> np.ndarray:
    """Trailing (causal) mean over the last `window` frames of each column of (n, p) `errors`.

    The first frames of each group (e.g. session) average the frames seen so far; no window crosses a group.
    """
    errors = np.asarray(errors, dtype=np.float64)
    if groups is None:
        starts = np.array([0, len(errors)])
    else:
        groups = np.asarray(groups)
        change = np.flatnonzero(groups[1:] != groups[:-1]) + 1
        starts = np.concatenate([[0], change, [len(errors)]])
    out = np.empty_like(errors)
    for a, b in zip(starts[:-1], starts[1:]):
        c = np.cumsum(np.vstack([np.zeros((1, errors.shape[1])), errors[a:b]]), axis=0)
        i = np.arange(1, b - a + 1)
        lo = np.maximum(i - window, 0)
        out[a:b] = (c[i] - c[lo]) / (i - lo)[:, None]
    return out


def probabilities_from_errors(errors: np.ndarray, method: str = "inverse",
                              temperature: float | None = None) -> np.ndarray:
    """(n, p) probabilities from (n, p) non-negative errors (see the module docstring)."""
    errors = np.asarray(errors, dtype=np.float64)
    if method == "softmax":
        if temperature is None or temperature <= 0:
            raise ConfigError(f"method 'softmax' needs a temperature > 0 (error units), got {temperature!r}")
        z = -errors / temperature
        z -= z.max(axis=1, keepdims=True)
        e = np.exp(z)
        return e / e.sum(axis=1, keepdims=True)
    if method != "inverse":
        raise ConfigError(f"probability method {method!r} is unknown: use one of {', '.join(map(repr, METHODS))}")
    with np.errstate(divide="ignore"):
        inv = 1.0 / errors
    exact = np.isinf(inv)
    rows = exact.any(axis=1)
    inv[rows] = exact[rows]
    return inv / inv.sum(axis=1, keepdims=True)


def compete(pairs: ModelPair | Sequence[ModelPair],
            observations: tuple[np.ndarray, np.ndarray] | Sequence[tuple[np.ndarray, np.ndarray]], *,
            smoothing: int | None = None, names: Sequence[str] | None = None, groups: np.ndarray | None = None,
            method: str = "inverse", temperature: float | None = None) -> Competition:
    """Simulate every candidate on its observations and rank them per frame.

    Args:
        pairs: the competing pairs, or one pair used for every candidate.
        observations: one ``(S_hist, S_next)`` shared by all pairs, or a list of them, one per candidate
            (e.g. one per object: the same pair fed each object's hand-object transitions). S_hist is
            (n, k, ds) or (n, k*ds), S_next (n, ds); every candidate has the same n frames.
        smoothing: window (frames) of a trailing moving average of the errors, or None.
        names: candidate names (default: the pairs' names, suffixed ``#i`` when repeated).
        groups: (n,) labels (e.g. session ids) that smoothing windows must not cross.
        method / temperature: how errors become probabilities (module docstring).

    Returns:
        The per-frame errors, winners and probabilities.
    """
    pair_list = [pairs] if isinstance(pairs, ModelPair) else list(pairs)
    if isinstance(observations, tuple) and len(observations) == 2 and not isinstance(observations[0], tuple):
        obs_list = [observations]
    else:
        obs_list = list(observations)
    p = max(len(pair_list), len(obs_list))
    if not pair_list or not obs_list or len(pair_list) not in (1, p) or len(obs_list) not in (1, p):
        raise ConfigError(f"compete needs as many pairs as observations (or one of either), got "
                          f"{len(pair_list)} pairs and {len(obs_list)} observations")
    pair_list = pair_list * p if len(pair_list) == 1 else pair_list
    obs_list = obs_list * p if len(obs_list) == 1 else obs_list
    results = [pair.simulate(*obs) for pair, obs in zip(pair_list, obs_list)]
    sizes = {len(r.error) for r in results}
    if len(sizes) != 1:
        raise ModelError(f"every candidate needs the same frames, got frame counts {sorted(sizes)}")
    errors = np.column_stack([r.error for r in results]) if results else np.empty((0, 0))
    if smoothing is not None:
        if int(smoothing) < 1:
            raise ConfigError(f"smoothing window must be >= 1 frame or None, got {smoothing!r}")
        errors = moving_average(errors, int(smoothing), groups)
    if names is None:
        base = [pr.name for pr in pair_list]
        names = [f"{b}#{i}" if base.count(b) > 1 else b for i, b in enumerate(base)]
    elif len(names) != p:
        raise ConfigError(f"compete got {len(names)} names for {p} candidates")
    return Competition(errors, np.argmin(errors, axis=1), probabilities_from_errors(errors, method, temperature),
                       tuple(names))
