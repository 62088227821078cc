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


def oracle_winners(s, rule, A):
    """Winners of `rule` (name, parameter) on a stored session `s`, by loops."""
    names = s["candidates"]
    e = np.column_stack([s["errors"][c] for c in names])
    logdet = np.array([s["logdet"][c] for c in names])
    name, p = rule
    if name in ("mahalanobis", "loglik"):
        v = e if name == "mahalanobis" else 0.5 * e ** 2 + 0.5 * logdet
        return [names[int(np.argmin(v[max(0, i - p + 1): i + 1].mean(axis=0)))] for i in range(len(v))]
    v = 0.5 * e ** 2 + (0.5 * logdet if "loglik" in name else 0.0)
    if name.endswith("-moving"):
        v[~np.asarray(s["moving"])] = 0.0
    log_alpha = np.full(len(names), -np.log(len(names)))
    out, prev = [], s["frames"][0] - 1
    for t, f in enumerate(s["frames"]):
        T = np.linalg.matrix_power(A, f - prev)
        prev = f
        log_alpha = logsumexp(log_alpha[:, None] + np.log(T), axis=0) - p * v[t]
        log_alpha -= logsumexp(log_alpha)
        out.append(names[int(np.argmax(log_alpha))])
    return out
