"""Deciding, per frame, which candidate a recognition experiment's pairs recognise, from the stored per-frame
Mahalanobis errors e (n, p) and the log-determinants of the pairs' residual covariances; the baselines; per-segment
effects with bootstrap intervals.

Rules (a rule is ``(name, parameter)``; all causal, none knows where a segment begins):

- ``("mahalanobis", w)``: the least e averaged over the last w frames (the thesis' error, smoothed).
- ``("loglik", w)``: the least negative Gaussian log-likelihood ½ e² + ½ log det Σ averaged over the last w frames
  (the right comparison of models with different residual covariances: a loose pair no longer wins by being loose).
- ``("hmm-loglik", β)``, ``("hmm-mahalanobis", β)``: an HMM forward filter over the candidates, emissions
  exp(−β (½ e² + ½ log det Σ)) or exp(−β ½ e²) (β < 1 tempers the likelihood of autocorrelated frames; the second
  assumes equal residual volumes); transitions from the training segments (`transition_matrix`): candidate c stays
  with probability 1 − 1 / (its mean segment duration in frames), else moves to the others in proportion to how
  often they followed it; a gap of g frames between stored rows is g steps of the chain. The winner is the
  candidate of highest filtered probability.
- the same with ``-moving`` (``"hmm-loglik-moving"``...): a frame where the effector is at rest (`moving` false) is
  no evidence (every pair predicts "no change" there); the chain carries the belief over it.

Every choice (rule, parameter, backend) is made by `choose` on validation sessions; ties go to the first row.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

WINDOW_RULES = ("mahalanobis", "loglik")
HMM_RULES = ("hmm-loglik", "hmm-mahalanobis", "hmm-loglik-moving", "hmm-mahalanobis-moving")
RULES = WINDOW_RULES + HMM_RULES


def nll(errors: np.ndarray, logdet: np.ndarray) -> np.ndarray:
    """(n, p) negative log-likelihood (without the constant) of Mahalanobis errors (n, p), log det Σ (p,)."""
    return 0.5 * np.asarray(errors, np.float64) ** 2 + 0.5 * np.asarray(logdet, np.float64)[None, :]


def transition_matrix(classes: Sequence[str], mean_frames: dict[str, float],
                      successors: dict[str, dict[str, int]]) -> np.ndarray:
    """(p, p) per-frame transition probabilities (rows: from): stay 1 − 1/duration, the rest shared by the
    successor counts (+1 each, so that no switch is impossible)."""
    p = len(classes)
    A = np.zeros((p, p))
    for i, c in enumerate(classes):
        q = 1.0 / max(float(mean_frames.get(c) or 1.0), 1.0) if p > 1 else 0.0
        counts = np.array([successors.get(c, {}).get(d, 0) + 1.0 if j != i else 0.0 for j, d in enumerate(classes)])
        A[i] = q * counts / counts.sum() if p > 1 else 0.0
        A[i, i] = 1.0 - q
    return A


def hmm_filter(nll_: np.ndarray, frames: np.ndarray, A: np.ndarray, beta: float) -> np.ndarray:
    """(n, p) filtered probabilities P(candidate at row t | rows ≤ t) of the chain `A` (p, p) with emissions
    exp(−β nll), starting uniform; `frames` (n,) sorted frame numbers (a gap of g frames is A^g)."""
    n, p = nll_.shape
    out = np.empty((n, p))
    alpha = np.full(p, 1.0 / p)
    gaps = np.r_[1, np.diff(np.asarray(frames, np.int64))] if n else np.empty(0, np.int64)
    powers: dict[int, np.ndarray] = {}
    loglik = -beta * np.asarray(nll_, np.float64)
    for t in range(n):
        g = max(int(gaps[t]), 1)
        if g not in powers:
            powers[g] = np.linalg.matrix_power(A, g)
        a = np.log(np.maximum(alpha @ powers[g], 1e-300)) + loglik[t]
        a = np.exp(a - a.max())
        alpha = a / a.sum()
        out[t] = alpha
    return out


def _evidence(session: dict[str, Any], name: str) -> np.ndarray:
    names = session["candidates"]
    e = np.column_stack([session["errors"][c] for c in names])
    if "mahalanobis" in name and name != "loglik":
        v = 0.5 * e ** 2 if name.startswith("hmm") else e
    else:
        v = nll(e, np.array([session["logdet"][c] for c in names]))
    if name.endswith("-moving"):
        v = np.where(np.asarray(session["moving"], bool)[:, None], v, 0.0)
    return v


def probabilities(session: dict[str, Any], rule: Sequence[Any], A: np.ndarray) -> np.ndarray:
    """(n, p) per-frame probabilities of `session`'s candidates under `rule` (window rules: normalised inverse
    smoothed error, or softmax of the smoothed negative log-likelihood; HMM: the filtered probabilities)."""
    from sensorimotor.experiments.recognition import smoothed
    from sensorimotor.training._compete import probabilities_from_errors

    name, param = rule
    v = _evidence(session, name)
    if name == "mahalanobis":
        return probabilities_from_errors(smoothed(v, int(param)))
    if name == "loglik":
        s = -smoothed(v, int(param))
        s = np.exp(s - s.max(axis=1, keepdims=True))
        return s / s.sum(axis=1, keepdims=True)
    return hmm_filter(v, np.asarray(session["frames"]), A, float(param))


def winners(session: dict[str, Any], rule: Sequence[Any], A: np.ndarray) -> list[str]:
    """Each frame's winner under `rule`: the least smoothed error / negative log-likelihood, or the HMM's most
    probable candidate."""
    from sensorimotor.experiments.recognition import smoothed

    name, param = rule
    if name in WINDOW_RULES:
        score = smoothed(_evidence(session, name), int(param))
    else:
        score = -probabilities(session, rule, A)
    return np.asarray(session["candidates"], dtype=object)[np.argmin(score, axis=1)].tolist()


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
        grid += [[r, float(b)] for b in betas] if r in HMM_RULES else [[r, int(w)] for w in windows]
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
