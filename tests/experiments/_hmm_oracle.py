"""The recognition tests' oracle: the HMM's transition matrix counted again from the training segments and every
scoring rule's winners recomputed by loops (the HMM in log space with logsumexp). Independent of
`sensorimotor.experiments` on purpose: it must not share a line with the code it checks."""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp


def oracle_matrix(ds, files, classes, *, by_target):
    """The HMM's transitions by hand from the training segments of `files` (class = action, or action-target with
    `by_target`): stay 1 - 1/mean duration, switch in proportion to the successor counts + 1."""
    from sensorimotor.experiments.sessions import session_ids

    ids = session_ids(ds)
    seg = ds.segments.to_pandas()
    durations = {c: [] for c in classes}
    succ = {(a, b): 0 for a in classes for b in classes}
    for f in files:
        rows = seg[seg.session == ids[f]].sort_values("start_frame")
        labs = [f"{r.action}-{r.target}" if by_target else r.action for r in rows.itertuples()]
        labs = [c for c in labs if c in classes]
        for r in rows.itertuples():
            c = f"{r.action}-{r.target}" if by_target else r.action
            if c in classes:
                durations[c].append(r.end_frame - r.start_frame)
        for a, b in zip(labs, labs[1:]):
            succ[a, b] += a != b
    A = np.zeros((len(classes), len(classes)))
    for i, a in enumerate(classes):
        q = 1 / np.mean(durations[a])
        w = np.array([0.0 if a == b else succ[a, b] + 1 for b in classes])
        A[i] = q * w / w.sum()
        A[i, i] = 1 - q
    return A


def _read(name):
    """(hmm shape or None, evidence, motor, moving) of a rule name, read again here."""
    shape = None
    if name.startswith("hmm"):
        head, name = name.split("-", 1)
        shape = int(head[3:]) if head != "hmm" else 1
    moving = name.endswith("-moving")
    if moving:
        name = name[: -len("-moving")]
    motor = name.endswith("+motor")
    return shape, name.replace("+motor", ""), motor, moving


def oracle_chain(A, m):
    """The Erlang chain by its definition, state (class c, stage j) -> index c * m + j: a stage is left with
    probability m / D_c (D_c = 1 / (1 - A_cc), at most 1), to the next stage or, from the last, to the first stage of
    another class d in proportion to A_cd."""
    p = len(A)
    T = np.zeros((p * m, p * m))
    for c in range(p):
        leave = min(m / (1 / (1 - A[c, c])), 1.0)
        others = sum(A[c, d] for d in range(p) if d != c)
        for j in range(m):
            T[c * m + j, c * m + j] = 1 - leave
            if j + 1 < m:
                T[c * m + j, c * m + j + 1] = leave
            else:
                for d in range(p):
                    if d != c:
                        T[c * m + j, d * m] = leave * A[c, d] / others
    return T


def oracle_winners(s, rule, A):
    """Winners of `rule` (name, parameter) on a stored session `s`, by loops (window rules: the least mean evidence
    over the last p rows; HMM rules: the filter in log space over the Erlang stages, summed per class)."""
    names = s["candidates"]
    e = np.column_stack([s["errors"][c] for c in names])
    logdet = np.array([s["logdet"][c] for c in names])
    name, p = rule
    shape, evidence, motor, moving = _read(name)
    if evidence == "mahalanobis":
        v = 0.5 * e ** 2 if shape else e.copy()
    else:
        v = 0.5 * e ** 2 + 0.5 * logdet
    if motor:
        em = np.column_stack([s["errors_motor"][c] for c in names])
        v = v + 0.5 * em ** 2 + (0.5 * np.array([s["logdet_motor"][c] for c in names]) if evidence == "loglik" else 0)
    if shape is None:
        return [names[int(np.argmin(v[max(0, i - p + 1): i + 1].mean(axis=0)))] for i in range(len(v))]
    if moving:
        v[~np.asarray(s["moving"])] = 0.0
    T1 = oracle_chain(np.asarray(A, float), shape)
    k = len(names) * shape
    log_alpha = np.full(k, -np.log(k))
    out, prev, logT = [], s["frames"][0] - 1, {}
    for t, f in enumerate(s["frames"]):
        if f - prev not in logT:
            with np.errstate(divide="ignore"):
                logT[f - prev] = np.log(np.linalg.matrix_power(T1, f - prev))
        log_alpha = logsumexp(log_alpha[:, None] + logT[f - prev], axis=0) - p * np.repeat(v[t], shape)
        prev = f
        log_alpha -= logsumexp(log_alpha)
        post = logsumexp(log_alpha.reshape(len(names), shape), axis=1)
        out.append(names[int(np.argmax(post))])
    return out
