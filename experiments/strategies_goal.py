"""Goal babbling in the `strategies` experiment: reachable-space coverage and the forward error against samples,
goal against PR/RW/IRW (same arm, duration and number of seeds; the same held-out test set and curve sizes)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sensorimotor.experiments import report as R
from sensorimotor.experiments.goal_babbling import voxels
from sensorimotor.experiments.strategies_config import GOAL, Config


def coverage(ds: Any, sid: str, size_m: float) -> int:
    """Reachable-space coverage of one session: occupied voxels of edge `size_m` (m) by the hand marker's
    detected positions (the dataset's marker xyz, m)."""
    mk = ds.markers(sid, ds.session_row(sid)["effector"])
    det = mk.column("detected").to_numpy(zero_copy_only=False)
    if not det.any():
        return 0
    return voxels(np.array(mk.column("xyz").to_pylist(), dtype=np.float64)[det], size_m)


def goal_curves(cfg: Config, ds: Any, ids: dict[str, str], goal_files: list[str], sizes: list[int],
                test: dict[str, np.ndarray]) -> dict[str, dict[str, Any]]:
    """Per goal session: forward error (mm) on the held-out test set against `sizes` (seeded random subsets, as
    `curves`), None where the session holds fewer than n or than k samples; and of the whole session."""
    from sensorimotor.training import ForwardModel

    out = {}
    for i, f in enumerate(goal_files):
        tr = ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{ids[f]}'")
        order = np.random.default_rng([cfg.test_seed, 1000 + i]).permutation(len(tr))

        def error(sel: np.ndarray) -> float:
            model = ForwardModel(n_neighbors=cfg.knn.n_neighbors, scale_inputs=cfg.knn.scale_inputs)
            model.fit(tr.motor_prev[sel], tr.state_next[sel])
            return float(np.linalg.norm(model.predict(test["q"]) - test["hand"], axis=1).mean() * 1000)

        by_n = [error(np.sort(order[:n])) if cfg.knn.n_neighbors <= n <= len(tr) else None for n in sizes]
        out[f] = {"samples": len(tr), "error_by_samples_mm": by_n,
                  "error_mean_mm": error(np.arange(len(tr))) if len(tr) >= cfg.knn.n_neighbors else None}
    return out


def _stats(values: list[float]) -> dict[str, float] | None:
    a = np.array([v for v in values if v is not None], dtype=np.float64)
    if not len(a):
        return None
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
            "min": float(a.min()), "max": float(a.max()), "n": int(len(a))}


def summarise_goal(cfg: Config, files: dict[str, list[str]], cov: dict[str, int],
                   errors: dict[str, dict[str, Any]], sizes: list[int]) -> dict[str, Any]:
    """Per strategy (PR, RW, IRW, goal): coverage, samples, full-session forward error and the curve against
    samples (mean/std over seeds; None at a size some seed lacks); which strategy wins each."""
    per = {}
    for s in (*cfg.strategies, GOAL):
        e = [errors[f] for f in files[s]]
        curve = [_stats([x["error_by_samples_mm"][j] for x in e]) for j in range(len(sizes))]
        per[s] = {"voxels": _stats([cov[f] for f in files[s]]), "samples": _stats([x["samples"] for x in e]),
                  "forward_error_mm": _stats([x["error_mean_mm"] for x in e]),
                  "curve_by_samples_mm": [None if c is None or c["n"] < len(e) else c for c in curve]}
    fwd = {s: p["forward_error_mm"]["mean"] for s, p in per.items() if p["forward_error_mm"]}
    vox = {s: p["voxels"]["mean"] for s, p in per.items()}
    best_fwd, best_vox = min(fwd, key=fwd.get), max(vox, key=vox.get)
    return {"per_strategy": per, "sizes": sizes, "voxel_m": cfg.voxel_m, "best_forward_error": best_fwd,
            "best_coverage": best_vox, "goal_wins_forward_error": best_fwd == GOAL,
            "goal_wins_coverage": best_vox == GOAL}


def report_lines(cfg: Config, g: dict[str, Any], goal_seeds: list[int]) -> list[str]:
    """The report's goal section."""
    ps, sts = g["per_strategy"], (*cfg.strategies, GOAL)

    def ms(st: dict[str, float] | None, digits: int = 3) -> str:
        return "–" if st is None else f"{R.fmt(st['mean'], digits)} ± {R.fmt(st['std'], 2)}"

    fwd = ("**Goal babbling wins on forward error**" if g["goal_wins_forward_error"] else
           f"**Goal babbling does not win on forward error**: {g['best_forward_error'].upper()} has the lowest "
           "mean full-session forward error")
    cov = ("goal babbling covers the most reachable space" if g["goal_wins_coverage"] else
           f"goal babbling does not cover the most reachable space ({g['best_coverage'].upper()} does)")
    return ["## Goal babbling against PR, RW, IRW", "",
            f"Goal babbling (`strategy = \"goal\"`), the same arm, {cfg.seeds} sessions of {cfg.duration_s:g} s "
            f"(seeds {', '.join(map(str, goal_seeds))}), against the PR/RW/IRW training sessions above; the same "
            f"held-out test set and {cfg.knn.n_neighbors}-NN. Coverage = occupied {cfg.voxel_m * 100:g} cm voxels of the hand "
            "marker's detected positions. Mean ± std over seeds.", "",
            R.table(["", *[s.upper() for s in sts]], [
                ["coverage (voxels)", *[ms(ps[s]["voxels"], 4) for s in sts]],
                ["samples per session", *[ms(ps[s]["samples"], 4) for s in sts]],
                ["forward error, full session (mm)", *[ms(ps[s]["forward_error_mm"]) for s in sts]],
                *[[f"forward error, {n} samples (mm)", *[ms(ps[s]["curve_by_samples_mm"][j]) for s in sts]]
                  for j, n in enumerate(g["sizes"])],
            ]), "",
            f"- {fwd}; {cov}.", ""]
