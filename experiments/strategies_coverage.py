"""The trivial reference beside the `strategies` experiment's reachable-space coverage: uniform random joint
sampling.

N arm configurations drawn uniformly (seeded) within the babbling ranges every random strategy shares (the box the
strategies babble in), posed in the simulator (`SimExecutor`; `Config.coverage_settle_s`, by default no settling:
the hand where the configuration puts it), and their hand positions counted with the same measure as a session's
coverage (occupied voxels of edge `voxel_m`). Each session
is compared with the first N draws, N = its own number of detected hand positions: what the same sample budget
covers with no strategy at all and no camera (every position counts, seen or not) — an upper reference for a
memoryless sampler, not a floor. One draw of the largest N serves every session (prefixes), so that sessions with
equal N meet the same reference.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sensorimotor.experiments import report as R
from sensorimotor.experiments.goal_babbling import voxels
from sensorimotor.experiments.runner import Run
from sensorimotor.experiments.strategies_config import GOAL, Config


def detected_count(ds: Any, sid: str) -> int:
    """Detected hand positions of one session (the samples its coverage counts)."""
    mk = ds.markers(sid, ds.session_row(sid)["effector"])
    return int(np.asarray(mk.column("detected").to_numpy(zero_copy_only=False), bool).sum())


def babbling_box(ds: Any, ids: dict[str, str], files: list[str]) -> tuple[list[float], list[float]]:
    """The joint ranges (rad) the sessions `files` babbled in.

    Raises:
        SensorimotorError: the sessions' ranges differ (no single box to sample).
    """
    import json

    from sensorimotor.errors import SensorimotorError

    boxes = {f: (json.loads(ds.session_row(ids[f])["params"])["babble"]["lower"],
                 json.loads(ds.session_row(ids[f])["params"])["babble"]["upper"]) for f in files}
    first = next(iter(boxes.values()))
    for f, b in boxes.items():
        if not np.allclose(b, first):
            raise SensorimotorError(f"session {f} babbled in other joint ranges than {files[0]}: no common box "
                                    "for the uniform coverage baseline")
    return [float(x) for x in first[0]], [float(x) for x in first[1]]


def uniform_baseline(run: Run, cfg: Config, ds: Any, ids: dict[str, str], files: dict[str, list[str]]
                     ) -> dict[str, Any]:
    """The draw (q (n, 4) rad, hand (n, 3) m, torso frame; n = the largest N) and, per session of `files` (strategy -> files, goal
    included), its detected samples N, its coverage and the first N draws' coverage (voxels)."""
    random = [f for st in cfg.strategies for f in files[st]]
    lower, upper = babbling_box(ds, ids, random)
    counts = {f: detected_count(ds, ids[f]) for fs in files.values() for f in fs}
    n = max(counts.values())
    from sensorimotor.recorder.world.execute import SimExecutor

    q = np.random.default_rng(cfg.coverage_seed).uniform(lower, upper, size=(n, len(lower)))
    advance = run.task("posing uniform configurations", 1)
    hand = SimExecutor(cfg.arm, settle_s=cfg.coverage_settle_s).execute(q, motor_set="arm_joints")
    advance(1, f"{n} configurations")
    return {"seed": cfg.coverage_seed, "lower": lower, "upper": upper, "q": q, "hand": hand,
            "samples": counts, "baseline_voxels": {f: voxels(hand[:counts[f]], cfg.voxel_m) for f in counts}}


def summarise(cfg: Config, base: dict[str, Any], coverage: dict[str, int], files: dict[str, list[str]]
              ) -> dict[str, Any]:
    """Per strategy (goal included): mean coverage, mean uniform-baseline coverage and their ratio."""
    per = {}
    for st in (*cfg.strategies, GOAL):
        model = float(np.mean([coverage[f] for f in files[st]]))
        ref = float(np.mean([base["baseline_voxels"][f] for f in files[st]]))
        per[st] = {"model_mean_voxels": model, "baseline_mean_voxels": ref, "ratio": model / ref if ref else None,
                   "samples_mean": float(np.mean([base["samples"][f] for f in files[st]]))}
    settle = (f"settled {cfg.coverage_settle_s:g} s" if cfg.coverage_settle_s > 0 else
              "the pose set, one physics step, no settling")
    return {"rule": "uniform random arm configurations in the babbling ranges, as many as the session's detected "
                    f"hand positions, posed in the simulator ({settle}); the same voxel count", "per_strategy": per}


def report_lines(cfg: Config, s: dict[str, Any]) -> list[str]:
    """The report's section: each strategy's coverage beside the uniform baseline's."""
    rows = [[st.upper(), R.fmt(v["samples_mean"], 4), R.fmt(v["model_mean_voxels"], 4),
             R.fmt(v["baseline_mean_voxels"], 4), R.fmt(v["ratio"])] for st, v in s["per_strategy"].items()]
    return ["## Coverage beside a trivial sampler", "",
            f"Baseline: {s['rule']} (seed {cfg.coverage_seed}; every position counts, seen by the camera or not: "
            "an upper reference for a sampler without strategy). Mean over seeds; "
            f"{cfg.voxel_m * 100:g} cm voxels.", "",
            R.table(["strategy", "detected samples", "coverage (voxels)", "uniform baseline (voxels)",
                     "model / baseline"], rows), ""]
