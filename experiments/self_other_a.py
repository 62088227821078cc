"""`self-other` (a), Nao vs PUMA: the speeds of a trajectory, the old posing (a negative control), the one-step-ahead
prediction, the "no motion" and "constant velocity" baselines, and the per-stroke statistics (see `self_other`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments.self_other_config import A_SETS, Config

#: The efference copy's body map (a pair trained on the robot's babbling, history 0): its name and sets.
EFFERENCE_PAIR = "efference-bodymap"
EFFERENCE_SETS = ("hand_xyz", "arm_joints")
#: Steps (m per frame) above this count as moving when the speeds of (a)'s trajectories are measured.
MOVING_STEP_M = 2e-4


def speeds(ds: Any, session: str) -> dict[str, float]:
    """Mean and peak (99th percentile) step (mm per frame) of a trajectory's effector over its moving frames
    (true step > `MOVING_STEP_M`), from its true positions (`xyz_true`: the motion itself — the estimate's
    detection noise, the same for every mover, would swamp the holds), with the estimate's mean step beside."""
    from sensorimotor.datasets.dataset import fsl_to_numpy

    eff = ds.session_row(session)["effector"]
    mk = ds.markers(session, eff).sort_by("frame")
    frame = mk.column("frame").to_numpy()
    true = fsl_to_numpy(mk.column("xyz_true"), 3)
    ok = (np.diff(frame) == 1) & np.isfinite(true).all(axis=1)[1:] & np.isfinite(true).all(axis=1)[:-1]
    step = np.linalg.norm(np.diff(true, axis=0), axis=1)[ok]
    moving = step[step > MOVING_STEP_M]
    tr = ds.transitions(*A_SETS, 1, where=f"session = '{session}'")
    est = np.linalg.norm(tr.state_next - tr.state_hist[:, -1], axis=1)
    if not len(moving):
        return {"mean_mm": 0.0, "peak_mm": 0.0, "frames": 0, "estimate_mean_mm": 0.0}
    return {"mean_mm": float(1000 * moving.mean()), "peak_mm": float(1000 * np.percentile(moving, 99)),
            "frames": int(len(moving)), "estimate_mean_mm": float(1000 * est.mean()) if len(est) else 0.0}


def one_step(pair: Any, tr2: Any) -> np.ndarray:
    """(n,) one-step-ahead errors (m) of a history-1 pair on history-2 transitions: the inverse estimates the last
    command M*(t-1) from S(t-2), S(t-1), the forward model predicts S(t) from S(t-1) and it. Unlike the
    inverse→forward simulation of S(t) itself, the inputs do not contain the answer."""
    h = tr2.state_hist
    motor = np.asarray(pair.inverse.predict(np.hstack([h[:, 0], h[:, 1]]))).reshape(len(h), -1)
    predicted = pair.predict_forward(h[:, 1:2], motor)
    return np.linalg.norm(predicted - tr2.state_next, axis=1)


def baseline_errors(tr2: Any) -> dict[str, np.ndarray]:
    """(n,) errors (m) of the trivial predictors of S(t): "no motion" S(t-1), and "constant velocity"
    2 S(t-1) - S(t-2)."""
    h, nxt = tr2.state_hist, tr2.state_next
    return {"no_motion": np.linalg.norm(h[:, 1] - nxt, axis=1),
            "constant_velocity": np.linalg.norm(2 * h[:, 1] - h[:, 0] - nxt, axis=1)}


def evaluate_a(cfg: Config, ds: Any, models: Path, traj_files: dict[str, str]) -> dict[str, Any]:
    """(a): per trajectory and pair the per-frame errors (mm) of the old posing (simulating S(t) from S(t-1),
    S(t): a negative control) and of the one-step-ahead prediction, the baselines' errors, the strokes, and per
    pair the t-tests Nao vs PUMA."""
    from sensorimotor.errors import ModelError
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.experiments.stats import strokes, t_test
    from sensorimotor.training import load_pair

    ids = session_ids(ds)
    naos = [k for k in traj_files if k.startswith("nao")]
    out: dict[str, Any] = {"frames": {}, "errors_mm": {}, "tests": {}, "one_step_frames": {}, "one_step_mm": {},
                           "baselines_mm": {"no_motion": {}, "constant_velocity": {}}, "strokes": {},
                           "one_step_tests": {}}
    tr2s = {}
    for label, f in traj_files.items():
        tr2 = ds.transitions(*A_SETS, 2, where=f"session = '{ids[f]}'")
        tr2 = tr2.select(np.argsort(tr2.frame))
        tr2s[label] = tr2
        out["one_step_frames"][label] = tr2.frame.astype(np.int64).tolist()
        out["strokes"][label] = strokes(tr2.state_next[:, 0]).tolist()
        for k, e in baseline_errors(tr2).items():
            out["baselines_mm"][k][label] = (1000 * e).tolist()
    for name in sorted(p.name for p in models.iterdir() if p.name.startswith("a-")):
        pair = load_pair(models / name)
        out["errors_mm"][name] = {}
        out["one_step_mm"][name] = {}
        for label, f in traj_files.items():
            # the states of (a)'s own sets for every pair: the Nao/PUMA trajectories have no babbling arm, so no
            # joint feature sets, and simulating needs only S(t-1), S(t)
            tr = ds.transitions(*A_SETS, 1, where=f"session = '{ids[f]}'")
            tr = tr.select(np.argsort(tr.frame))
            frames, err = tr.frame.astype(np.int64), pair.simulate(tr.state_hist, tr.state_next).error
            if out["frames"].setdefault(label, frames.tolist()) != frames.tolist():
                raise ModelError(f"pair {name} simulates other frames of the {label} trajectory than the others")
            out["errors_mm"][name][label] = (1000 * err).tolist()
            out["one_step_mm"][name][label] = (1000 * one_step(pair, tr2s[label])).tolist()
        out["tests"][name] = {nao: t_test(out["errors_mm"][name][nao], out["errors_mm"][name]["puma"])
                              for nao in naos}
        out["one_step_tests"][name] = {nao: t_test(out["one_step_mm"][name][nao], out["one_step_mm"][name]["puma"])
                                       for nao in naos}
    return out


def own_command(ds: Any, session: str, arm: str) -> tuple[np.ndarray, ...]:
    """(frames (n,), S(t-1) (n, 3) m, M(t-1) (n, 4) rad/frame, S(t) (n, 3) m, q(t-1) (n, 4) rad) of a trajectory
    session: S the seen
    effector (the Nao's hand, or the PUMA's marker), M the joint displacement of the Nao's own `arm` over the
    same frame — its efference copy, whoever moved (in a PUMA session the Nao's arm is held still, so its
    command is about zero). Rows with both frames seen and consecutive."""
    from dataclasses import replace

    from sensorimotor.datasets.features import get_feature_set, marker_ids_needed

    row = ds.session_row(session)
    arr = ds.session_arrays(session, marker_ids_needed(["hand_xyz"], row["effector"], None), detected_only=True)
    arr = replace(arr, arm=arm)  # the Nao's own arm, also where the session's mover is the PUMA
    x, vx = get_feature_set("hand_xyz").compute(arr, None)
    m, vm = get_feature_set("joint_displacement").compute(arr, None)
    q, _ = get_feature_set("arm_joints").compute(arr, None)
    t = np.flatnonzero(vm[1:] & vx[1:] & vx[:-1] & (np.diff(arr.frame) == 1)) + 1
    return arr.frame[t].astype(np.int64), x[t - 1], m[t], x[t], q[t - 1]


def efference(cfg: Config, ds: Any, models: Path, traj_files: dict[str, str]) -> dict[str, Any]:
    """The efference-copy comparator per trajectory: the robot's own command M(t-1) (its arm's joint
    displacement) through its body map B (`EFFERENCE_PAIR`, arm joints -> hand) predicts the seen effector
    S*(t) = S(t-1) + B(q(t-1) + M(t-1)) - B(q(t-1)) (the displacement its command causes; the map's own bias
    cancels); its per-frame error (mm) against S(t), the "no motion" error on the same frames, the error of the
    hand-only forward model `a-mlp-joint` fed the same command (S(t-1), M(t-1) -> S(t): without the arm
    configuration), the frames and the strokes along x."""
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.experiments.stats import strokes
    from sensorimotor.training import load_pair

    ids = session_ids(ds)
    body, hand_only = load_pair(models / EFFERENCE_PAIR), load_pair(models / "a-mlp-joint")
    out: dict[str, Any] = {"pair": EFFERENCE_PAIR, "frames": {}, "errors_mm": {}, "no_motion_mm": {},
                           "hand_only_mm": {}, "strokes": {}, "command_rad": {}}
    for label, f in traj_files.items():
        frames, prev, motor, nxt, q = own_command(ds, ids[f], cfg.arm)
        pred = prev + np.asarray(body.forward.predict(q + motor)) - np.asarray(body.forward.predict(q))
        out["frames"][label] = frames.tolist()
        out["errors_mm"][label] = (1000 * np.linalg.norm(pred - nxt, axis=1)).tolist()
        out["no_motion_mm"][label] = (1000 * np.linalg.norm(prev - nxt, axis=1)).tolist()
        ho = hand_only.predict_forward(prev[:, None, :], motor)
        out["hand_only_mm"][label] = (1000 * np.linalg.norm(ho - nxt, axis=1)).tolist()
        out["strokes"][label] = strokes(nxt[:, 0]).tolist()
        out["command_rad"][label] = float(np.abs(motor).sum(axis=1).mean())
    return out


def efference_units(ec: dict[str, Any], seed: int, other: str = "puma-matched") -> dict[str, Any]:
    """The comparator per stroke, Nao against `other`: its error, and its error − "no motion", Nao − other
    difference of stroke means with a bootstrap CI (seeded) and Cohen's d; negative = the Nao predicted better."""
    from sensorimotor.experiments.stats import bootstrap_diff

    rng = np.random.default_rng([seed, 1818])
    if other not in ec["strokes"]:
        other = "puma"
    sources = {"comparator": ec["errors_mm"], "no motion": ec["no_motion_mm"],
               "hand-only forward model": ec["hand_only_mm"],
               "comparator − no motion": {k: (np.asarray(v) - np.asarray(ec["no_motion_mm"][k])).tolist()
                                          for k, v in ec["errors_mm"].items()}}
    out = {}
    for name, per in sources.items():
        nao = stroke_means(per["nao"], ec["strokes"]["nao"])
        oth = stroke_means(per[other], ec["strokes"][other])
        out[name] = {"other": other, "nao_strokes_mm": nao.tolist(), "other_strokes_mm": oth.tolist(),
                     "diff": bootstrap_diff(nao, oth, rng=rng)}
    return out


def stroke_means(errors: list[float], ids: list[int]) -> np.ndarray:
    """(strokes,) mean error per stroke (the independent units of (a)); frames marked -1 are left out."""
    e, i = np.asarray(errors, np.float64), np.asarray(ids, np.int64)
    return np.array([e[i == k].mean() for k in np.unique(i[i >= 0])])


def a_units(cfg: Config, a: dict[str, Any], seed: int, other: str = "puma-matched") -> dict[str, Any]:
    """(a) per stroke, Nao against `other` (the speed-matched PUMA): for every pair's one-step-ahead errors, the
    same minus the constant-velocity predictor's (the criterion's quantity), and each baseline, the Nao − other
    difference of stroke means with a bootstrap CI (seeded) and Cohen's d; negative = the Nao predicted better."""
    from sensorimotor.experiments.stats import bootstrap_diff

    rng = np.random.default_rng([seed, 18])
    if other not in a["strokes"]:
        other = "puma"
    cv = a["baselines_mm"]["constant_velocity"]
    sources: dict[str, dict[str, list[float]]] = {}
    for n, v in a["one_step_mm"].items():
        sources[f"one-step {n}"] = v
        sources[f"one-step {n} − constant velocity"] = {k: (np.asarray(v[k]) - np.asarray(cv[k])).tolist()
                                                         for k in v}
    sources.update(a["baselines_mm"])
    out = {}
    for name, per in sources.items():
        nao = stroke_means(per["nao"], a["strokes"]["nao"])
        oth = stroke_means(per[other], a["strokes"][other])
        out[name] = {"other": other, "nao_strokes_mm": nao.tolist(), "other_strokes_mm": oth.tolist(),
                     "diff": bootstrap_diff(nao, oth, rng=rng)}
    return out
