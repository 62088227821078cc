"""Statistics of the experiments: t-tests, sliding-window decisions, confusion matrices, bootstrap intervals over
independent units, effect sizes and the Holm correction.

Everything here is computed from the per-frame values an experiment stores in results.json, so the tests can
recompute each figure from there.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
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


def bootstrap_ci(values: Any, stat: Callable[[np.ndarray], float] = np.mean, n: int = 2000, level: float = 0.95,
                 rng: np.random.Generator | None = None) -> dict[str, Any]:
    """Percentile bootstrap confidence interval of `stat` over independent units.

    Args:
        values: (m,) one value per independent unit (a stroke, a trajectory, a target), or (m, d) rows resampled
            together (then `stat` takes the (m, d) array).
        stat: the statistic of a resample (axis 0 = units).
        n: bootstrap resamples.
        level: the interval's coverage (0.95: the 2.5 and 97.5 percentiles).
        rng: a seeded generator (every random choice of the project is seeded); None means seed 0.

    Returns:
        {"estimate": stat(values), "low", "high", "level", "n_units", "n_boot"}; low/high None for fewer than 2
        units.
    """
    x = np.asarray(values, np.float64)
    if rng is None:
        rng = np.random.default_rng(0)
    m = len(x)
    out: dict[str, Any] = {"estimate": float(stat(x)) if m else None, "low": None, "high": None,
                           "level": level, "n_units": int(m), "n_boot": int(n)}
    if m < 2:
        return out
    idx = rng.integers(0, m, size=(n, m))
    boots = np.array([stat(x[i]) for i in idx], np.float64)
    alpha = (1.0 - level) / 2
    out["low"], out["high"] = (float(v) for v in np.percentile(boots, [100 * alpha, 100 * (1 - alpha)]))
    return out


def cohens_d(a: Any, b: Any) -> float | None:
    """Cohen's d of `a` against `b`: (mean a - mean b) / pooled standard deviation (ddof 1); None if undefined."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if len(a) < 2 or len(b) < 2:
        return None
    sp = np.sqrt(((len(a) - 1) * a.var(ddof=1) + (len(b) - 1) * b.var(ddof=1)) / (len(a) + len(b) - 2))
    return float((a.mean() - b.mean()) / sp) if sp > 0 else None


def paired_d(diff: Any) -> float | None:
    """Effect size of paired differences (d_z): mean / standard deviation (ddof 1); None if undefined."""
    d = np.asarray(diff, np.float64)
    if len(d) < 2 or d.std(ddof=1) == 0:
        return None
    return float(d.mean() / d.std(ddof=1))


def holm(p_values: Sequence[float], alpha: float = 0.05) -> dict[str, Any]:
    """Holm–Bonferroni step-down correction of m p-values.

    Returns:
        {"adjusted": (m,) adjusted p-values (monotone, ≤ 1, in the input order), "reject": (m,) bools at `alpha`}.
    """
    p = np.asarray(p_values, np.float64)
    m = len(p)
    order = np.argsort(p, kind="stable")
    adj_sorted = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * p[order]))
    adjusted = np.empty(m)
    adjusted[order] = adj_sorted
    return {"adjusted": adjusted.tolist(), "reject": (adjusted <= alpha).tolist(), "alpha": alpha}


def unit_effect(own: Any, other: Any, rng: np.random.Generator, n: int = 2000) -> dict[str, Any]:
    """Per independent unit, the difference `other - own` of two paired means (positive = own better): its mean
    with a bootstrap CI, d_z, and the share of units with a positive difference."""
    own, other = np.asarray(own, np.float64), np.asarray(other, np.float64)
    diff = other - own
    ci = bootstrap_ci(diff, n=n, rng=rng)
    return {"mean_diff": ci["estimate"], "ci": [ci["low"], ci["high"]], "d_z": paired_d(diff),
            "n_units": int(len(diff)), "share_positive": float(np.mean(diff > 0)) if len(diff) else None}


def bootstrap_diff(a: Any, b: Any, n: int = 2000, level: float = 0.95,
                   rng: np.random.Generator | None = None) -> dict[str, Any]:
    """Percentile bootstrap CI of mean(a) - mean(b) for two independent groups of units (each resampled within
    itself), with Cohen's d beside; low/high None when a group has fewer than 2 units."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if rng is None:
        rng = np.random.default_rng(0)
    out: dict[str, Any] = {"estimate": float(a.mean() - b.mean()) if len(a) and len(b) else None, "low": None,
                           "high": None, "level": level, "n_a": int(len(a)), "n_b": int(len(b)), "n_boot": int(n),
                           "d": cohens_d(a, b)}
    if len(a) < 2 or len(b) < 2:
        return out
    boots = a[rng.integers(0, len(a), (n, len(a)))].mean(axis=1) - b[rng.integers(0, len(b), (n, len(b)))].mean(axis=1)
    alpha = (1.0 - level) / 2
    out["low"], out["high"] = (float(v) for v in np.percentile(boots, [100 * alpha, 100 * (1 - alpha)]))
    return out


def strokes(x: Any, tol: float = 0.005, min_frames: int = 3) -> np.ndarray:
    """(n,) stroke index per frame of a back-and-forth path from its (n,) coordinate along the stroke (m): a new
    stroke starts where the motion reverses by more than `tol` from the running extreme (hysteresis: detection
    noise does not split a stroke); -1 marks the frames of strokes shorter than `min_frames`."""
    x = np.asarray(x, np.float64)
    ids = np.zeros(len(x), np.int64)
    cur, direction, hi, lo = 0, 0, -np.inf, np.inf
    for i, v in enumerate(x):
        hi, lo = max(hi, v), min(lo, v)
        if direction >= 0 and v < hi - tol:
            cur, direction, lo = (cur + 1 if direction else cur), -1, v
        elif direction <= 0 and v > lo + tol:
            cur, direction, hi = (cur + 1 if direction else cur), 1, v
        ids[i] = cur
    if len(x):
        counts = np.bincount(ids)
        ids[counts[ids] < min_frames] = -1
    return ids
