"""Goal babbling against PR, RW and IRW: reachable-space coverage and the forward error against samples.

Run: ``.venv/bin/python -m sensorimotor.experiments.goal_babbling -o DIR [--duration 120] [--seeds 4] [--jobs 2]``

Every strategy babbles the `strategies` experiment's arm (right) for the same simulated duration with the same
seeds (`first_seed` + i), recorded as one campaign (`record campaign`) into one dataset. Per session:

- coverage: occupied 1 cm voxels of the hand's detected positions (torso frame; `voxels`);
- the forward error of the whole session (same duration) and against samples: a 5-NN forward model (arm joints -> hand, as in `strategies`) fitted on
  the session's first n transitions, its mean error on a held-out test set — the detections of one session
  per strategy with the seed `test_seed`, the same number drawn from each (seeded), pooled — so no strategy is
  tested on its own kind only, and none dominates the test set.

Mean and spread (sample standard deviation, min-max) over the seeds are printed and written to
``DIR/goal_babbling.json``. Not yet a stage of the `strategies` experiment (see docs/experiments.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

STRATEGIES = ("pr", "rw", "irw", "goal")


def voxels(xyz: np.ndarray, size: float = 0.01) -> int:
    """Occupied voxels of edge `size` (m) by the finite rows of `xyz` (n, 3) m."""
    xyz = np.asarray(xyz, float).reshape(-1, 3)
    xyz = xyz[np.isfinite(xyz).all(axis=1)]
    if not len(xyz):
        return 0
    return len(np.unique(np.floor(xyz / size).astype(np.int64), axis=0))


def stats(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, float)
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
            "min": float(a.min()), "max": float(a.max())}


def compare(out: Path, *, arm: str = "right", duration: float = 120.0, seeds: int = 4, first_seed: int = 4000,
            test_seed: int = 4999, jobs: int = 2, k: int = 5,
            sizes: tuple[int, ...] = (25, 50, 100, 200, 400, 800)) -> dict[str, Any]:
    """Record, convert and compare (see the module docstring); returns the results written to JSON."""
    from sensorimotor.campaign import plan
    from sensorimotor.campaign_run import run
    from sensorimotor.datasets import open_dataset
    from sensorimotor.engine import LocalEngine
    from sensorimotor.training import ForwardModel

    out.mkdir(parents=True, exist_ok=True)
    doc = {"grid": {"strategy": list(STRATEGIES), "arm": [arm], "duration": [duration],
                    "seed": [first_seed + i for i in range(seeds)] + [test_seed]}}
    specs = plan(doc, out)
    report = run(specs, out / "campaign", engine=LocalEngine(jobs), dataset=out / "ds")
    failed = [o.name for o in report.outcomes if o.status == "failed"]
    if failed:
        raise SystemExit(f"sessions failed: {failed}")
    ds = open_dataset(out / "ds")
    by_name = {s.name: s for s in specs}
    rows = ds.sessions.to_pylist()
    sid = {}
    for r in rows:  # campaign session name -> dataset session id, through the file name
        name = Path(r["source_file"]).stem
        if name in by_name:
            o = by_name[name].options
            sid[(o["strategy"], o["seed"])] = r["session"]
    test_q, test_x = [], []
    for st in STRATEGIES:
        tr = ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{sid[(st, test_seed)]}'")
        test_q.append(tr.motor_prev)
        test_x.append(tr.state_next)
    # The same number from each strategy (seeded draw), so that no strategy's reached space dominates the test.
    n_each = min(len(q) for q in test_q)
    rng = np.random.default_rng(test_seed)
    pick = [np.sort(rng.choice(len(q), n_each, replace=False)) for q in test_q]
    tq = np.concatenate([q[i] for q, i in zip(test_q, pick)])
    tx = np.concatenate([x[i] for x, i in zip(test_x, pick)])
    per: dict[str, list[dict[str, Any]]] = {st: [] for st in STRATEGIES}
    for st in STRATEGIES:
        for i in range(seeds):
            s = sid[(st, first_seed + i)]
            row = ds.session_row(s)
            mk = ds.markers(s, row["effector"])
            det = mk.column("detected").to_numpy(zero_copy_only=False)
            xyz = np.array(mk.column("xyz").to_pylist(), dtype=float)[det] if det.any() else np.empty((0, 3))
            tr = ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{s}'")
            curve = []
            for n in sizes:
                if n > len(tr) or n < k or not len(tq):
                    curve.append(None)
                    continue
                m = ForwardModel(n_neighbors=k)
                m.fit(tr.motor_prev[:n], tr.state_next[:n])
                curve.append(float(np.linalg.norm(m.predict(tq) - tx, axis=1).mean() * 1000))
            err_full = None  # too few samples (or no test set) for a k-NN: no error, not a made-up one
            if len(tr) >= k and len(tq):
                full = ForwardModel(n_neighbors=k)
                full.fit(tr.motor_prev, tr.state_next)
                err_full = float(np.linalg.norm(full.predict(tq) - tx, axis=1).mean() * 1000)
            per[st].append({"seed": first_seed + i, "detections": int(row["detections"]),
                            "voxels_1cm": voxels(xyz), "samples": len(tr), "error_by_samples_mm": curve,
                            "error_full_mm": err_full})
    summary = {}
    for st in STRATEGIES:
        p = per[st]
        curve = []
        for j in range(len(sizes)):
            vals = [x["error_by_samples_mm"][j] for x in p]
            curve.append(None if any(v is None for v in vals) else stats(vals))
        summary[st] = {"voxels_1cm": stats([x["voxels_1cm"] for x in p]),
                       "detections_per_s": stats([x["detections"] / duration for x in p]),
                       "samples": stats([x["samples"] for x in p]), "error_by_samples_mm": curve,
                       "error_full_mm": stats(full_errors) if (full_errors := [x["error_full_mm"] for x in p
                                                                                 if x["error_full_mm"] is not None])
                       else None}
    results = {"arm": arm, "duration_s": duration, "seeds": [first_seed + i for i in range(seeds)],
               "test_seed": test_seed, "test_samples": len(tq), "k": k, "sizes": list(sizes),
               "summary": summary, "sessions": per, "wall_s": report.wall_time}
    (out / "goal_babbling.json").write_text(json.dumps(results, indent=1))
    return results


def _ms(s: dict[str, float] | None, digits: int = 1) -> str:
    return "-" if s is None else f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--out", type=Path, required=True)
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    r = compare(a.out, duration=a.duration, seeds=a.seeds, jobs=a.jobs)
    print(f"{r['arm']} arm, {r['duration_s']:g} s per session, seeds {r['seeds']}, test set {r['test_samples']} "
          f"detections (seed {r['test_seed']}, all strategies)")
    print("strategy  voxels (1 cm)     detections/s   samples         error, whole session  "
          + "  ".join(f"err@{n:<5d}" for n in r["sizes"]) + "  (mm)")
    for st, s in r["summary"].items():
        print(f"{st:8s}  {_ms(s['voxels_1cm']):16s}  {_ms(s['detections_per_s'], 2):13s}  "
              f"{_ms(s['samples'], 0):14s}  {_ms(s['error_full_mm']):20s}  "
              + "  ".join(f"{_ms(c):>9s}" if c else f"{'-':>9s}" for c in s["error_by_samples_mm"]))


if __name__ == "__main__":
    main()
