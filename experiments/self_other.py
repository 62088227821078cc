"""`self-other` (thesis 4.3.3–4.3.4, Figs. 4.15–4.22, Tables 4.1–4.3): self–other distinction by internal simulation.

(a) Nao vs PUMA: a pair learnt from the Nao's own babbling (S = hand_xyz, M = hand_displacement, MLPs 6-10-3,
    41,502 samples) simulates the Nao's and the PUMA's back-and-forth trajectories (3 cycles each, same path,
    different motion profile); the per-frame errors of the two are compared with a two-tailed independent-samples
    t-test (thesis: 31.19 vs 35.74 mm, t(563) = 4.55, p < .001).
(b) Robot vs teacher: a pair learnt from the robot's babbling and one learnt from kinesthetic teaching
    (S = hand_xyz+arm_joints, M = joint_velocity; configurations A/B/C = history 1/2/4 with the thesis' MLPs)
    simulate 3 robot and 3 teacher test trajectories; per trajectory and configuration the two pairs' per-frame
    errors are t-tested, their ratio own/other reported, and each trajectory is classified by the pair with the
    lower mean error over a sliding 1 s window.

The "robot" trajectories (thesis 4.3.3–4.3.4): the robot moving its arm with its own controller, as in its
babbling — new PR babbling sessions (servos driving the arm to random joint targets), recorded apart from the
training sessions from seeds training never saw. The "teacher" trajectories: new kinesthetic-teaching sessions
(the teacher moving the compliant arm), likewise. Both pairs are trained on the frames where the hand is seen,
the same frames for A, B and C (those with four seen frames before them), and tested on the first
`test_frames` such frames of each test trajectory.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments import self_other_report as SR
from sensorimotor.experiments.runner import Outcome, Run
from sensorimotor.experiments.self_other_a import (MOVING_STEP_M, a_units, baseline_errors, efference, efference_units,
                                                   evaluate_a, speeds)
from sensorimotor.experiments.self_other_config import (A_JOINT_SETS, A_SETS, B_SETS, CONFIGS, FULL_WINDOW, MOVERS,
                                                        NAME, TARGET, THESIS, THESIS_A, THESIS_B_SAMPLES,
                                                        THESIS_TABLES, THESIS_TOPOLOGY, TITLE, TRAIN_BLOCK, Config,
                                                        config)
from sensorimotor.experiments.self_other_train import train

__all__ = ["NAME", "TITLE", "THESIS", "TARGET", "Config", "config", "run", "A_SETS", "A_JOINT_SETS", "B_SETS",
           "CONFIGS", "FULL_WINDOW", "MOVERS", "THESIS_A", "THESIS_B_SAMPLES", "THESIS_TABLES", "THESIS_TOPOLOGY"]


# -- sessions ------------------------------------------------------------------------------------------------
def _babble(cfg: Config) -> Any:
    from sensorimotor.recorder.loop.session import BabbleConfig

    return lambda seed, duration: BabbleConfig(arm=cfg.arm, strategy=cfg.strategy, duration=duration, seed=seed)


def _teach(cfg: Config) -> Any:
    from sensorimotor.recorder.behaviours.teaching import TeachConfig

    return lambda seed, duration: TeachConfig(arm=cfg.arm, duration=duration, seed=seed)


def trajectory_configs(cfg: Config, matched: dict[str, float] | None = None,
                       seed: int | None = None) -> dict[str, Any]:
    """The (a) test trajectories: label -> TrajectoryConfig (Nao at the recorder's default speed, the PUMA in
    constant-velocity strokes, and the Nao at its babbling's servo speed, tried beside); with `matched`
    ({"puma_move", "puma_ramp"}), a PUMA whose strokes move for that share of the stroke with that trapezoidal
    ramp is added as "puma-matched" (its mean and peak speed matched to the Nao's by the validate stage)."""
    from sensorimotor.recorder.behaviours.trajectory import TrajectoryConfig, TrajectoryParams

    def make(robot: str, **p: Any) -> Any:
        return TrajectoryConfig(robot=robot, cycles=cfg.cycles, arm=cfg.arm,
                                seed=cfg.trajectory_seed if seed is None else seed, trajectory=TrajectoryParams(**p))

    out = {"nao": make("nao"), "puma": make("puma"),
           f"nao-{cfg.nao_speed_tried:g}rad_s": make("nao", nao_max_speed=cfg.nao_speed_tried)}
    if matched is not None:
        out["puma-matched"] = make("puma", puma_move=matched["puma_move"], puma_ramp=matched["puma_ramp"])
    return out


def match_profile(nao: dict[str, float], got: dict[str, float] | None = None,
                  prev: dict[str, float] | None = None, stroke_frames: int = 30,
                  path_mm: float = 60.0) -> dict[str, float]:
    """The PUMA's stroke profile ({"puma_move", "puma_ramp"}) whose mean and peak step (mm/frame, over moving
    frames) are the Nao's `nao`: a trapezoid covering `path_mm` in move·`stroke_frames` frames has the mean
    step path / (move·N) and the cruise step mean / (1 − ramp). With `got`, the speeds measured for the
    profile `prev`, that profile corrected by the measured ratios (detection noise and the moving threshold
    shift both)."""
    if got is None or prev is None:
        move = path_mm / (nao["mean_mm"] * stroke_frames)
        keep = nao["mean_mm"] / nao["peak_mm"]  # 1 - ramp
    else:
        move = prev["puma_move"] * got["mean_mm"] / nao["mean_mm"]
        keep = (1 - prev["puma_ramp"]) * (got["peak_mm"] / got["mean_mm"]) / (nao["peak_mm"] / nao["mean_mm"])
    return {"puma_move": round(float(np.clip(move, 0.05, 1.0)), 4),
            "puma_ramp": round(float(np.clip(1 - keep, 0.0, 0.5)), 4)}


def mismatch(nao: dict[str, float], other: dict[str, float]) -> float:
    """The larger relative difference of the mean and the peak step of `other` from the Nao's."""
    return max(abs(other[k] / nao[k] - 1) for k in ("mean_mm", "peak_mm"))


def validate(run: Run, cfg: Config) -> dict[str, Any]:
    """The `validate` stage of (a), on validation seeds only (`validation_seed`): a Nao and a PUMA back and forth
    are recorded and their speeds measured; the PUMA's stroke profile that matches the Nao's mean AND peak
    speed is computed (`match_profile`), recorded, measured, corrected once by the measured ratios and recorded
    again; of the two the one nearer the Nao's speeds (`mismatch`) is chosen, so only the profile differs.
    It also fixes, before any test trajectory is recorded, the hypotheses and the criteria of (a) and (b)."""
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.recording import config_dict, record_configs
    from sensorimotor.experiments.sessions import convert_sessions, session_ids
    from sensorimotor.recorder.behaviours.trajectory import TrajectoryParams

    trajs = {k: v for k, v in trajectory_configs(cfg, seed=cfg.validation_seed).items() if k in ("nao", "puma")}
    p0 = TrajectoryParams()
    shape = {"stroke_frames": max(1, round(p0.stroke * trajs["nao"].fps)), "path_mm": 2000 * p0.amplitude}

    # the stage's parameters hold them: the test recordings' key depends on this stage's, so they were fixed first
    claims = {
        "hypotheses": {
            "a": "H1 (a): the babbling pair's one-step-ahead prediction (inverse on S(t-2), S(t-1), forward from "
                 "S(t-1)) improves on the constant-velocity predictor more on the Nao's strokes than on the "
                 "speed-matched PUMA's (self-advantage). H0: no difference.",
            "a_efference": "H1 (a, efference copy): the robot's own command (the joint displacement of its arm) "
                           "through its body map (arm joints -> hand: S*(t) = S(t-1) + B(q + M) - B(q)) predicts "
                           "what it sees better on the Nao's strokes than on the speed-matched PUMA's, whose motion "
                           "it did not command. H0: no difference.",
            "b": "H1 (b): in each of the 18 cells the pair trained on the trajectory's mover predicts it better "
                 "than the other pair, per 1 s block."},
        "criterion": {
            "a": "the 95 % bootstrap CI over strokes (2,000 resamples) of mean_Nao(pair − constant velocity) − "
                 "mean_PUMA-matched(pair − constant velocity) lies below 0",
            "a_efference": "the 95 % bootstrap CI over strokes (2,000 resamples) of mean_Nao(comparator error) − "
                           "mean_PUMA-matched(comparator error) lies below 0",
            "b": "Holm-corrected (18 cells) paired t-test over 1 s blocks, p < 0.001, with the self pair lower, "
                 "and the 95 % bootstrap CI over blocks of other − own above 0"}}

    def measure(folder: Path, name: str, items: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
        paths = [(c, folder / f"validate-{label}-s{c.seed}.mcap") for label, c in items.items()]
        rec = record_configs(run, paths, f"validation trajectories ({name})")
        convert_sessions(run, [p for _, p in paths], folder / f"ds-{name}", f"converting validation ({name})")
        ds = open_dataset(folder / f"ds-{name}")
        ids = session_ids(ds)
        return {label: speeds(ds, ids[r["file"]]) for label, r in zip(items, rec)}, [r["file"] for r in rec]

    def fn(folder: Path) -> dict[str, Any]:
        sp, files = measure(folder, "round0", trajs)
        tried = []
        prof = match_profile(sp["nao"], **shape)
        for i in (1, 2):
            c = trajectory_configs(cfg, prof, seed=cfg.validation_seed)["puma-matched"]
            got, f = measure(folder, f"round{i}", {f"puma-matched-{i}": c})
            files += f
            got = got[f"puma-matched-{i}"]
            tried.append({"round": i, **prof, "speeds": got, "mismatch": mismatch(sp["nao"], got)})
            prof = match_profile(sp["nao"], got, prof, **shape)
        best = min(tried, key=lambda r: r["mismatch"])
        chosen = {"puma_move": best["puma_move"], "puma_ramp": best["puma_ramp"]}
        return {"seeds": [c.seed for c in trajs.values()], "files": files, "speeds": sp, "matching": tried,
                "matched": chosen, "matched_speeds": best["speeds"], "matched_mismatch": best["mismatch"],
                "rule": "the PUMA stroke profile (share of the stroke moving, trapezoid ramp) whose mean and peak "
                        "(p99) step over moving frames are nearest the Nao's (largest relative difference), of an "
                        "analytic match and its one correction by the measured ratios",
                **claims,
                "unit": {"a": "stroke (reversal of the motion along x by > 5 mm)", "b": f"{cfg.window_s:g} s block"},
                "config": {k: config_dict(c) for k, c in trajs.items()}}

    return run.stage("validate", {"trajectories": {k: config_dict(c) for k, c in trajs.items()},
                                  "moving_step_m": MOVING_STEP_M, "matching": shape, "speeds_of": "xyz_true",
                                  **claims}, fn)


def collect(run: Run, cfg: Config, matched: dict[str, float]) -> tuple[Path, dict[str, Any]]:
    """Record the training pools, the test trajectories, and convert them all into one dataset (stages)."""
    from sensorimotor.experiments.recording import config_dict, record_configs, record_each, record_pool
    from sensorimotor.experiments.sessions import convert_sessions

    cfg.seeds_apart()
    pools = {"robot": (_babble(cfg), cfg.robot_samples, cfg.robot_session_s, cfg.first_seed_robot),
             "teacher": (_teach(cfg), cfg.teacher_samples, cfg.teacher_session_s, cfg.first_seed_teacher)}
    sessions: dict[str, Any] = {}
    for mover, (make, need, session_s, first) in pools.items():
        params = {"example": config_dict(make(first, session_s)), "need": need, "count": asdict(FULL_WINDOW)}

        def record(folder: Path, make: Any = make, need: int = need, session_s: float = session_s,
                   first: int = first, mover: str = mover) -> list[dict[str, Any]]:
            return record_pool(run, folder, make, label=mover, count=FULL_WINDOW, need=need, session_s=session_s,
                               first_seed=first, description=f"{mover} training sessions", seed_block=TRAIN_BLOCK)

        sessions[mover] = run.stage(f"record-{mover}", params, record)

    tests = {"robot": (_babble(cfg), cfg.test_robot_s, cfg.test_seed_robot),
             "teacher": (_teach(cfg), cfg.test_teacher_s, cfg.test_seed_teacher)}
    trajectories = trajectory_configs(cfg, matched)

    def record_tests(folder: Path) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for mover, (make, duration, first) in tests.items():
            out[mover] = record_each(run, folder, make, label=f"{mover}-test", count=FULL_WINDOW,
                                     need=cfg.test_frames, seeds=[first + i for i in range(cfg.test_trajectories)],
                                     duration=duration, description=f"{mover} test trajectories")
        items = [(c, folder / f"trajectory-{label}-s{c.seed}.mcap") for label, c in trajectories.items()]
        out["trajectories"] = dict(zip(trajectories, record_configs(run, items, "Nao and PUMA trajectories")))
        return out

    params = {"tests": {m: config_dict(make(first, d)) for m, (make, d, first) in tests.items()},
              "n": cfg.test_trajectories, "need": cfg.test_frames,
              "trajectories": {k: config_dict(c) for k, c in trajectories.items()}}
    # the test trajectories come after the validate stage, which chose the matched PUMA's stroke profile
    sessions["tests"] = run.stage("record-tests", params, record_tests, deps=["validate"])
    files = {m: [r["file"] for r in sessions[m]] for m in MOVERS}
    test_files = {m: [r["file"] for r in sessions["tests"][m]] for m in MOVERS}
    traj_files = {k: r["file"] for k, r in sessions["tests"]["trajectories"].items()}
    paths = [run.folder / f"record-{m}" / f for m in MOVERS for f in files[m]] + \
            [run.folder / "record-tests" / f for m in MOVERS for f in test_files[m]] + \
            [run.folder / "record-tests" / f for f in traj_files.values()]

    def convert(folder: Path) -> dict[str, Any]:
        convert_sessions(run, paths, folder / "ds", "converting")
        return {"files": [p.name for p in paths]}

    run.stage("dataset", {"files": [p.name for p in paths]}, convert,
              deps=["record-robot", "record-teacher", "record-tests"])
    return run.folder / "dataset" / "ds", {"sessions": sessions, "files": files, "test_files": test_files,
                                           "trajectory_files": traj_files}


# -- evaluation ----------------------------------------------------------------------------------------------
def test_frames(ds: Any, session: str, n: int) -> np.ndarray:
    """The first `n` frames of `session` with four seen frames before them (the frames every config tests on)."""
    tr = ds.transitions(*B_SETS, FULL_WINDOW.history, where=f"session = '{session}'")
    return np.sort(tr.frame)[:n]


def _simulate(pair: Any, ds: Any, session: str, frames: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(frames, errors) of `pair` on `session`, restricted to `frames` when given."""
    tr = ds.transitions(pair.spec.state, pair.spec.motor, pair.spec.history, where=f"session = '{session}'")
    if frames is not None:
        tr = tr.select(np.isin(tr.frame, frames))
    order = np.argsort(tr.frame)
    tr = tr.select(order)
    return tr.frame.astype(np.int64), pair.simulate_transitions(tr).error


def evaluate_b(cfg: Config, ds: Any, models: Path, test_files: dict[str, list[str]]) -> dict[str, Any]:
    """(b): per test trajectory its frames and, per configuration, both pairs' per-frame errors; per cell the
    t-test and own/other ratio; per configuration the sliding-window decisions."""
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.experiments.stats import t_test, window_means
    from sensorimotor.training import load_pair

    ids = session_ids(ds)
    trajectories, cells, windows = [], [], {}
    pairs = {(m, c): load_pair(models / f"{m}-{c}") for m in MOVERS for c in CONFIGS}
    for mover in MOVERS:
        for i, f in enumerate(test_files[mover]):
            frames = test_frames(ds, ids[f], cfg.test_frames)
            window = round(cfg.window_s * float(ds.session_row(ids[f])["fps"] or 25))
            traj: dict[str, Any] = {"label": f"{mover} trajectory {i + 1}", "mover": mover, "file": f,
                                    "frames": frames.tolist(), "errors": {},
                                    "baselines": b_baselines(ds, ids[f], frames)}
            base = {k: float(np.mean(v)) for k, v in traj["baselines"].items()}
            for c in CONFIGS:
                errs = {}
                for m in MOVERS:
                    got, e = _simulate(pairs[(m, c)], ds, ids[f], frames)
                    assert np.array_equal(got, frames)
                    errs[m] = e
                traj["errors"][c] = {m: errs[m].tolist() for m in MOVERS}
                other = MOVERS[1 - MOVERS.index(mover)]
                tt = t_test(errs["robot"], errs["teacher"])
                cells.append({"config": c, "trajectory": traj["label"], "mover": mover,
                              "mean_robot": tt["mean_a"], "mean_teacher": tt["mean_b"], "t": tt["t"], "df": tt["df"],
                              "p": tt["p"], "own_other": float(errs[mover].mean() / errs[other].mean()),
                              "self_advantage": bool(errs[mover].mean() < errs[other].mean()),
                              "mean_no_motion": base["no_motion"], "mean_constant_velocity": base["constant_velocity"],
                              "own_beats_baselines": bool(errs[mover].mean() < min(base.values()))})
                ends, means = window_means(frames, np.column_stack([errs[m] for m in MOVERS]), window)
                pred = [MOVERS[j] for j in np.argmin(means, axis=1)]
                windows.setdefault(c, []).append({"trajectory": traj["label"], "mover": mover,
                                                  "window_end": ends.tolist(), "predicted": pred})
            trajectories.append(traj)
    accuracy = {c: _window_accuracy(w) for c, w in windows.items()}
    return {"trajectories": trajectories, "cells": cells, "windows": windows, "window_accuracy": accuracy,
            "window_frames": window}


def b_baselines(ds: Any, session: str, frames: np.ndarray) -> dict[str, list[float]]:
    """(b)'s trivial predictors of S(t) (hand_xyz+arm_joints, Euclidean in m and rad, as the pairs' errors) on the
    test `frames`: "no motion" S(t-1) and "constant velocity" 2 S(t-1) − S(t-2)."""
    from sensorimotor.errors import ModelError

    tr = ds.transitions(*B_SETS, 2, where=f"session = '{session}'")
    tr = tr.select(np.isin(tr.frame, frames))
    tr = tr.select(np.argsort(tr.frame))
    if not np.array_equal(tr.frame, frames):
        raise ModelError(f"the baselines of session {session} miss test frames (two seen frames before each)")
    return {k: v.tolist() for k, v in baseline_errors(tr).items()}


def b_units(cfg: Config, b: dict[str, Any], seed: int) -> dict[str, Any]:
    """(b) per independent unit: each cell's frames cut into consecutive `window_s` blocks (by frame number), the
    own and other pairs' block-mean errors, other − own with a bootstrap CI (seeded) and d_z, a paired t-test over
    the blocks, and the Holm correction of those 18 p-values (and of the 18 frame-wise ones, beside)."""
    from scipy import stats

    from sensorimotor.experiments.stats import holm, unit_effect

    rng = np.random.default_rng([seed, 1807])
    w = int(b["window_frames"])
    rows = []
    for traj in b["trajectories"]:
        frames = np.asarray(traj["frames"], np.int64)
        block = (frames - frames[0]) // max(w, 1)
        other = MOVERS[1 - MOVERS.index(traj["mover"])]
        for c in CONFIGS:
            e = traj["errors"][c]
            own = np.array([np.mean(np.asarray(e[traj["mover"]])[block == k]) for k in np.unique(block)])
            oth = np.array([np.mean(np.asarray(e[other])[block == k]) for k in np.unique(block)])
            eff = unit_effect(own, oth, rng)
            p = float(stats.ttest_rel(oth, own).pvalue) if len(own) > 1 else None
            rows.append({"config": c, "trajectory": traj["label"], "mover": traj["mover"], "blocks": int(len(own)),
                         **eff, "p_blocks": p})
    frame_p = [x["p"] for x in b["cells"]]
    adj_blocks = holm([1.0 if r["p_blocks"] is None else r["p_blocks"] for r in rows], alpha=cfg.target_p)
    adj_frames = holm(frame_p, alpha=cfg.target_p)
    for r, pa, pf in zip(rows, adj_blocks["adjusted"], adj_frames["adjusted"]):
        r["p_blocks_holm"], r["p_frames_holm"] = pa, pf
        r["self_advantage"] = bool(pa < cfg.target_p and r["mean_diff"] is not None and r["mean_diff"] > 0
                                   and r["ci"][0] is not None and r["ci"][0] > 0)
    return {"block_frames": w, "cells": rows,
            "cells_with_advantage": sum(r["self_advantage"] for r in rows), "n_cells": len(rows)}


def _window_accuracy(rows: list[dict[str, Any]]) -> dict[str, Any]:
    per = {r["trajectory"]: float(np.mean([p == r["mover"] for p in r["predicted"]])) for r in rows}
    allp = [p == r["mover"] for r in rows for p in r["predicted"]]
    return {"overall": float(np.mean(allp)), "per_trajectory": per, "windows": len(allp)}


def summarise(cfg: Config, a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """The figures of the report and the verdicts' inputs."""
    main = a["tests"]["a-mlp"]["nao"]
    cells = b["cells"]
    misses = [c for c in cells if c["own_other"] > 1 / cfg.target_margin]
    thesis_misses = sum(1 for c in THESIS_TABLES for i, (r, h, _) in enumerate(THESIS_TABLES[c])
                        if (r / h if i < 3 else h / r) > 1 / cfg.target_margin)
    return {
        "a": {"mean_nao_mm": main["mean_a"], "mean_puma_mm": main["mean_b"], "t": main["t"], "df": main["df"],
              "p": main["p"], "self_advantage": main["mean_a"] < main["mean_b"] and main["p"] < cfg.target_p},
        "b": {"cells_with_advantage": sum(c["self_advantage"] and c["p"] < cfg.target_p for c in cells),
              "cells": len(cells), "margin_misses": len(misses), "thesis_margin_misses": thesis_misses,
              "max_own_other": max(c["own_other"] for c in cells), "max_p": max(c["p"] for c in cells),
              "window_accuracy": {c: v["overall"] for c, v in b["window_accuracy"].items()},
              "cells_beating_baselines": sum(c["own_beats_baselines"] for c in cells)},
    }


def run(run: Run, cfg: Config) -> Outcome:
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.replays import write_replay

    val = validate(run, cfg)
    dataset, rec = collect(run, cfg, val["matched"])
    trained = train(run, cfg, dataset, rec["files"])
    ds = open_dataset(dataset)
    models = run.folder / "models"
    a = evaluate_a(cfg, ds, models, rec["trajectory_files"])
    b = evaluate_b(cfg, ds, models, rec["test_files"])
    s = summarise(cfg, a, b)
    figures = SR.figures(run, cfg, ds, rec, a, b)
    rrd_b = write_replay(run, dataset, [rec["test_files"]["robot"][0], rec["test_files"]["teacher"][0]],
                         [models / "robot-A", models / "teacher-A"], (), deps=["dataset", "models"])
    rrd_a = write_replay(run, dataset, [rec["trajectory_files"]["nao"], rec["trajectory_files"]["puma"]],
                         [models / "a-mlp"], (), deps=["dataset", "models"], stage="replay-a")
    au, bu = a_units(cfg, a, run.seed), b_units(cfg, b, run.seed)
    crit = au["one-step a-mlp − constant velocity"]["diff"]
    s["a_one_step"] = {"criterion": crit, "self_advantage": crit["high"] is not None and crit["high"] < 0}
    s["b_units"] = {"cells_with_advantage": bu["cells_with_advantage"], "cells": bu["n_cells"]}
    ec = efference(cfg, ds, models, rec["trajectory_files"])
    eu = efference_units(ec, run.seed)
    crit = eu["comparator"]["diff"]
    s["a_efference"] = {"criterion": crit, "self_advantage": crit["high"] is not None and crit["high"] < 0}
    # (a)'s old posing (S* from S(t-1), S(t)) stays in the figures as the negative control, not as a verdict
    verdicts = {"a_one_step_self_advantage": s["a_one_step"]["self_advantage"],
                "b_self_advantage_all_cells": s["b"]["cells_with_advantage"] == s["b"]["cells"],
                "b_units_all_cells_holm": bu["cells_with_advantage"] == bu["n_cells"],
                "a_efference_self_advantage": s["a_efference"]["self_advantage"],
                "b_own_beats_baselines_all_cells": s["b"]["cells_beating_baselines"] == s["b"]["cells"],
                "b_margin_beats_thesis": s["b"]["margin_misses"] < s["b"]["thesis_margin_misses"]}
    results = {
        "setup": {"sessions": rec["sessions"], "trained": trained,
                  "held_out": "test trajectories are separate sessions from seeds training never saw: robot "
                              f"{[r['seed'] for r in rec['sessions']['tests']['robot']]}, teacher "
                              f"{[r['seed'] for r in rec['sessions']['tests']['teacher']]}, Nao/PUMA trajectories "
                              f"{cfg.trajectory_seed}; training seeds from {cfg.first_seed_robot} (robot) and "
                              f"{cfg.first_seed_teacher} (teacher)"},
        "figures": s,
        "thesis": {"a": THESIS_A, "b_samples": THESIS_B_SAMPLES, "tables": THESIS_TABLES,
                   "topology": THESIS_TOPOLOGY},
        "validate": val, "a": a, "b": b, "a_units": au, "b_units": bu, "a_efference": ec, "a_efference_units": eu,
        "files": {"figures": figures, "replay": rrd_b, "replay_a": rrd_a},
    }
    report = SR.report(run, cfg, rec, trained, a, b, s, figures, (rrd_b, rrd_a), verdicts, val)
    return Outcome(results, report + SR.units_section(cfg, au, bu, s, eu, ec, b), verdicts)
