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
- ``+motor`` after the evidence (``"loglik+motor"``, ``"hmm-loglik+motor-moving"``...): the evidence adds the
  inverse model's part, the Mahalanobis error e_M of its command M* from the observed motor M(t−1) in units of
  its own residuals on the training set (`errors_motor`, `logdet_motor`): ½ e_M² (+ ½ log det Σ_M), the two
  residuals taken as independent. Without it a pair that reconstructs any relation from any M* (the approach pair
  fed the other object's relation) is not caught out by the command it had to assume.
- ``hmm<m>-`` instead of ``hmm-`` (``"hmm4-loglik-moving"``): the chain's segment durations are Erlang with shape m
  (each candidate m stages in series with the same mean duration; m = 1 is the geometric duration above). The
  training segments' durations are regular, so a segment that has lasted its usual time is likely to end: the
  filter switches sooner at a new segment's start (`erlang_chain`).

Every choice (rule, parameter, backend) is made by `choose` on validation sessions; ties go to the first row.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

WINDOW_RULES = ("mahalanobis", "loglik", "loglik+motor")
#: The HMM rules of the thesis-era grid (geometric durations, the pairs' state errors only).
HMM_RULES = ("hmm-loglik", "hmm-mahalanobis", "hmm-loglik-moving", "hmm-mahalanobis-moving")
RULES = WINDOW_RULES[:2] + HMM_RULES


class RuleSpec(NamedTuple):
    """A rule's name read: `shape` None for a window rule, else the HMM's Erlang shape m."""

    shape: int | None
    evidence: str
    motor: bool
    moving: bool


def parse_rule(name: str) -> RuleSpec:
    """Read a rule name (``[hmm[<m>]-]{mahalanobis|loglik}[+motor][-moving]``).

    Raises:
        SensorimotorError: a name of no rule.
    """
    from sensorimotor.errors import SensorimotorError

    rest, shape = name, None
    if name.startswith("hmm"):
        head, _, rest = name.partition("-")
        digits = head[3:]
        shape = int(digits) if digits.isdigit() and int(digits) > 0 else (1 if digits == "" else 0)
    moving = rest.endswith("-moving")
    rest = rest.removesuffix("-moving")
    motor = rest.endswith("+motor")
    evidence = rest.removesuffix("+motor")
    if shape == 0 or evidence not in ("mahalanobis", "loglik") or (shape is None and (moving or (
            motor and evidence == "mahalanobis"))):
        raise SensorimotorError(f"no recognition rule {name!r}: choose one of "
                                "[hmm[<m>]-]{mahalanobis|loglik}[+motor][-moving] (window rules: mahalanobis, "
                                "loglik, loglik+motor)")
    return RuleSpec(shape, evidence, motor, moving)


def hmm_rules(shapes: Sequence[int] = (1,), motor: bool = True) -> tuple[str, ...]:
    """Every HMM rule name for the Erlang `shapes`, with and without the motor evidence."""
    out = []
    for m in shapes:
        head = "hmm" if m == 1 else f"hmm{m}"
        for ev in ("loglik", "mahalanobis"):
            for mot in (("", "+motor") if motor else ("",)):
                for mov in ("", "-moving"):
                    out.append(f"{head}-{ev}{mot}{mov}")
    return tuple(out)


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


def erlang_chain(A: np.ndarray, shape: int) -> np.ndarray:
    """(p m, p m) chain whose candidate c has m stages in series (rows and columns c·m + j): each stage left at rate
    m (1 − A_cc) (capped at 1), so that a segment's duration is Erlang(m) with the mean 1 / (1 − A_cc) of `A`; the
    last stage moves to the first stage of candidate d ≠ c in proportion to A_cd. Shape 1 is `A` itself."""
    A = np.asarray(A, np.float64)
    p, m = len(A), int(shape)
    if m == 1:
        return A
    B = np.zeros((p * m, p * m))
    for c in range(p):
        rate = min(m * (1.0 - A[c, c]), 1.0)
        off = A[c].copy()
        off[c] = 0.0
        off = off / off.sum() if off.sum() > 0 else off
        for j in range(m):
            i = c * m + j
            B[i, i] = 1.0 - rate
            if j < m - 1:
                B[i, i + 1] = rate
            else:
                B[i, np.arange(p) * m] += rate * off
    return B


def hmm_filter(nll_: np.ndarray, frames: np.ndarray, A: np.ndarray, beta: float, shape: int = 1) -> np.ndarray:
    """(n, p) filtered probabilities P(candidate at row t | rows ≤ t) of the chain `A` (p, p) with emissions
    exp(−β nll), starting uniform; `frames` (n,) sorted frame numbers (a gap of g frames is A^g); with `shape` m > 1
    the chain is `erlang_chain(A, m)` (start uniform over every stage), its stages summed per candidate."""
    return hmm_filter_batch(-float(beta) * np.asarray(nll_, np.float64)[None], frames, A, shape)[0]


def hmm_filter_batch(loglik: np.ndarray, frames: np.ndarray, A: np.ndarray, shape: int = 1) -> np.ndarray:
    """(s, n, p) filtered probabilities of `hmm_filter` for s settings at once that share the chain, the shape and
    the frames: `loglik` (s, n, p) each setting's log emissions −β nll. One pass over the frames, numpy over
    settings × states (the validate stage filters ~50 settings per session and shape)."""
    ll = np.asarray(loglik, np.float64)
    s, n, p = ll.shape
    m = int(shape)
    B = erlang_chain(A, m)
    # Frame-major, so that each step reads one contiguous (s, p m) block.
    ll = np.ascontiguousarray(np.repeat(ll, m, axis=2).transpose(1, 0, 2))
    out = np.empty((n, s, p * m))
    alpha = np.full((s, p * m), 1.0 / (p * m))
    gaps = np.r_[1, np.diff(np.asarray(frames, np.int64))] if n else np.empty(0, np.int64)
    powers: dict[int, np.ndarray] = {}
    for t in range(n):
        g = max(int(gaps[t]), 1)
        if g not in powers:
            powers[g] = np.linalg.matrix_power(B, g)
        # A stack of s row-vector products (one gemv each, as the one-setting filter did), not one (s, k) @ (k, k)
        # product: that sums in another order and would move the probabilities by an ulp.
        a = np.log(np.maximum((alpha[:, None, :] @ powers[g])[:, 0, :], 1e-300)) + ll[t]
        a = np.exp(a - a.max(axis=1, keepdims=True))
        alpha = a / a.sum(axis=1, keepdims=True)
        out[t] = alpha
    return out.reshape(n, s, p, m).sum(axis=3).transpose(1, 0, 2)


def _evidence(session: dict[str, Any], name: str) -> np.ndarray:
    """(n, p) per-frame evidence of `session`'s candidates for the rule named `name` (lower: likelier)."""
    spec = parse_rule(name)
    names = session["candidates"]
    e = np.column_stack([session["errors"][c] for c in names])
    if spec.evidence == "mahalanobis":
        v = 0.5 * e ** 2 if spec.shape else e
    else:
        v = nll(e, np.array([session["logdet"][c] for c in names]))
    if spec.motor:
        em = np.column_stack([session["errors_motor"][c] for c in names])
        v = v + (nll(em, np.array([session["logdet_motor"][c] for c in names])) if spec.evidence == "loglik"
                 else 0.5 * em ** 2)
    if spec.moving:
        v = np.where(np.asarray(session["moving"], bool)[:, None], v, 0.0)
    return v


def probabilities(session: dict[str, Any], rule: Sequence[Any], A: np.ndarray) -> np.ndarray:
    """(n, p) per-frame probabilities of `session`'s candidates under `rule` (window rules: normalised inverse
    smoothed error, or softmax of the smoothed negative log-likelihood; HMM: the filtered probabilities)."""
    from sensorimotor.experiments.recognition import smoothed
    from sensorimotor.training._compete import probabilities_from_errors

    name, param = rule
    spec = parse_rule(name)
    v = _evidence(session, name)
    if name == "mahalanobis":
        return probabilities_from_errors(smoothed(v, int(param)))
    if spec.shape is None:
        s = -smoothed(v, int(param))
        s = np.exp(s - s.max(axis=1, keepdims=True))
        return s / s.sum(axis=1, keepdims=True)
    return hmm_filter(v, np.asarray(session["frames"]), A, float(param), spec.shape)


def winners(session: dict[str, Any], rule: Sequence[Any], A: np.ndarray) -> list[str]:
    """Each frame's winner under `rule`: the least smoothed error / negative log-likelihood, or the HMM's most
    probable candidate."""
    from sensorimotor.experiments.recognition import smoothed

    name, param = rule
    if parse_rule(name).shape is None:
        score = smoothed(_evidence(session, name), int(param))
    else:
        score = -probabilities(session, rule, A)
    return np.asarray(session["candidates"], dtype=object)[np.argmin(score, axis=1)].tolist()


def winners_grid(session: dict[str, Any], grid: Sequence[Sequence[Any]], A: np.ndarray) -> list[list[str]]:
    """`winners(session, rule, A)` for every rule of `grid`, in grid order: the HMM rules of one Erlang shape are
    filtered together (`hmm_filter_batch`), each rule's evidence computed once."""
    names = np.asarray(session["candidates"], dtype=object)
    out: list[list[str]] = [[] for _ in grid]
    evidence: dict[str, np.ndarray] = {}
    by_shape: dict[int, list[int]] = {}
    for i, (name, param) in enumerate(grid):
        shape = parse_rule(name).shape
        if shape is None:
            out[i] = winners(session, (name, param), A)
        else:
            by_shape.setdefault(shape, []).append(i)
            if name not in evidence:
                evidence[name] = _evidence(session, name)
    frames = np.asarray(session["frames"])
    for shape, rows in by_shape.items():
        ll = np.stack([-float(grid[i][1]) * evidence[grid[i][0]] for i in rows])
        prob = hmm_filter_batch(ll, frames, A, shape)
        for j, i in enumerate(rows):
            out[i] = names[np.argmin(-prob[j], axis=1)].tolist()
    return out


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
    """Every (rule, parameter) tried on validation, in table order (window rules take the windows, HMM rules the
    tempering βs)."""
    grid: list[list[Any]] = []
    for r in rules:
        grid += [[r, int(w)] for w in windows] if parse_rule(r).shape is None else [[r, float(b)] for b in betas]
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
