"""`strategies` (thesis App. A and 3.2, Tables A.1–A.2, Fig. A.1): PR, RW and IRW babbling compared.

Each strategy babbles the right arm (the thesis gives its ranges) for 8 simulated minutes, with 4 seeds, the head
tracking the hand. Per session: detections per second, the largest possible and the largest observed jump of the
arm command, the joint distance covered by the four arm and two neck joints (Table A.2, "distance covered") and
their mean absolute actuator torque (our stand-in for the real robot's "electric current": a servo's current
follows its torque). Then a 5-NN forward model (the body map arm joints → hand, thesis 3.2) is trained on each
session's samples and tested, as in thesis Fig. 3.9, on held-out configurations: babbled in separate sessions
(held-out seeds, all three strategies), executed in the simulator, the true hand position compared with the
prediction — against the number of samples and against babbling time. Goal babbling (same arm, duration and
number of seeds, its own seeds) joins on reachable-space coverage and forward error (`strategies_goal`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments import report as R
from sensorimotor.experiments.runner import Outcome, Run
from sensorimotor.experiments.strategies_config import (  # noqa: F401  (the registry reads these here)
    GOAL, NAME, STRATEGIES, TARGET, THESIS, THESIS_CURRENT, THESIS_DETECTIONS, THESIS_DISTANCE, THESIS_MAX_JUMP,
    THESIS_RANKING, TITLE, Config, config)
from sensorimotor.experiments.strategies_measures import (baseline_lines, curves, diagnostics, held_out_set,
                                                          mean_predictor, session_measures, summarise, trajectories)
from sensorimotor.experiments.strategies_coverage import report_lines as coverage_lines
from sensorimotor.experiments.strategies_coverage import summarise as summarise_coverage
from sensorimotor.experiments.strategies_coverage import uniform_baseline
from sensorimotor.experiments.strategies_goal import coverage, goal_curves, report_lines, summarise_goal
from sensorimotor.experiments.strategies_report import _report, figures


def validate(run: Run, cfg: Config, files: dict[str, list[str]]) -> dict[str, Any]:
    """The `validate` stage: one more session per strategy with a validation seed (`validate_seed_of`); the
    5-NN body map's k is chosen from `k_candidates` by the lowest mean forward error, on every validation
    session's detected samples (their recorded hand positions), of the models fitted on each training session
    (ties: the first). Nothing of the test seeds is read here."""
    from sensorimotor.experiments.sessions import SessionSpec, convert_sessions, record_sessions

    vspecs = [SessionSpec(cfg.arm, st, cfg.validate_s, cfg.validate_seed_of(j)) for j, st in enumerate(cfg.strategies)]

    def fn(folder: Path) -> dict[str, Any]:
        from sensorimotor.datasets import open_dataset
        from sensorimotor.experiments.sessions import session_ids
        from sensorimotor.training import ForwardModel

        record_sessions(run, vspecs, folder / "record", "validation babbling")
        train = [f for st in cfg.strategies for f in files[st]]
        convert_sessions(run, [*(folder / "record" / sp.file for sp in vspecs),
                               *(run.folder / "record" / f for f in train)], folder / "ds", "converting validation")
        ds = open_dataset(folder / "ds")
        ids = session_ids(ds)
        val = [ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{ids[sp.file]}'") for sp in vspecs]
        q = np.vstack([t.motor_prev for t in val])
        hand = np.vstack([t.state_next for t in val])
        rows = []
        for k in cfg.k_candidates:
            errs = []
            for f in train:
                tr = ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{ids[f]}'")
                model = ForwardModel(n_neighbors=k, scale_inputs=cfg.knn.scale_inputs).fit(tr.motor_prev,
                                                                                          tr.state_next)
                errs.append(float(np.linalg.norm(model.predict(q) - hand, axis=1).mean() * 1000))
            rows.append({"k": k, "forward_mean_mm": float(np.mean(errs))})
        best = min(rows, key=lambda r: r["forward_mean_mm"])
        return {"seeds": [sp.seed for sp in vspecs], "n_samples": int(len(q)), "rows": rows, "k": best["k"],
                "rule": "lowest mean forward error on the validation sessions' detected samples"}

    params = {"specs": vspecs, "k_candidates": cfg.k_candidates, "knn": cfg.knn, "files": files}
    return run.stage("validate", params, fn, deps=["record"])


def run(run: Run, cfg: Config) -> Outcome:
    from dataclasses import replace

    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.replays import write_replay
    from sensorimotor.experiments.sessions import SessionSpec, convert_sessions, record_sessions, session_ids

    specs = [SessionSpec(cfg.arm, st, cfg.duration_s, cfg.seed_of(j, i))
             for j, st in enumerate(cfg.strategies) for i in range(cfg.seeds)]
    test_specs = [SessionSpec(cfg.arm, st, cfg.duration_s, cfg.test_seed_of(j)) for j, st in enumerate(cfg.strategies)]
    train_sessions = run.stage("record", {"specs": specs},
                               lambda folder: record_sessions(run, specs, folder, "babbling"))
    files = {st: [sp.file for sp in specs if sp.strategy == st] for st in cfg.strategies}
    # goal babbling: same arm, duration and number of seeds, its own seeds; a stage of its own so that the three
    # random strategies' recordings stay cached
    goal_specs = [SessionSpec(cfg.arm, GOAL, cfg.duration_s, cfg.goal_seed_of(i)) for i in range(cfg.seeds)]
    goal_sessions = run.stage("record-goal", {"specs": goal_specs},
                              lambda folder: record_sessions(run, goal_specs, folder, "goal babbling"))
    goal_files = [sp.file for sp in goal_specs]
    val = validate(run, cfg, files)
    # the test sessions only once k is frozen: the stage depends on the validate stage
    test_sessions = run.stage("record-test", {"specs": test_specs},
                              lambda folder: record_sessions(run, test_specs, folder, "held-out babbling"),
                              deps=["validate"])
    sessions = train_sessions + test_sessions
    cfg = replace(cfg, knn=replace(cfg.knn, n_neighbors=int(val["k"])))
    all_files = [sp.file for sp in specs + test_specs]
    paths = [run.folder / "record" / sp.file for sp in specs] + [run.folder / "record-test" / sp.file
                                                                  for sp in test_specs]
    paths += [run.folder / "record-goal" / f for f in goal_files]
    run.stage("dataset", {"files": all_files + goal_files}, lambda folder: convert_sessions(
        run, paths, folder / "ds", "converting"), deps=["record", "record-test", "record-goal"])
    ds_path = run.folder / "dataset" / "ds"
    test_files = [sp.file for sp in test_specs]

    def evaluate(folder: Path) -> dict[str, Any]:
        ds = open_dataset(ds_path)
        ids = session_ids(ds)
        measures = {f: session_measures(ds, ids[f], cfg.arm) for f in all_files}
        test = held_out_set(run, cfg, ds, ids, test_files)
        cv = curves(run, cfg, ds, ids, files, test, folder)
        traj = {st: trajectories(ds, ids[files[st][0]], cfg.arm, cfg.trajectory_s) for st in cfg.strategies}
        return {"measures": measures, "test": test, "curves": cv, "trajectories": traj}

    # the coverage baseline's fields are its own stage's: leaving them out keeps this stage's key as it was
    params = {k: v for k, v in vars(cfg).items() if k not in ("seeds", "duration_s", "first_seed",
                                                              "limit_margin_deg", "coverage_seed",
                                                              "coverage_settle_s")}
    ev = run.stage("evaluate", params, evaluate, deps=["dataset"])

    def diagnose(folder: Path) -> dict[str, Any]:
        ds = open_dataset(ds_path)
        ids = session_ids(ds)
        return {f: diagnostics(ds, ids[f], cfg.arm, cfg.limit_margin_deg) for f in all_files}

    def goal(folder: Path) -> dict[str, Any]:
        ds = open_dataset(ds_path)
        ids = session_ids(ds)
        train = [f for st in cfg.strategies for f in files[st]] + goal_files
        return {"coverage": {f: coverage(ds, ids[f], cfg.voxel_m) for f in train},
                "errors": goal_curves(cfg, ds, ids, goal_files, ev["curves"]["sizes"], ev["test"])}

    gl = run.stage("goal", {"voxel_m": cfg.voxel_m, "k": cfg.knn.n_neighbors, "files": goal_files}, goal,
                   deps=["dataset", "evaluate"])
    all_train = {**files, GOAL: goal_files}

    def uniform(folder: Path) -> dict[str, Any]:
        ds = open_dataset(ds_path)
        return uniform_baseline(run, cfg, ds, session_ids(ds), all_train)

    ub = run.stage("coverage-baseline", {"seed": cfg.coverage_seed, "voxel_m": cfg.voxel_m,
                                         "settle_s": cfg.coverage_settle_s, "arm": cfg.arm, "files": all_train},
                   uniform, deps=["dataset"])
    cov_base = summarise_coverage(cfg, ub, gl["coverage"], all_train)
    errors = {**{f: v for f, v in ev["curves"]["sessions"].items()}, **gl["errors"]}
    g = summarise_goal(cfg, {**files, GOAL: goal_files}, gl["coverage"], errors, ev["curves"]["sizes"])
    diag = run.stage("diagnostics", {"margin_deg": cfg.limit_margin_deg}, diagnose, deps=["dataset"])
    measures, cv = ev["measures"], ev["curves"]
    s = summarise(cfg, measures, cv, files)
    for st in cfg.strategies:
        s["per_strategy"][st]["diagnostics"] = {k: float(np.mean([diag[f][k] for f in files[st]]))
                                                for k in diag[files[st][0]]}
    figs = figures(run, cfg, s, cv, measures, files, ev["trajectories"])
    rrd = write_replay(run, ds_path, [files[st][0] for st in cfg.strategies],
                       [run.folder / "evaluate" / f"body-map-{st}" for st in cfg.strategies], (),
                       deps=["dataset", "evaluate"])
    verdicts = {f"{k}_ranking_as_thesis": tuple(s["ranking"][k]) == THESIS_RANKING[k] for k in THESIS_RANKING}
    base = mean_predictor(cfg, open_dataset(ds_path), files, ev["test"], cv)
    verdicts["forward_beats_mean_predictor"] = all(b["model_mean_mm"] < b["baseline_mean_mm"]
                                                   for b in base["per_strategy"].values())
    results = {
        "setup": {"sessions": sessions, "test_sessions": test_files,
                  "held_out": "test configurations come from separate sessions with held-out seeds "
                              f"({', '.join(str(sp.seed) for sp in test_specs)}), executed in the simulator"},
        "figures": s,
        "thesis": {"detections_per_s": THESIS_DETECTIONS, "max_jump_deg": THESIS_MAX_JUMP,
                   "distance_ratios": THESIS_DISTANCE, "current_ratios": THESIS_CURRENT, "ranking": THESIS_RANKING},
        "sessions": {f: {**measures[f], "diagnostics": diag[f], **{k: v for k, v in cv["sessions"].get(f, {}).items()
                                           if k != "test_errors_mm"}} for f in all_files},
        "test_set": {"q": ev["test"]["q"], "hand": ev["test"]["hand"], "source": ev["test"]["source"]},
        "test_errors_mm": {f: cv["sessions"][f]["test_errors_mm"] for f in cv["sessions"]},
        "curves": {"sizes": cv["sizes"], "times_s": cv["times_s"]},
        "validate": val,
        "baseline": base,
        "coverage_baseline": {**cov_base, "seed": ub["seed"], "lower": ub["lower"], "upper": ub["upper"],
                              "q": ub["q"], "hand": ub["hand"], "samples": ub["samples"],
                              "baseline_voxels": ub["baseline_voxels"]},
        "goal": {**g, "sessions": goal_sessions, "coverage": gl["coverage"], "errors": gl["errors"]},
        "files": {"figures": figs, "replay": rrd},
    }
    report = _report(run, cfg, s, measures, cv, files, test_specs, figs, rrd, verdicts)
    report += "\n".join(["", "## Validate stage (validation seeds only, before the test sessions were recorded)", "",
                         f"One session per strategy ({cfg.validate_s:g} s, seeds {', '.join(map(str, val['seeds']))}"
                         f"), {val['n_samples']} detected samples. Rule: {val['rule']}.", "",
                         R.table(["k", "forward error, mean over training sessions (mm)", "chosen"],
                                 [[r["k"], r["forward_mean_mm"], R.fmt(r["k"] == val["k"])] for r in val["rows"]]),
                         ""])
    report += "\n".join(["", *baseline_lines(base, verdicts["forward_beats_mean_predictor"])])
    report += "\n".join(["", *report_lines(cfg, g, [sp.seed for sp in goal_specs])])
    report += "\n".join(["", *coverage_lines(cfg, cov_base)])
    return Outcome(results, report, verdicts)
