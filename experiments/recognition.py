"""Behaviour recognition by competing internal simulations (thesis 4.3.5, Figs. 4.25, 4.30): the machinery shared by
`recognition-self` and `recognition-demo`.

One pair per action (and, with several objects, each pair fed each object's hand–object relation: one candidate
per action × object) simulates every frame of a test session; the per-frame simulation errors are Mahalanobis
distances in units of each pair's own residuals on its training set (`training.residual_covariance`); a rule of
`recognition_scoring` (smoothed error, smoothed log-likelihood, HMM filter; all causal, none knows where a segment
begins) chosen on validation sessions decides each frame's winner. Frames are scored where the session labels a
segment of one of the candidate classes and every candidate has a transition.

Stages: record-train, record-validate -> dataset -> models -> validate -> record-test -> dataset-test: the test
sessions are recorded (and read) only after the validate stage has frozen every choice.

Everything the report says is computed from what `results.json` stores per test session: the frames, their labels
(class, frames since the segment began, segment index), every candidate's raw per-frame error, the log-determinants
and the winner.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments import report as R
from sensorimotor.experiments.stats import confusion

#: Bins (s since the segment began) of the early-recognition table.
EARLY_BINS_S = (0.0, 0.2, 0.4, 0.8, 1.2, 2.0, math.inf)


def where_sessions(ds: Any, files: Sequence[str]) -> str:
    """`session IN (...)` for the sessions recorded from `files` (file names)."""
    from sensorimotor.experiments.sessions import session_ids

    ids = session_ids(ds)
    return "session IN (" + ", ".join(f"'{ids[f]}'" for f in files) + ")"


def session_id(ds: Any, file: str) -> str:
    """The session id of the session recorded from `file` (a file name)."""
    from sensorimotor.experiments.sessions import session_ids

    return session_ids(ds)[file]


def seed_sets(train: range, validate: range, test: range) -> dict[str, frozenset[int]]:
    """The seeds of every recording a run makes, by role (`Config.seed_sets`)."""
    return {"train": frozenset(train), "validate": frozenset(validate), "test": frozenset(test)}


def check_seed_sets(sets: dict[str, frozenset[int]]) -> None:
    """Refuse a config whose training, validation and test seeds overlap (naming the role pair and the seeds)."""
    from sensorimotor.errors import UsageError

    roles = list(sets)
    for i, a in enumerate(roles):
        if not sets[a]:
            raise UsageError(f"no {a} seeds: give at least one {a} session")
        for b in roles[i + 1:]:
            both = sets[a] & sets[b]
            if both:
                raise UsageError(f"{a} seeds and {b} seeds overlap at {sorted(both)}: choose disjoint seeds")


def collect_sessions(run: Any, plan: dict[str, list[tuple[Any, str]]], what: str, dataset: str = "dataset",
                     deps: Sequence[str] = ()) -> tuple[Path, dict[str, Any]]:
    """Record each part's sessions (`plan`: part -> [(session config, file name)], a stage `record-<part>` each) and
    convert them all into one dataset (stage `dataset`); returns the dataset's path and what was recorded.
    Every stage depends on `deps` as well (the test sessions are recorded only after the `validate` stage)."""
    from sensorimotor.experiments.recording import config_dict, record_configs
    from sensorimotor.experiments.sessions import convert_sessions

    sessions = {}
    for part, items in plan.items():
        def record(folder: Path, items: list[tuple[Any, str]] = items, part: str = part) -> list[dict[str, Any]]:
            return record_configs(run, [(c, folder / f) for c, f in items], f"{part} {what}")

        sessions[part] = run.stage(f"record-{part}", {"sessions": [config_dict(c) for c, _ in items]}, record,
                                   deps=list(deps))
    paths = [run.folder / f"record-{p}" / r["file"] for p in plan for r in sessions[p]]

    def convert(folder: Path) -> dict[str, Any]:
        convert_sessions(run, paths, folder / "ds", "converting")
        return {"files": [p.name for p in paths]}

    run.stage(dataset, {"files": [p.name for p in paths]}, convert, deps=[*deps, *[f"record-{p}" for p in plan]])
    return run.folder / dataset / "ds", {"sessions": sessions,
                                           "files": {p: [r["file"] for r in sessions[p]] for p in plan}}


def concat(parts: Sequence[Any]) -> Any:
    """One `Transitions` from several of the same sets and history (object None when they differ)."""
    from sensorimotor.datasets.transitions import Transitions

    first = parts[0]
    objects = {p.object for p in parts}
    return Transitions(first.state, first.motor, first.history, first.object if len(objects) == 1 else None,
                       *[np.concatenate([getattr(p, k) for p in parts]) for k in
                         ("state_hist", "motor_prev", "state_next", "session", "frame")],
                       first.state_names, first.motor_names)


def training_set(ds: Any, state: str, motor: str, action: str, objects: Sequence[str], files: Sequence[str],
                 samples: int, *, by_target: bool) -> Any:
    """The first `samples` transitions of `action`'s segments in `files` (file order, then frame). With
    `by_target`, each segment's transitions use the relation of the hand to the segment's own target object;
    otherwise to `objects[0]`.

    Raises:
        ModelError: fewer transitions were recorded.
    """
    from sensorimotor.errors import ModelError
    from sensorimotor.experiments.sessions import session_ids

    base = f"{where_sessions(ds, files)} AND action = '{action}'"
    parts = [ds.transitions(state, motor, 1, object=o, where=f"{base} AND target = '{o}'" if by_target else base)
             for o in (objects if by_target else objects[:1])]
    tr = concat(parts)
    rank = {sid: i for i, sid in enumerate(session_ids(ds)[f] for f in files)}
    r = np.array([rank[s] for s in tr.session], np.int64)
    tr = tr.select(np.lexsort((tr.frame, r)))
    if len(tr) < samples:
        raise ModelError(f"{len(tr)} {action} transitions of {state} -> {motor} were recorded where {samples} are "
                         "needed: record more sessions")
    return tr.select(np.arange(samples))


def train_pair(item: tuple[Any, ...]) -> dict[str, Any]:
    """Engine entry point (module level, picklable): fit one action's pair, give it the Mahalanobis error with its
    residual covariance, save it once per object (the same estimators, `spec.object` set, for the replay). The
    covariance of the inverse model's residuals M* − M(t−1) on the training set goes to the pair's info as
    `motor_covariance` (the `+motor` rules' units).

    `item` = (dataset, action, state, motor, objects, by_target, files, samples, backend, params, seed, out dirs
    by object, pair name by object)."""
    from sklearn.exceptions import ConvergenceWarning

    from sensorimotor.datasets import open_dataset
    from sensorimotor.training import ModelPair, residual_covariance, save_pair, state_covariance

    dataset, action, state, motor, objects, by_target, files, samples, backend, params, seed, outs, names = item
    ds = open_dataset(dataset)
    tr = training_set(ds, state, motor, action, objects, files, samples, by_target=by_target)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        pair = ModelPair.fit(tr, backend=backend, params=params, error="mahalanobis", random_state=seed)
    cov = residual_covariance(pair, tr)
    cov_m = state_covariance(pair.simulate_transitions(tr).motor - np.asarray(tr.motor_prev, np.float64))
    info: dict[str, Any] = {"action": action, "backend": backend, "samples": samples, "seed": seed,
                            "sessions": len(set(tr.session.tolist())),
                            "residual_sd": np.sqrt(np.diag(cov)).tolist(), "state_names": list(tr.state_names)}
    if backend == "mlp":
        f, i = pair.forward, pair.inverse
        info.update(epochs_forward=int(f.n_iter_), epochs_inverse=int(i.n_iter_),
                    topology_forward=f"{f.n_features_in_}-{int(f.hidden_layer_size_)}-{f.n_outputs_}",
                    topology_inverse=f"{i.n_features_in_}-{int(i.hidden_layer_size_)}-{i.n_outputs_}")
    else:
        info["k"] = int(params.n_neighbors)
    for o in objects:
        one = ModelPair(pair.forward, pair.inverse, replace(pair.spec, object=o), error="mahalanobis",
                        covariance=cov, name=names[o])
        one.info.update(dataset=ds.fingerprint, sessions=sorted(set(tr.session.tolist())), samples=samples,
                        where=f"{where_sessions(ds, files)} AND action = '{action}'", covariance="residuals",
                        motor_covariance=cov_m.tolist())
        save_pair(one, outs[o])
    return info


# -- evaluation ----------------------------------------------------------------------------------------------
def session_stream(ds: Any, session: str, state: str, motor: str, objects: Sequence[str]) -> dict[str, Any]:
    """A test session's transitions for each object, on the frames every object has, in frame order, and each
    frame's label: ``action`` or ``action-target`` of its segment ('' outside segments), frames since the
    segment began (-1 outside) and the segment's index in the session (-1 outside)."""
    trs = {o: ds.transitions(state, motor, 1, object=o, where=f"session = '{session}'") for o in objects}
    common = trs[objects[0]].frame
    for o in objects[1:]:
        common = np.intersect1d(common, trs[o].frame)
    common = np.sort(common)
    out = {}
    for o, tr in trs.items():
        tr = tr.select(np.isin(tr.frame, common))
        out[o] = tr.select(np.argsort(tr.frame))
    seg = ds.segments.to_pandas()
    seg = seg[seg.session == session]
    action = np.full(len(common), "", dtype=object)
    target = np.full(len(common), "", dtype=object)
    since = np.full(len(common), -1, np.int64)
    index = np.full(len(common), -1, np.int64)
    for i, r in enumerate(seg.sort_values("start_frame").itertuples()):
        sel = (common >= r.start_frame) & (common < r.end_frame)
        action[sel], target[sel], since[sel], index[sel] = r.action, r.target, common[sel] - r.start_frame, i
    return {"transitions": out, "frames": common.astype(np.int64), "action": action, "target": target,
            "since": since, "segment": index}


def smoothed(errors: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean of (n, p) per-frame errors over the last `window` rows of one session (training's
    `moving_average`: the first rows average what they have)."""
    from sensorimotor.training._compete import moving_average

    return moving_average(np.asarray(errors, np.float64).reshape(len(errors), -1), int(window))


def motor_covariance(pair: Any) -> np.ndarray:
    """(dm, dm) covariance of `pair`'s inverse-model residuals on its training set (saved by `train_pair`).

    Raises:
        ModelError: the pair was saved without it (trained before the `+motor` rules), or it is not dm × dm.
    """
    from sensorimotor.errors import ModelError

    raw = pair.info.get("motor_covariance")
    dm = int(pair.spec.motor_dim)
    cov = np.asarray(raw if raw is not None else np.empty((0, 0)), np.float64)
    if cov.shape != (dm, dm) or not np.isfinite(cov).all():
        raise ModelError(f"pair {pair.name!r} has no {dm} × {dm} motor_covariance: train it again")
    return cov


def compete_stream(pairs: dict[str, Any], candidates: Sequence[tuple[str, str, str]], stream: dict[str, Any],
                   cache: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(n, p) raw Mahalanobis errors of every candidate (name, action, object) simulated on its object's transitions
    of `stream`, and (n, p) the Mahalanobis errors of its inverse model's command M* from the observed M(t−1), in
    units of the inverse's training residuals (`motor_covariance`).

    `cache`: (action, object) -> the two (n,) error columns, filled and reused across calls on the same `pairs`
    and `stream` (the 4- and 6-class candidates share four pairs × objects; a k-NN simulation is not cheap)."""
    cache = {} if cache is None else cache
    state, motor = [], []
    for _, a, o in candidates:
        if (a, o) not in cache:
            tr = stream["transitions"][o]
            sim = pairs[a].simulate_transitions(tr)
            d = sim.motor - np.asarray(tr.motor_prev, np.float64)
            vi = np.linalg.inv(motor_covariance(pairs[a]))
            cache[a, o] = (sim.error, np.sqrt(np.maximum(np.einsum("ni,ij,nj->n", d, vi, d), 0.0)))
        state.append(cache[a, o][0])
        motor.append(cache[a, o][1])
    return np.column_stack(state), np.column_stack(motor)


def score(sessions: Sequence[dict[str, Any]], labels: Sequence[str], fps: float,
          bins_s: Sequence[float] = EARLY_BINS_S) -> dict[str, Any]:
    """Accuracy, confusion matrix and accuracy against time since the segment began, over the scored frames
    (those labelled with one of `labels`) of the stored per-session results (`actual`, `predicted`, `since`)."""
    actual = [a for s in sessions for a in s["actual"]]
    pred = [p for s in sessions for p in s["predicted"]]
    since = np.array([x for s in sessions for x in s["since"]], np.int64)
    keep = np.array([a in labels for a in actual], bool)
    actual_k = [a for a, k in zip(actual, keep) if k]
    pred_k = [p for p, k in zip(pred, keep) if k]
    right = np.array([a == p for a, p in zip(actual_k, pred_k)], bool)
    t = since[keep] / fps
    early = []
    for lo, hi in zip(bins_s[:-1], bins_s[1:]):
        sel = (t >= lo) & (t < hi)
        early.append({"from_s": lo, "to_s": hi, "frames": int(sel.sum()),
                      "accuracy": float(right[sel].mean()) if sel.any() else None})
    moving = np.array([m for s in sessions for m in s["moving"]], bool)[keep]
    split = {k: {"frames": int(sel.sum()), "accuracy": float(right[sel].mean()) if sel.any() else None}
             for k, sel in (("moving", moving), ("at_rest", ~moving))}
    curve_frames = int(round(2.0 * fps))
    curve = [{"since_frames": f, "frames": int((since[keep] == f).sum()),
              "accuracy": float(right[since[keep] == f].mean()) if (since[keep] == f).any() else None}
             for f in range(curve_frames + 1)]
    return {"confusion": confusion(actual_k, pred_k, labels), "early": early, "curve": curve, "fps": fps,
            "motion": split}


def session_result(label: str, file: str, stream: dict[str, Any], errors: tuple[np.ndarray, np.ndarray],
                   candidates: Sequence[tuple[str, str, str]], classes: str, pairs: dict[str, Any],
                   moving: np.ndarray) -> dict[str, Any]:
    """What results.json keeps of one session: frames, labels, segment index, whether the effector moves (per
    frame), every candidate's raw state and motor errors (`compete_stream`) and the log-determinants of each
    candidate's residual covariances (the winners of a rule are added as `predicted`)."""
    state, motor = errors
    if classes == "action":
        actual = [a for a in stream["action"]]
    else:
        actual = [f"{a}-{t}" if a else "" for a, t in zip(stream["action"], stream["target"])]
    return {"label": label, "file": file, "frames": stream["frames"].tolist(), "actual": actual,
            "since": stream["since"].tolist(), "segment": stream["segment"].tolist(),
            "moving": [bool(m) for m in moving], "candidates": [c[0] for c in candidates],
            "errors": {c[0]: state[:, j].tolist() for j, c in enumerate(candidates)},
            "logdet": {c[0]: float(np.linalg.slogdet(pairs[c[1]].covariance)[1]) for c in candidates},
            "errors_motor": {c[0]: motor[:, j].tolist() for j, c in enumerate(candidates)},
            "logdet_motor": {c[0]: float(np.linalg.slogdet(motor_covariance(pairs[c[1]]))[1]) for c in candidates}}


def transitions(ds: Any, files: Sequence[str], classes: Sequence[str], by_target: bool) -> dict[str, Any]:
    """What the HMM rules learn from the training sessions `files`: per class its segments' mean duration (frames)
    and which class followed it how often (consecutive segments of a session, other classes only), and the
    per-frame transition matrix (`recognition_scoring.transition_matrix`, rows and columns in `classes` order)."""
    from sensorimotor.experiments.recognition_scoring import transition_matrix
    from sensorimotor.experiments.sessions import session_ids

    ids = session_ids(ds)
    seg = ds.segments.to_pandas()
    seg = seg[seg.session.isin([ids[f] for f in files])].sort_values(["session", "start_frame"])
    seg = seg.assign(label=[f"{a}-{t}" if by_target else a for a, t in zip(seg.action, seg.target)])
    seg = seg[seg.label.isin(list(classes))]
    dur = (seg.end_frame - seg.start_frame).to_numpy()
    mean = {c: float(dur[(seg.label == c).to_numpy()].mean()) if (seg.label == c).any() else None for c in classes}
    succ: dict[str, dict[str, int]] = {c: {d: 0 for d in classes if d != c} for c in classes}
    for _, g in seg.groupby("session", sort=True):
        lab = g.label.tolist()
        for a, b in zip(lab, lab[1:]):
            if a != b:
                succ[a][b] += 1
    A = transition_matrix(classes, mean, succ)
    return {"classes": list(classes), "segments": int(len(seg)), "mean_frames": mean, "successors": succ,
            "matrix": A.tolist()}


def rule_text(rule: Sequence[Any]) -> str:
    """A rule in words for the report."""
    from sensorimotor.experiments.recognition_scoring import parse_rule

    name, p = rule
    spec = parse_rule(name)
    what = {"mahalanobis": "Mahalanobis error", "loglik": "log-likelihood"}[spec.evidence]
    what += " + the inverse's command error" if spec.motor else ""
    if spec.shape is None:
        return f"{what}, {p}-frame mean"
    dur = f", Erlang durations m = {spec.shape}" if spec.shape > 1 else ""
    return f"HMM filter of the {what}{', moving frames only' if spec.moving else ''}{dur}, β = {p:g}"


def validation_rows(sessions: Sequence[dict[str, Any]], labels: Sequence[str], grid: Sequence[Sequence[Any]],
                    A: Any, **extra: Any) -> list[dict[str, Any]]:
    """The validate table: every (rule, parameter) of `grid` with its accuracy on the validation sessions."""
    from sensorimotor.experiments import recognition_scoring as S

    won = [S.winners_grid(s, grid, A) for s in sessions]
    return [{**extra, "rule": r, "param": v, "accuracy": S.accuracy(sessions, labels, [w[i] for w in won])}
            for i, (r, v) in enumerate(grid)]


# -- report --------------------------------------------------------------------------------------------------
def confusion_table(conf: dict[str, Any], thesis: dict[str, Sequence[float]] | None, short: dict[str, str]
                    ) -> str:
    """Rows: actual class; per predicted class a column "thesis" and "ours" (% of the row; rows sum to 100)."""
    labels = conf["labels"]
    headers = ["actual \\ predicted"]
    for lab in labels:
        headers += ([f"{short[lab]} (thesis)"] if thesis else []) + [f"{short[lab]} (ours)"]
    headers.append("frames")
    rows = []
    for i, a in enumerate(labels):
        row: list[Any] = [short[a]]
        for j in range(len(labels)):
            if thesis:
                row.append(f"{thesis[a][j]:.2f} %" if a in thesis else "–")
            v = conf["percent"][i][j]
            row.append("–" if v is None or not math.isfinite(v) else f"{v:.2f} %")
        row.append(f"{sum(conf['counts'][i]):,}")
        rows.append(row)
    return R.table(headers, rows)


def motion_rows(sc: dict[str, Any], what: str) -> list[list[str]]:
    """Report rows: accuracy on the frames where the effector moves and where it is at rest."""
    m = sc["motion"]
    return [[f"accuracy where {what} moves", f"{m['moving']['frames']:,} frames", R.pct(m["moving"]["accuracy"], 2)],
            [f"accuracy where {what} is at rest", f"{m['at_rest']['frames']:,} frames",
             R.pct(m["at_rest"]["accuracy"], 2)]]


def early_table(early: Sequence[dict[str, Any]]) -> str:
    rows = [[f"{e['from_s']:g}–{e['to_s']:g} s" if math.isfinite(e["to_s"]) else f"≥ {e['from_s']:g} s",
             f"{e['frames']:,}", R.pct(e["accuracy"])] for e in early]
    return R.table(["time since the segment began", "frames", "accuracy"], rows)


# -- figures -------------------------------------------------------------------------------------------------
def probabilities_figure(path: Path, session: dict[str, Any], prob: np.ndarray, rule: str, fps: float,
                         colors: dict[str, str], title: str, seconds: float = 60.0, compress: bool = False) -> str:
    """Like thesis Fig. 4.30: the actual segments and the winner (top), each candidate's probability (n, p) under
    the rule named `rule` over the first `seconds` of a test session (bottom); lines break where frames are missing.
    With `compress`, the frames that have a transition are drawn one after the other (their time without the
    gaps), for sessions where most frames lack one."""
    plt = R.pyplot()
    names = session["candidates"]
    frames = np.asarray(session["frames"])
    steps = np.arange(len(frames)) if compress else frames - frames[0]
    keep = steps < seconds * fps
    t = steps[keep] / fps
    gap = np.r_[np.diff(frames[keep]) > 1, False]
    prob = np.asarray(prob)[keep]
    actual = np.asarray(session["actual"], dtype=object)[keep]
    pred = np.asarray(session["predicted"], dtype=object)[keep]
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(12, 4.8), sharex=True, height_ratios=(1, 2.4),
                                   layout="constrained")
    for row, values, what in ((1, actual, "actual"), (0, pred, "winner")):
        for c in names:
            sel = values == c
            ax0.scatter(t[sel], np.full(sel.sum(), row), color=colors[c], marker="s", s=9, linewidths=0)
        ax0.scatter(t[values == ""], np.full((values == "").sum(), row), color="0.85", marker="s", s=9,
                    linewidths=0)
    ax0.set_yticks([0, 1], ["winner", "actual"])
    ax0.set_ylim(-0.6, 1.6)
    ok = np.array([a == p for a, p in zip(actual, pred)])
    scored = np.array([a in names for a in actual])
    ax0.set_title(f"{title}: {100 * ok[scored].mean():.1f} % of the scored frames shown right "
                  f"(grey: between segments)", fontsize=9)
    for j, c in enumerate(names):
        y = prob[:, j].copy()
        y[gap] = np.nan
        ax1.plot(t, y, color=colors[c], lw=1, label=c)
    ax1.set_ylabel("probability")
    ax1.set_title(rule, fontsize=8)
    ax1.set_xlabel("time over the frames with the hand and both objects seen, gaps left out (s)" if compress
                   else "time in the test session (s)")
    ax1.set_ylim(0, 1)
    ax1.legend(fontsize=8, ncol=len(names), loc="upper right")
    return R.save(fig, path)


def confusion_figure(path: Path, panels: Sequence[tuple[str, dict[str, Any]]], short: dict[str, str]) -> str:
    """Confusion matrices (% of each actual class) as heat maps, one panel per (title, confusion)."""
    plt = R.pyplot()
    n = len(panels)
    k = len(panels[0][1]["labels"])
    fig, axes = plt.subplots(1, n, figsize=(1.2 + (1.1 + 0.75 * k) * n, 0.9 + 0.75 * k), squeeze=False,
                             layout="constrained")
    for ax, (title, conf) in zip(axes[0], panels):
        m = np.array([[np.nan if v is None else v for v in row] for row in conf["percent"]], float)
        ax.imshow(m, vmin=0, vmax=100, cmap="Blues")
        labs = [short[x] for x in conf["labels"]]
        ax.set_xticks(range(k), labs, rotation=35, ha="right", fontsize=7)
        ax.set_yticks(range(k), labs, fontsize=7)
        for i in range(k):
            for j in range(k):
                if np.isfinite(m[i, j]):
                    ax.text(j, i, f"{m[i, j]:.0f}", ha="center", va="center", fontsize=7,
                            color="white" if m[i, j] > 60 else "black")
        ax.set_title(f"{title}: {100 * (conf['accuracy'] or 0):.1f} %", fontsize=9)
        ax.set_xlabel("predicted", fontsize=8)
    axes[0][0].set_ylabel("actual", fontsize=8)
    return R.save(fig, path)


def early_figure(path: Path, curves: Sequence[tuple[str, dict[str, Any]]], title: str) -> str:
    """Accuracy against time since the segment began (one line per (label, score)), frame by frame up to 2 s."""
    plt = R.pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 3.6), layout="constrained")
    for label, sc in curves:
        pts = [(c["since_frames"] / sc["fps"], c["accuracy"]) for c in sc["curve"] if c["accuracy"] is not None]
        if pts:
            x, y = zip(*pts)
            ax.plot(x, 100 * np.asarray(y), lw=1.3, marker=".", ms=3,
                    label=f"{label} (overall {100 * sc['confusion']['accuracy']:.1f} %)")
    ax.set_xlabel("time since the segment began (s)")
    ax.set_ylabel("frames recognised right (%)")
    ax.set_ylim(0, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title, fontsize=9)
    return R.save(fig, path)
