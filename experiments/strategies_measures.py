"""The `strategies` experiment's measures: per-session energy and detections, the held-out test set, the
learning curves, the summary over seeds."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments.runner import Run
from sensorimotor.experiments.strategies_config import ENERGY_JOINTS, Config


def session_measures(ds: Any, sid: str, arm: str) -> dict[str, Any]:
    """Detections, jumps, joint distance and torque of one session (degrees, N·m)."""
    from sensorimotor.datasets.dataset import fsl_to_numpy
    from sensorimotor.recorder.log.schemas import NAO_JOINTS

    row = ds.session_row(sid)
    params = json.loads(row["params"])["babble"]
    f = ds.frames(sid, ["frame", "joint_position", "joint_effort", "joint_command"]).sort_by("frame")
    side = "L" if arm == "left" else "R"
    names = [j if j.startswith("Head") else side + j for j in ENERGY_JOINTS]
    idx = [NAO_JOINTS.index(n) for n in names]
    arm_idx = idx[2:]
    q = fsl_to_numpy(f.column("joint_position"), len(NAO_JOINTS))
    effort = fsl_to_numpy(f.column("joint_effort"), len(NAO_JOINTS))
    cmd = fsl_to_numpy(f.column("joint_command"), len(NAO_JOINTS))
    jump = np.degrees(np.abs(np.diff(cmd[:, arm_idx], axis=0)).sum(axis=1))
    width = np.degrees(np.asarray(params["upper"]) - np.asarray(params["lower"]))
    possible = float(width.sum()) if params["strategy"] == "pr" else float(np.minimum(
        len(arm_idx) * [params["step_deg"]], width).sum())
    duration = float(row["duration"])
    distance = np.degrees(np.abs(np.diff(q[:, idx], axis=0))).sum(axis=0)
    return {"detections": int(row["detections"]), "duration_s": duration,
            "detections_per_s": int(row["detections"]) / duration,
            "max_jump_possible_deg": possible, "max_jump_observed_deg": float(jump.max()) if len(jump) else 0.0,
            "distance_deg": float(distance.sum()), "distance_per_joint_deg": dict(zip(ENERGY_JOINTS, distance)),
            "torque_mean_nm": float(np.abs(effort[:, idx]).sum(axis=1).mean()),
            "torque_per_joint_nm": dict(zip(ENERGY_JOINTS, np.abs(effort[:, idx]).mean(axis=0)))}


def diagnostics(ds: Any, sid: str, arm: str, margin_deg: float) -> dict[str, float]:
    """Why detections differ: shares of frames with an arm joint within `margin_deg` of its babbling range limit,
    with the effector marker in the image, and detected (of all frames and of those in the image)."""
    from sensorimotor.datasets.dataset import fsl_to_numpy
    from sensorimotor.recorder.log.schemas import NAO_JOINTS

    row = ds.session_row(sid)
    p = json.loads(row["params"])["babble"]
    side = "L" if arm == "left" else "R"
    f = ds.frames(sid, ["frame", "joint_position"]).sort_by("frame")
    q = fsl_to_numpy(f.column("joint_position"), len(NAO_JOINTS))[:, [NAO_JOINTS.index(side + j)
                                                                       for j in ENERGY_JOINTS[2:]]]
    m = np.radians(margin_deg)
    near = ((q - np.asarray(p["lower"])) < m) | ((np.asarray(p["upper"]) - q) < m)
    mk = ds.markers(sid, row["effector"]).sort_by("frame")
    det = mk.column("detected").to_numpy(zero_copy_only=False)
    seen = mk.column("in_image").to_numpy(zero_copy_only=False)
    return {"near_limit": float(near.any(axis=1).mean()), "in_image": float(seen.mean()),
            "detected": float(det.mean()), "detected_when_in_image": float(det[seen].mean()) if seen.any() else 0.0}


def _execute(item: tuple[str, list[list[float]], float]) -> list[list[float]]:
    from sensorimotor.recorder.world.execute import SimExecutor

    arm, q, settle = item
    return SimExecutor(arm, settle_s=settle).execute(np.asarray(q), motor_set="arm_joints").tolist()


def held_out_set(run: Run, cfg: Config, ds: Any, ids: dict[str, str], test_files: list[str]) -> dict[str, np.ndarray]:
    """Held-out configurations: an equal seeded share of every test session's babbled (detected) configurations,
    executed in the simulator; the true hand position is the ground truth."""
    rng = np.random.default_rng(cfg.test_seed)
    per = cfg.n_test // len(test_files)
    qs, src = [], []
    for f in test_files:
        tr = ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{ids[f]}'")
        pick = np.sort(rng.choice(len(tr), min(per, len(tr)), replace=False))
        qs.append(tr.motor_prev[pick])
        src += [f] * len(pick)
    q = np.vstack(qs)
    chunks = np.array_split(np.arange(len(q)), max(1, run.engine.jobs))
    parts = run.map(_execute, [(cfg.arm, q[c].tolist(), cfg.settle_s) for c in chunks], "executing test configurations")
    return {"q": q, "hand": np.vstack([np.asarray(p).reshape(-1, 3) for p in parts]), "source": np.array(src)}


def curves(run: Run, cfg: Config, ds: Any, ids: dict[str, str], files: dict[str, list[str]],
           test: dict[str, np.ndarray], folder: Path) -> dict[str, Any]:
    """Forward-model errors against samples and against babbling time, per session; per-sample errors of the
    full-session models."""
    from sensorimotor.training import ForwardModel, ModelPair, save_pair

    data = {}
    for s in cfg.strategies:
        for f in files[s]:
            data[f] = ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{ids[f]}'")
    smallest = min(len(tr) for tr in data.values())
    sizes = sorted({int(round(x)) for x in np.geomspace(min(cfg.curve_min, smallest), smallest, cfg.curve_points)})
    advance = run.task("learning curves", len(data))
    out: dict[str, Any] = {"sizes": sizes, "times_s": list(cfg.time_checkpoints_s), "sessions": {}}
    for f, tr in data.items():
        rng = np.random.default_rng([cfg.test_seed, len(out["sessions"])])
        order = rng.permutation(len(tr))

        def error(sel: np.ndarray) -> np.ndarray:
            model = ForwardModel(n_neighbors=cfg.knn.n_neighbors, scale_inputs=cfg.knn.scale_inputs)
            model.fit(tr.motor_prev[sel], tr.state_next[sel])
            return np.linalg.norm(model.predict(test["q"]) - test["hand"], axis=1)

        by_n = [float(error(np.sort(order[:n])).mean() * 1000) for n in sizes]
        by_t = []
        for t in cfg.time_checkpoints_s:
            sel = np.flatnonzero(tr.frame < t * 25)
            by_t.append(float(error(sel).mean() * 1000) if len(sel) >= cfg.knn.n_neighbors else None)
        full = error(np.arange(len(tr)))
        out["sessions"][f] = {"samples": len(tr), "error_by_samples_mm": by_n, "error_by_time_mm": by_t,
                              "test_errors_mm": full * 1000, "error_mean_mm": float(full.mean() * 1000)}
        advance(1, f)
    # One pair per strategy (its first seed) for the replay's overlays.
    for s in cfg.strategies:
        f = files[s][0]
        knn = cfg.knn
        pair = ModelPair.fit(data[f], backend="knn", params=knn, name=f"{s.upper()} body map")
        pair.info.update(dataset=ds.fingerprint, sessions=[ids[f]])
        save_pair(pair, folder / f"body-map-{s}")
    return out


def mean_predictor(cfg: Config, ds: Any, files: dict[str, list[str]], test: dict[str, np.ndarray],
                   cv: dict[str, Any]) -> dict[str, Any]:
    """The trivial reference beside the body map's forward error: "no model", every held-out configuration's hand
    predicted at the mean detected hand position of the training session (what any learnt map must beat; it
    scores a strategy's spread of hand positions, not its map). Per session and per strategy (mean over seeds),
    in mm, with the k-NN's error of the same session beside."""
    from sensorimotor.experiments.sessions import session_ids

    ids = session_ids(ds)
    hand = np.asarray(test["hand"], np.float64)
    sessions, per = {}, {}
    for st in cfg.strategies:
        for f in files[st]:
            tr = ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{ids[f]}'")
            err = np.linalg.norm(hand - tr.state_next.mean(axis=0), axis=1)
            sessions[f] = {"baseline_mm": float(err.mean() * 1000), "model_mm": cv["sessions"][f]["error_mean_mm"]}
        per[st] = {"baseline_mean_mm": float(np.mean([sessions[f]["baseline_mm"] for f in files[st]])),
                   "model_mean_mm": float(np.mean([sessions[f]["model_mm"] for f in files[st]]))}
    return {"rule": "predict the training session's mean detected hand position for every configuration",
            "sessions": sessions, "per_strategy": per}


def baseline_lines(base: dict[str, Any], met: bool) -> list[str]:
    """The report's section: the body map's forward error beside the mean predictor's, per strategy."""
    from sensorimotor.experiments import report as R

    rows = [[f"{st.upper()} forward error", v["model_mean_mm"], v["baseline_mean_mm"],
             R.fmt(v["model_mean_mm"] / v["baseline_mean_mm"]), R.fmt(v["model_mean_mm"] < v["baseline_mean_mm"])] for st, v in base["per_strategy"].items()]
    return ["## Forward error beside a trivial predictor", "",
            f"Baseline (\"no model\"): {base['rule']}. Mean over seeds, on the same held-out configurations.", "",
            R.table(["strategy", "k-NN body map (mm)", "mean predictor (mm)", "model / baseline", "model lower"], rows),
            "", R.verdict(met, "the body map's forward error below the mean predictor's for every strategy",
                          "model / baseline " + ", ".join(f"{st.upper()} {r[3]}" for st, r in
                                                          zip(base["per_strategy"], rows))), ""]


def ranking(values: dict[str, float], lowest_first: bool) -> tuple[str, ...]:
    return tuple(sorted(values, key=lambda s: values[s] if lowest_first else -values[s]))


def ratio_matrix(means: dict[str, float]) -> dict[str, dict[str, float]]:
    """Table A.2's layout: entry (row r, column c) = mean(c) / mean(r)."""
    return {r: {c: means[c] / means[r] for c in means} for r in means}


def summarise(cfg: Config, measures: dict[str, dict[str, Any]], cv: dict[str, Any],
              files: dict[str, list[str]]) -> dict[str, Any]:
    """The report's figures from the per-session values (what the tests recompute)."""
    out: dict[str, Any] = {"per_strategy": {}}
    for s in cfg.strategies:
        m = [measures[f] for f in files[s]]
        c = [cv["sessions"][f] for f in files[s]]

        def stats(values: list[float]) -> dict[str, float]:
            a = np.array(values, dtype=np.float64)
            return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
                    "min": float(a.min()), "max": float(a.max())}

        out["per_strategy"][s] = {
            "detections_per_s": stats([x["detections_per_s"] for x in m]),
            "max_jump_possible_deg": stats([x["max_jump_possible_deg"] for x in m]),
            "max_jump_observed_deg": stats([x["max_jump_observed_deg"] for x in m]),
            "distance_deg": stats([x["distance_deg"] for x in m]),
            "torque_mean_nm": stats([x["torque_mean_nm"] for x in m]),
            "samples": stats([x["samples"] for x in c]),
            "forward_error_mm": stats([x["error_mean_mm"] for x in c]),
            "curve_by_samples_mm": np.mean([x["error_by_samples_mm"] for x in c], axis=0).tolist(),
            "curve_by_samples_std_mm": np.std([x["error_by_samples_mm"] for x in c], axis=0).tolist(),
            "curve_by_time_mm": [None if any(x["error_by_time_mm"][i] is None for x in c) else
                                 float(np.mean([x["error_by_time_mm"][i] for x in c]))
                                 for i in range(len(cv["times_s"]))],
        }
    ps = out["per_strategy"]
    det = {s: ps[s]["detections_per_s"]["mean"] for s in cfg.strategies}
    dist = {s: ps[s]["distance_deg"]["mean"] for s in cfg.strategies}
    torque = {s: ps[s]["torque_mean_nm"]["mean"] for s in cfg.strategies}
    fwd = {s: ps[s]["forward_error_mm"]["mean"] for s in cfg.strategies}
    out["distance_ratios"] = ratio_matrix(dist)
    out["torque_ratios"] = ratio_matrix(torque)
    out["ranking"] = {"detections": ranking(det, False), "distance": ranking(dist, True),
                      "current": ranking(torque, True), "forward_error_8min": ranking(fwd, True)}
    return out


def trajectories(ds: Any, sid: str, arm: str, seconds: float) -> dict[str, Any]:
    from sensorimotor.datasets.dataset import fsl_to_numpy
    from sensorimotor.recorder.log.schemas import NAO_JOINTS

    side = "L" if arm == "left" else "R"
    f = ds.frames(sid, ["frame", "t", "joint_position"]).sort_by("frame")
    n = min(len(f), int(seconds * 25))
    q = fsl_to_numpy(f.column("joint_position"), len(NAO_JOINTS))[:n]
    m = ds.markers(sid, ds.session_row(sid)["effector"]).sort_by("frame")
    det = m.column("detected").to_numpy(zero_copy_only=False)[:n]
    return {"t": f.column("t").to_numpy()[:n] / 1e9,
            "arm": q[:, [NAO_JOINTS.index(side + j) for j in ENERGY_JOINTS[2:]]],
            "head": q[:, [NAO_JOINTS.index(j) for j in ENERGY_JOINTS[:2]]], "detected": det}
