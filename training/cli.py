"""`sensorimotor train` and `sensorimotor evaluate`: thin commands over `training.jobs` and `training._evaluate`."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from typing import TYPE_CHECKING

import typer

from sensorimotor.console import (check_output, err_console, guarded, make_progress, out_console, print_table,
                                  safe, warn)
from sensorimotor.errors import SensorimotorError, UsageError
from sensorimotor.paths import check_replace

if TYPE_CHECKING:  # scikit-learn, skops and PyArrow are imported inside the commands (`--help` must not wait)
    from rich.table import Table

    from sensorimotor.training._evaluate import Executor
    from sensorimotor.training.jobs import JobResult

TRAIN_HELP = """Train forward/inverse model pairs from a dataset: a TOML job file, or one job from flags.

Each job writes a model artifact folder (pair.json + skops files) and prints its held-out errors.

Examples:

  sensorimotor train --dataset ds --state hand_xyz --motor arm_joints --history 1 --backend knn --k 5 -o model

  sensorimotor train --dataset ds --state hand_xyz --motor arm_targets --where "arm = 'left'" --split time -o left

  sensorimotor train jobs.toml -o models --jobs 2

  sensorimotor train jobs.toml -o models --engine ray --force
"""

EVALUATE_HELP = """Evaluate a model artifact on a dataset: forward error, inverse→forward simulation error.

On the dataset it was trained on (with its --where passed again), the held-out part of its split is used.
Position errors are in mm. --execute runs the simulated commands on the simulated robot.

Examples:

  sensorimotor evaluate model --dataset ds

  sensorimotor evaluate model --dataset ds --where "arm = 'right'" --execute

A `where` stored in the model (the one it was trained with) is shown, never run: pass it again with --where
to evaluate on the same selection (and its held-out part).

  sensorimotor evaluate model --dataset ds --learning-curve -o curve

  sensorimotor evaluate model --dataset ds --where "seed = 3" --json | jq .forward.median
"""

#: The feature sets of `sensorimotor.datasets.features.FEATURE_SETS`, for the help of --state and --motor (written
#: out: importing the registry would import PyArrow before `--help` answers; a test keeps the two equal).
FEATURE_SET_NAMES = ("hand_xyz, arm_joints, hand_xyz+arm_joints, arm_targets, joint_displacement, joint_velocity, "
                     "hand_displacement, hand_velocity, hand_object, hand_object_d+arm_joints")

# Flags of the one-job form, as JobConfig keys (None = not given).
_FLAG_KEYS = ("dataset", "state", "motor", "history", "where", "object", "backend", "k", "weights", "hidden",
              "max_iter", "split", "test_fraction", "seed", "error", "name")


def _metrics_table(results: list[JobResult]) -> Table:
    from rich.table import Table
    from rich.text import Text

    table = Table(title="held-out errors (mean / median / p95)")
    for col in ("job", "train", "test", "forward", "simulation", "unit", "artifact"):
        table.add_column(col, overflow="fold")
    for r in results:
        if r.error:
            table.add_row(safe(r.name), "", "", Text(f"failed: {safe(r.error)}", style="red"), "", "", "")
            continue
        m = r.metrics
        table.add_row(safe(r.name), str(m["n_train"]), str(m["n_test"]), _fmt(m["forward"]), _fmt(m["simulation"]),
                      safe(m["unit"]), safe(r.path or ""))
    return table


def _fmt(s: dict[str, float]) -> str:
    return f"{s['mean']:.4g} / {s['median']:.4g} / {s['p95']:.4g}"


def train_command(job_file: Path | None, out: Path, jobs: int, engine: str, force: bool, quiet: bool,
                  flags: dict[str, Any], yes: bool = False) -> list[JobResult]:
    """Run the `train` command (importable for tests); returns the job results."""
    from sensorimotor.engine import get_engine
    from sensorimotor.training.jobs import MAX_JOBS, JobConfig, config_from_mapping, load_jobs, run_jobs

    given = {k: v for k, v in flags.items() if v is not None}
    if job_file is not None:
        if given:
            raise UsageError(f"give either a job file or job flags, not both (got {job_file} and "
                             f"{', '.join('--' + k.replace('_', '-') for k in given)})")
        configs = load_jobs(job_file, max_jobs=None if yes else MAX_JOBS)
        single = False
        check_output(out, force, kind="folder")
        check_replace(out, force=force, kind="folder of model artifacts", is_kind=_is_models_folder,
                      inputs=[c.dataset for c in configs], folder=True)
    else:
        missing = [k for k in ("dataset", "state", "motor") if k not in given]
        if missing:
            raise UsageError(f"missing {', '.join('--' + k for k in missing)}: give a job file or "
                             "--dataset, --state and --motor (see --help)")
        configs = [config_from_mapping(given, JobConfig(), "").validate()]
        single = True
        check_output(out, force, kind="model folder")
        from sensorimotor.training._artifacts import is_artifact_folder

        # Checked again when the artifact is saved; here so that nothing is trained for a refused output.
        check_replace(out, force=force, kind="model folder", is_kind=is_artifact_folder,
                      inputs=[configs[0].dataset], folder=True)
        if not Path(configs[0].dataset).is_dir():  # said before the progress bar starts, as every usage error
            from sensorimotor.datasets.format import not_a_dataset_folder
            from sensorimotor.errors import DatasetError

            raise DatasetError(not_a_dataset_folder(Path(configs[0].dataset)))
    the_engine = get_engine(engine, jobs)
    if not single:
        out.mkdir(parents=True, exist_ok=True)
    results: list[JobResult] = []
    with make_progress(quiet) as progress:
        task = progress.add_task("training", total=len(configs), info="")
        for result in run_jobs(configs, out, engine=the_engine, overwrite=force, single=single):
            results.append(result)
            progress.update(task, advance=1, info=result.name)
            for note in result.warnings:
                warn(note)
    if not single:
        summary = [{"name": r.name, "path": r.path, "metrics": r.metrics, "error": r.error,
                    "warnings": list(r.warnings)} for r in results]
        from sensorimotor.paths import write_text_atomic

        write_text_atomic(out / "metrics.json", json.dumps(summary, indent=2) + "\n")  # never through a link
    failed = [r for r in results if r.error]
    if not quiet and (len(results) > 1 or not failed):
        print_table(_metrics_table(results))
    if failed:
        if len(results) == 1:
            err = SensorimotorError(failed[0].error)
            err.exit_code = failed[0].exit_code
            raise err
        for r in failed:
            err_console.print(f"job {safe(repr(r.name))} failed: {safe(r.error)}")
        raise SensorimotorError(f"{len(failed)} of {len(results)} jobs failed (see above)")
    return results


def evaluate_command(model: Path, dataset: Path, where: str | None, execute: bool, curve: bool,
                     out: Path | None, force: bool, quiet: bool,
                     executor_factory: Callable[..., Executor] | None, as_json: bool = False) -> dict[str, Any]:
    """Run the `evaluate` command (importable for tests); returns the metrics (printed as JSON with `as_json`)."""
    from rich.table import Table

    from sensorimotor.training._artifacts import read_metadata
    from sensorimotor.training.evaluation import evaluate_artifact

    if curve and out is None:
        raise UsageError("--learning-curve needs -o DIR for learning_curve.csv and learning_curve.png")
    if out is not None and not curve:
        raise UsageError("-o is only used with --learning-curve")
    if execute and executor_factory is None:
        raise UsageError("--execute needs a robot executor, and none is registered (the recorder provides it)")
    if out is not None:  # checked before the work: a learning curve refits the pair many times
        check_output(out, force, kind="folder")
        if out.exists() and not out.is_dir():
            raise UsageError(f"cannot write the learning curve into {str(out)!r}: it is a file, not a folder")
        check_replace(out, force=force, kind="learning-curve folder", is_kind=_is_curve_folder,
                      inputs=[model, dataset], folder=True)
    factory = executor_factory if execute else None
    with make_progress(quiet or as_json or not curve) as progress:
        metrics = evaluate_artifact(model, dataset, where=where, executor_factory=factory,
                                    curve_out=out if curve else None, progress=progress)
    meta = read_metadata(model)
    name = meta.get("name", str(model))
    if as_json:
        typer.echo(json.dumps(metrics, indent=2))
    elif not quiet:
        table = Table(title=f"{safe(name)} on {metrics['subset']} transitions of {safe(dataset)} "
                            f"(n = {metrics['n']})")
        for col in ("error", "mean", "median", "p95", "unit"):
            table.add_column(col)
        for key in ("forward", "simulation", "simulation_mahalanobis", "inverse", "executed"):
            if key in metrics:
                unit = {"inverse": metrics["inverse_unit"], "simulation_mahalanobis": "-"}.get(key, metrics["unit"])
                s = metrics[key]
                table.add_row(key, f"{s['mean']:.4g}", f"{s['median']:.4g}", f"{s['p95']:.4g}", safe(unit))
        print_table(table)
        if "learning_curve" in metrics:
            lc = metrics["learning_curve"]
            out_console.print(f"learning curve: {safe(lc['csv'])}, {safe(lc['png'])}")
    return metrics


def _is_models_folder(path: Path) -> bool:
    """A folder `train JOB.toml` wrote (it holds metrics.json)."""
    return (Path(path) / "metrics.json").is_file()


def _is_curve_folder(path: Path) -> bool:
    """A folder holding only what `evaluate --learning-curve` writes."""
    return Path(path).is_dir() and {p.name for p in Path(path).iterdir()} <= {"learning_curve.csv",
                                                                              "learning_curve.png"}


def register(app: typer.Typer, executor_factory: Callable[..., Executor] | None = None) -> None:
    """Add `train` and `evaluate` to `app`; `executor_factory(arm=, tool=, state=)` gives the robot
    `Executor` for --execute."""

    @app.command("train", help=TRAIN_HELP)
    @guarded
    def train(
        job_file: Path = typer.Argument(None, metavar="JOB.toml", help="TOML job file (top-level keys, "
                                        "\\[grid] and \\[\\[job]] tables)."),
        out: Path = typer.Option(..., "-o", "--out", help="Output: a folder of artifacts (job file) or one "
                                 "artifact folder (flags)."),
        jobs: int = typer.Option(1, "--jobs", "-j", help="Parallel jobs (0 = one per CPU)."),
        engine: str = typer.Option("local", "--engine", help="local or ray."),
        force: bool = typer.Option(False, "--force", help="Overwrite existing outputs."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar or table."),
        dataset: str = typer.Option(None, "--dataset", metavar="PATH", help="Dataset folder."),
        state: str = typer.Option(None, "--state", metavar="SET", help=f"State feature set: {FEATURE_SET_NAMES}."),
        motor: str = typer.Option(None, "--motor", metavar="SET", help=f"Motor feature set: {FEATURE_SET_NAMES}."),
        history: int = typer.Option(None, "--history", help="Past states k (default 1; 0 = body map)."),
        where: str = typer.Option(None, "--where", metavar="SQL", help="DuckDB SQL filter over sessions and "
                                  "segments, e.g. \"arm = 'left' AND seed <> 3\"."),
        object: str = typer.Option(None, "--object", metavar="MARKER", help="Object marker id for hand_object "
                                   "sets."),
        backend: str = typer.Option(None, "--backend", help="knn (default) or mlp."),
        k: int = typer.Option(None, "--k", help="k-NN neighbours (default 5)."),
        weights: str = typer.Option(None, "--weights", help="k-NN weights: uniform or distance."),
        hidden: int = typer.Option(None, "--hidden", help="MLP hidden units (default: thesis or 2x inputs)."),
        max_iter: int = typer.Option(None, "--max-iter", help="MLP epochs (default 500)."),
        split: str = typer.Option(None, "--split", help="session (default) or time."),
        test_fraction: float = typer.Option(None, "--test-fraction", help="Held-out share (default 0.2)."),
        seed: int = typer.Option(None, "--seed", help="Seed of the split and the MLP (default 0)."),
        error: str = typer.Option(None, "--error", help="euclidean (default) or mahalanobis."),
        name: str = typer.Option(None, "--name", help="Pair name (default derived from the settings)."),
        yes: bool = typer.Option(False, "--yes", help="Train a job file that expands to more than 1,000 jobs."),
    ) -> None:
        flags = dict(zip(_FLAG_KEYS, (dataset, state, motor, history, where, object, backend, k, weights, hidden,
                                      max_iter, split, test_fraction, seed, error, name)))
        train_command(job_file, out, jobs, engine, force, quiet, flags, yes=yes)

    @app.command("evaluate", help=EVALUATE_HELP)
    @guarded
    def evaluate(
        model: Path = typer.Argument(..., metavar="MODEL", help="Model artifact folder."),
        dataset: Path = typer.Option(..., "--dataset", help="Dataset folder."),
        where: str = typer.Option(None, "--where", metavar="SQL", help="DuckDB SQL filter (a model's stored filter "
                                  "is only shown: pass it again to use it)."),
        execute: bool = typer.Option(False, "--execute", help="Run the simulated commands on the robot."),
        curve: bool = typer.Option(False, "--learning-curve", help="Refit on log-spaced sample counts."),
        out: Path = typer.Option(None, "-o", "--out", help="Folder for the learning curve CSV and PNG."),
        force: bool = typer.Option(False, "--force", help="Overwrite existing outputs."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar or table."),
        as_json: bool = typer.Option(False, "--json", help="Print the metrics as JSON on stdout (nothing else)."),
    ) -> None:
        evaluate_command(model, dataset, where, execute, curve, out, force, quiet, executor_factory, as_json)


__all__ = ["evaluate_command", "register", "train_command"]
