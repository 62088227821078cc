"""Evaluate a saved model artifact on a dataset: the library behind `sensorimotor evaluate` (and experiments).

On the dataset the pair was trained on (same fingerprint) and with the `where` it was trained on passed again
(a stored `where` is never run on its own), the held-out part of the job's split is used; otherwise every
selected transition. With an executor factory, the simulated commands are
run on the robot of the pair's training sessions; with `curve_out`, a learning curve is written there.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.errors import ArtifactError, ModelError, SensorimotorError, UsageError
from sensorimotor.training._artifacts import load_pair
from sensorimotor.training._evaluate import Executor, evaluate_pair, learning_curve, write_learning_curve
from sensorimotor.training.jobs import JobConfig, load_transitions, split_transitions


def _non_finite(value: Any, path: str = "") -> tuple[str, float] | None:
    """The first (dotted key, value) of a non-finite float in nested metrics, or None."""
    if isinstance(value, dict):
        for k, v in value.items():
            found = _non_finite(v, f"{path}.{k}" if path else str(k))
            if found is not None:
                return found
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            found = _non_finite(v, f"{path}[{i}]")
            if found is not None:
                return found
    elif isinstance(value, (float, np.floating)) and not math.isfinite(float(value)):
        return path, float(value)
    return None


def evaluate_artifact(model: str | Path, dataset: str | Path | Any, *, where: str | None = None,
                      executor_factory: Callable[..., Executor] | None = None, executor: Executor | None = None,
                      curve_out: Path | None = None, progress: Any = None) -> dict[str, Any]:
    """Metrics of the artifact `model` on `dataset` (a folder or an open `Dataset`).

    Args:
        where: DuckDB filter of the transitions to evaluate on. A `where` stored in the artifact is never run:
            when the pair was trained on a selection, it must be passed again (or ``TRUE`` for every frame).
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
    from sensorimotor.datasets.features import FEATURE_SETS

    ds = dataset if hasattr(dataset, "transitions") else open_dataset(dataset)
    pair = load_pair(model, dataset=ds)
    spec = pair.spec
    cfg, stored = _stored_job(model, pair, ds.root, where)
    _, tr = load_transitions(cfg, ds)
    # The held-out part of the training split: same dataset and the same selection (passed again).
    same = pair.info.get("dataset") == ds.fingerprint and (where or "").strip() == (stored or "").strip()
    curve = curve_out is not None
    parts = split_transitions(tr, cfg.split, cfg.test_fraction, cfg.seed) if (same or curve) else None
    data = parts.test if same and parts is not None else tr
    if executor is None and executor_factory is not None:
        executor = robot_executor(ds, pair, executor_factory)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        # A model whose parameters overflow is reported once, below, not as a run of numpy warnings.
        warnings.simplefilter("ignore", RuntimeWarning)
        metrics = evaluate_pair(pair, data, executor)
    bad = _non_finite(metrics)
    if bad is not None:
        raise ModelError(f"model {str(model)!r} gives a non-finite {bad[0]} ({bad[1]}): its parameters are out of "
                         "range or damaged; retrain it")
    metrics["subset"] = "held-out" if same else "all selected"
    # The inverse error is a distance between motor commands, in the motor set's units (rad for joint angles).
    motor_units = set(FEATURE_SETS[spec.motor].units) if spec.motor in FEATURE_SETS else set()
    metrics["inverse_unit"] = motor_units.pop() if len(motor_units) == 1 else "SI (mixed units)"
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


def _stored_job(model: Path, pair: Any, dataset: Path, where: str | None) -> tuple[JobConfig, str | None]:
    """The evaluation job from the artifact's stored job, checked like a job file, and the stored `where`.

    A `where` stored in an artifact is SQL written by whoever made it: it is shown, never run, unless the
    user passes it again with --where (DESIGN §11).
    """
    job = pair.info.get("job", {})
    if not isinstance(job, dict):
        raise ArtifactError(f"model {str(model)!r}: the job in its pair.json is not a table, got {job!r:.80}")
    stored = job.get("where")
    if stored is not None and not isinstance(stored, str):
        raise ArtifactError(f"model {str(model)!r}: the where in its pair.json is not text, got {stored!r:.80}")
    if stored and stored.strip() and where is None:
        raise UsageError(f"model {str(model)!r} was trained on the selection where {stored!r} (stored in its "
                         "pair.json: shown, not run); to evaluate on it, pass it again: --where "
                         f"{_shell_quote(stored)} (or --where TRUE for every frame)")
    from sensorimotor.training.jobs import JobConfig, config_from_mapping

    spec = pair.spec
    stored_keys = {k: job[k] for k in ("split", "test_fraction", "seed") if k in job}
    try:
        cfg = config_from_mapping(stored_keys, JobConfig(
            dataset=str(dataset), state=spec.state, motor=spec.motor, history=spec.history, where=where,
            object=spec.object, name=pair.name or "model"), context="").validate()
    except SensorimotorError as exc:
        raise ArtifactError(f"model {str(model)!r}: the job in its pair.json is invalid: {exc}") from None
    return cfg, stored


def _shell_quote(text: str) -> str:
    """`text` quoted for a shell, readably: in double quotes when that needs no escaping."""
    if not any(c in text for c in '"$`\\!\n'):
        return f'"{text}"'
    import shlex

    return shlex.quote(text)
