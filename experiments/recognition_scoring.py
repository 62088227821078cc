"""Deciding, per frame, which candidate a recognition experiment's pairs recognise, from the stored per-frame
Mahalanobis errors e (n, p) and the log-determinants of the pairs' residual covariances; the baselines; per-segment
effects with bootstrap intervals.

Rules (a rule is ``(name, parameter)``):

- ``("mahalanobis", w)``: the least e averaged over the last w frames (the thesis' error, smoothed).
- ``("loglik", w)``: the least negative Gaussian log-likelihood ½ e² + ½ log det Σ averaged over the last w frames
  (the right comparison of models with different residual covariances: a loose pair no longer wins by being loose).
- ``("hmm", β)``: an HMM forward filter over the candidates: emissions exp(−β (½ e² + ½ log det Σ)) (β < 1 tempers
  the likelihood of autocorrelated frames), transitions "stay, or switch to any other candidate" with the switching
  rate q per frame from the training segments' mean duration (q = 1 / frames); a gap of g frames between stored
  rows is g steps of the chain. The winner is the candidate of highest filtered probability (causal).

Every choice (rule, parameter, backend) is made by `choose` on validation sessions; ties go to the first row.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

RULES = ("mahalanobis", "loglik", "hmm")


def nll(errors: np.ndarray, logdet: np.ndarray) -> np.ndarray:
    """(n, p) negative log-likelihood (without the constant) of Mahalanobis errors (n, p), log det Σ (p,)."""
    return 0.5 * np.asarray(errors, np.float64) ** 2 + 0.5 * np.asarray(logdet, np.float64)[None, :]


def hmm_filter(nll_: np.ndarray, frames: np.ndarray, switch: float, beta: float) -> np.ndarray:
    """(n, p) filtered probabilities P(candidate at row t | rows ≤ t) of the switching chain described above,
    starting uniform; `frames` (n,) sorted frame numbers (gaps are several steps)."""
    n, p = nll_.shape
    out = np.empty((n, p))
    alpha = np.full(p, 1.0 / p)
    lam = 1.0 - switch * p / (p - 1) if p > 1 else 1.0
    gaps = np.r_[1, np.diff(np.asarray(frames, np.int64))] if n else np.empty(0, np.int64)
    loglik = -beta * nll_
    for t in range(n):
        stay = 1.0 / p + (1.0 - 1.0 / p) * lam ** max(int(gaps[t]), 1)
        move = (1.0 - stay) / (p - 1) if p > 1 else 0.0
        prior = move + (stay - move) * alpha
        a = np.log(np.maximum(prior, 1e-300)) + loglik[t]
        a = np.exp(a - a.max())
        alpha = a / a.sum()
        out[t] = alpha
    return out


def probabilities(session: dict[str, Any], rule: Sequence[Any], switch: float) -> np.ndarray:
    """(n, p) per-frame probabilities of `session`'s candidates under `rule` (window rules: normalised inverse
    smoothed error, or softmax of the smoothed negative log-likelihood; HMM: the filtered probabilities)."""
    from sensorimotor.experiments.recognition import smoothed
    from sensorimotor.training._compete import probabilities_from_errors

    names = session["candidates"]
    e = np.column_stack([session["errors"][c] for c in names])
    name, param = rule
    if name == "mahalanobis":
        return probabilities_from_errors(smoothed(e, int(param)))
    v = nll(e, np.array([session["logdet"][c] for c in names]))
    if name == "loglik":
        s = -smoothed(v, int(param))
        s = np.exp(s - s.max(axis=1, keepdims=True))
        return s / s.sum(axis=1, keepdims=True)
    return hmm_filter(v, np.asarray(session["frames"]), switch, float(param))


def winners(session: dict[str, Any], rule: Sequence[Any], switch: float) -> list[str]:
    """Each frame's winner under `rule`: the least smoothed error / negative log-likelihood, or the HMM's most
    probable candidate."""
    from sensorimotor.experiments.recognition import smoothed

    names = session["candidates"]
    e = np.column_stack([session["errors"][c] for c in names])
    name, param = rule
    if name == "mahalanobis":
        score = smoothed(e, int(param))
    elif name == "loglik":
        score = smoothed(nll(e, np.array([session["logdet"][c] for c in names])), int(param))
    else:
        score = -probabilities(session, rule, switch)
    return np.asarray(names, dtype=object)[np.argmin(score, axis=1)].tolist()


def accuracy(sessions: Sequence[dict[str, Any]], labels: Sequence[str], predicted: Sequence[Sequence[str]]
             ) -> float | None:
    """Share of the scored frames (labelled with one of `labels`) whose prediction is right."""
    right = n = 0
    for s, pred in zip(sessions, predicted):
        for a, p in zip(s["actual"], pred):
            if a in labels:
                n += 1
                right += a == p
    return right / n if n else None


def rule_grid(windows: Sequence[int], betas: Sequence[float], rules: Sequence[str] = RULES) -> list[list[Any]]:
    """Every (rule, parameter) tried on validation, in table order."""
    grid: list[list[Any]] = []
    for r in rules:
        grid += [[r, float(b)] for b in betas] if r == "hmm" else [[r, int(w)] for w in windows]
    return grid


def choose(rows: Sequence[dict[str, Any]], among: Callable[[dict[str, Any]], bool]) -> dict[str, Any]:
    """The row of highest validation accuracy among those `among` accepts (the first of equals)."""
    best: dict[str, Any] | None = None
    for r in rows:
        if among(r) and r["accuracy"] is not None and (best is None or r["accuracy"] > best["accuracy"]):
            best = r
    if best is None:
        from sensorimotor.errors import SensorimotorError

        raise SensorimotorError("no validation frame was scored: record longer validation sessions")
    return best


# -- baselines -----------------------------------------------------------------------------------------------
def class_frames(segments: Any, sessions: Sequence[str], classes: Sequence[str], by_target: bool) -> dict[str, int]:
    """Frames per class in the labelled segments of `sessions` (a segments table as pandas), for the classes."""
    seg = segments[segments.session.isin(list(sessions))]
    out = {c: 0 for c in classes}
    for r in seg.itertuples():
        c = f"{r.action}-{r.target}" if by_target else r.action
        if c in out:
            out[c] += int(r.end_frame - r.start_frame)
    return out


def baselines(train_frames: dict[str, int], sessions: Sequence[dict[str, Any]], labels: Sequence[str]
              ) -> dict[str, Any]:
    """Two rules that never look at a frame's data, scored on the same frames as the model:

    - majority: always the class with most training frames;
    - prior: a guess drawn from the training frames' class frequencies; its expected accuracy is
      Σ_c P_train(c) P_scored(c) (computed exactly, no draw).
    """
    actual = [a for s in sessions for a in s["actual"] if a in labels]
    total = sum(train_frames[c] for c in labels)
    prior = {c: train_frames[c] / total for c in labels} if total else {c: 1 / len(labels) for c in labels}
    majority = max(labels, key=lambda c: (train_frames[c], -list(labels).index(c)))
    n = len(actual)
    share = {c: sum(a == c for a in actual) / n if n else 0.0 for c in labels}
    return {"majority": {"class": majority, "accuracy": share[majority] if n else None},
            "prior": {"probabilities": prior, "accuracy": float(sum(prior[c] * share[c] for c in labels))
                      if n else None},
            "train_frames": {c: train_frames[c] for c in labels}}


# -- per-segment effects -------------------------------------------------------------------------------------
def segment_units(sessions: Sequence[dict[str, Any]], labels: Sequence[str], predicted: Sequence[Sequence[str]],
                  baseline: dict[str, Any]) -> dict[str, np.ndarray]:
    """Per scored segment (the independent unit: one episode of one action): the model's share of right frames,
    the majority rule's and the prior's (expected) share."""
    model, major, prior = [], [], []
    for s, pred in zip(sessions, predicted):
        by: dict[int, list[bool]] = {}
        cls: dict[int, str] = {}
        for a, p, g in zip(s["actual"], pred, s["segment"]):
            if a in labels and g >= 0:
                by.setdefault(g, []).append(a == p)
                cls[g] = a
        for g in sorted(by):
            model.append(float(np.mean(by[g])))
            major.append(float(cls[g] == baseline["majority"]["class"]))
            prior.append(float(baseline["prior"]["probabilities"][cls[g]]))
    return {"model": np.array(model), "majority": np.array(major), "prior": np.array(prior)}


def bootstrap_ci(values: Any, stat: Callable[[np.ndarray], float] = np.mean, n: int = 2000, level: float = 0.95,
                 rng: np.random.Generator | None = None) -> tuple[float, float]:
    """Percentile bootstrap interval of `stat` over independent units `values` (resampled with replacement `n`
    times from the seeded `rng`)."""
    v = np.asarray(values, np.float64)
    rng = rng if rng is not None else np.random.default_rng(0)
    idx = rng.integers(0, len(v), size=(n, len(v)))
    stats = np.array([stat(v[i]) for i in idx])
    lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def effects(units: dict[str, np.ndarray], seed: int, n: int = 2000) -> dict[str, Any]:
    """Mean per-segment accuracy of the model and the baselines, the model's paired advantage over each baseline,
    each with a 95 % percentile bootstrap interval over segments (seeded), and the paired effect size
    d_z = mean(diff) / sd(diff)."""
    out: dict[str, Any] = {"segments": int(len(units["model"]))}
    if not len(units["model"]):
        return out
    for i, (k, v) in enumerate(units.items()):
        out[k] = {"mean": float(v.mean()), "ci95": bootstrap_ci(v, n=n, rng=np.random.default_rng([seed, i]))}
    for i, k in enumerate(("majority", "prior")):
        d = units["model"] - units[k]
        sd = float(d.std(ddof=1)) if len(d) > 1 else 0.0
        out[f"model_minus_{k}"] = {"mean": float(d.mean()),
                                   "ci95": bootstrap_ci(d, n=n, rng=np.random.default_rng([seed, 10 + i])),
                                   "d_z": float(d.mean() / sd) if sd > 0 else None}
    return out
