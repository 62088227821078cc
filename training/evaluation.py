"""Evaluate a saved model artifact on a dataset: the library behind `sensorimotor evaluate` (and experiments).

On the dataset the pair was trained on (same fingerprint) and without a new `where`, the held-out part of the
job's split is used; otherwise every selected transition. With an executor factory, the simulated commands are
run on the robot of the pair's training sessions; with `curve_out`, a learning curve is written there.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from sensorimotor.errors import UsageError
from sensorimotor.training._artifacts import load_pair
from sensorimotor.training._evaluate import Executor, evaluate_pair, learning_curve, write_learning_curve
from sensorimotor.training.jobs import JobConfig, load_transitions, split_transitions


def evaluate_artifact(model: str | Path, dataset: str | Path | Any, *, where: str | None = None,
                      executor_factory: Callable[..., Executor] | None = None, executor: Executor | None = None,
                      curve_out: Path | None = None, progress: Any = None) -> dict[str, Any]:
    """Metrics of the artifact `model` on `dataset` (a folder or an open `Dataset`).

    Args:
        where: DuckDB filter of the transitions to evaluate on; None = the job's own selection.
        executor_factory: `factory(arm=, tool=, state=)` -> `Executor`; when given, the simulated commands are
            executed on that robot (the arm and tool of the pair's training sessions, looked up in `dataset`).
        executor: a robot to execute on, given directly (e.g. when `dataset` does not hold the training
            sessions); it takes precedence over `executor_factory`.
        curve_out: folder for `learning_curve.csv` / `.png` (refit on log-spaced subsets of the training part).
        progress: a rich-like progress for the learning curve.

    Returns:
        `evaluate_pair`'s metrics plus ``subset`` ("held-out" or "all selected") and, with `curve_out`,
        ``learning_curve`` {csv, png, rows}.
    """
    from sensorimotor.datasets import open_dataset

    ds = dataset if hasattr(dataset, "transitions") else open_dataset(dataset)
    pair = load_pair(model, dataset=ds)
    job = dict(pair.info.get("job", {}))
    spec = pair.spec
    cfg = JobConfig(dataset=str(ds.root), state=spec.state, motor=spec.motor, history=spec.history,
                    where=where if where is not None else job.get("where"), object=spec.object,
                    split=job.get("split", "session"), test_fraction=float(job.get("test_fraction", 0.2)),
                    seed=int(job.get("seed", 0)), name=pair.name)
    _, tr = load_transitions(cfg, ds)
    same = pair.info.get("dataset") == ds.fingerprint and where is None
    curve = curve_out is not None
    parts = split_transitions(tr, cfg.split, cfg.test_fraction, cfg.seed) if (same or curve) else None
    data = parts.test if same and parts is not None else tr
    if executor is None and executor_factory is not None:
        executor = robot_executor(ds, pair, executor_factory)
    metrics = evaluate_pair(pair, data, executor)
    metrics["subset"] = "held-out" if same else "all selected"
    if curve and parts is not None and curve_out is not None:
        rows = learning_curve(pair, parts.train, parts.test, seed=cfg.seed, progress=progress)
        csv_path, png_path = write_learning_curve(rows, curve_out, title=pair.name)
        metrics["learning_curve"] = {"csv": str(csv_path), "png": str(png_path), "rows": rows}
    return metrics


def robot_executor(ds: Any, pair: Any, factory: Callable[..., Executor]) -> Executor:
    """The robot the pair was trained on: the arm and tool of its training sessions.

    Raises:
        UsageError: the pair's sessions used more than one arm (or none is known).
    """
    used = set(pair.info.get("sessions", []))
    rows = [r for r in ds.sessions.select(["session", "arm", "tool"]).to_pylist() if r["session"] in used]
    arms = sorted({r["arm"] for r in rows if r["arm"]})
    if len(arms) != 1:
        raise UsageError(f"--execute needs a pair trained on one arm; its sessions have arms {arms or 'unknown'}")
    return factory(arm=arms[0], tool=any(bool(r["tool"]) for r in rows), state=pair.spec.state)
