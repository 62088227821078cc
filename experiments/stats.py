"""Statistics of the competition experiments: t-tests, sliding-window decisions, confusion matrices.

Everything here is computed from the per-frame values an experiment stores in results.json, so the tests can
recompute each figure from there.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def t_test(a: np.ndarray, b: np.ndarray) -> dict[str, Any]:
    """Two-tailed independent-samples t-test of `a` against `b` (Student's, pooled variance, as the thesis).

    Returns:
        t, df (= len(a) + len(b) - 2), p (two-tailed; 0.0 where it underflows a double), the means and sizes.
    """
    from scipy import stats

    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    res = stats.ttest_ind(a, b, equal_var=True)
    return {"t": float(res.statistic), "df": int(len(a) + len(b) - 2), "p": float(res.pvalue),
            "mean_a": float(a.mean()), "mean_b": float(b.mean()), "n_a": int(len(a)), "n_b": int(len(b))}


def p_text(p: float | None) -> str:
    """A p-value for a report: ``< 1e-300`` where it underflowed, else 3 significant digits."""
    if p is None:
        return "–"
    if p == 0.0:
        return "< 1e-300"
    return f"{p:.3g}"


def window_means(frames: np.ndarray, errors: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean of each column of (n, p) `errors` over the frames in (f - window, f], for every frame f of
    `frames` (n,) (sorted, one session) from `frames[0] + window - 1` on, the first frame with a full window.

    Returns:
        (m,) the window-end frames and (m, p) the window means (a window holds at least its own frame).
    """
    frames = np.asarray(frames, np.int64)
    errors = np.asarray(errors, np.float64).reshape(len(frames), -1)
    c = np.vstack([np.zeros((1, errors.shape[1])), np.cumsum(errors, axis=0)])
    ends = np.flatnonzero(frames >= frames[0] + window - 1) if len(frames) else np.empty(0, np.int64)
    lo = np.searchsorted(frames, frames[ends] - window + 1, side="left")
    hi = ends + 1
    return frames[ends], (c[hi] - c[lo]) / (hi - lo)[:, None]


def confusion(actual: Sequence[str], predicted: Sequence[str], labels: Sequence[str]) -> dict[str, Any]:
    """Confusion matrix in percent of each actual class (rows: actual, columns: predicted; each row with a
    sample sums to 100), the counts, and the accuracy (share of samples predicted right)."""
    actual, predicted = np.asarray(actual, dtype=object), np.asarray(predicted, dtype=object)
    counts = np.array([[int(np.sum((actual == a) & (predicted == p))) for p in labels] for a in labels])
    rows = counts.sum(axis=1, keepdims=True)
    percent = np.where(rows > 0, 100.0 * counts / np.maximum(rows, 1), np.nan)
    return {"labels": list(labels), "counts": counts.tolist(), "percent": percent.tolist(),
            "accuracy": float(np.mean(actual == predicted)) if len(actual) else None, "n": int(len(actual))}
