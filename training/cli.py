"""`sensorimotor train` and `sensorimotor evaluate`: thin commands over `training.jobs` and `training._evaluate`."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from typing import TYPE_CHECKING

import typer

from sensorimotor.console import (OUTCOME, QUIET_HELP, check_output, err_console, guarded, make_progress, out_console,
                                  print_table, safe, warn)
from sensorimotor.errors import SensorimotorError, UsageError
from sensorimotor.paths import check_replace

if TYPE_CHECKING:  # scikit-learn, skops and PyArrow are imported inside the commands (`--help` must not wait)
    from rich.table import Table

    from sensorimotor.training._evaluate import Executor
    from sensorimotor.training.jobs import JobResult

TRAIN_HELP = """Train forward/inverse model pairs: one from a DATASET and flags, or many from a TOML job file.

Each job writes a pair folder (pair.json + skops files) and prints its held-out errors.

Examples:

  sensorimotor train ds --state hand_xyz --motor arm_joints --k 5 -o pair

  sensorimotor train ds --state hand_xyz --motor arm_targets -o p2

  sensorimotor train jobs.toml -o pairs --jobs 2

  sensorimotor train jobs.toml -o pairs --engine ray --force
"""

EVALUATE_HELP = """Evaluate a PAIR on a DATASET: forward error, inverse→forward simulation error.

On the dataset it was trained on (with its --where passed again), the held-out part of its split is used.
Position errors are in mm. --execute runs the simulated commands on the simulated robot.

Examples:

  sensorimotor evaluate pair ds

  sensorimotor evaluate pair ds --where "arm = 'right'" --execute

A `where` stored in the pair (the one it was trained with) is shown, never run: pass it again with --where
to evaluate on the same selection (and its held-out part).

  sensorimotor evaluate pair ds --learning-curve -o curve

  sensorimotor evaluate pair ds --where "seed = 3" --json | jq .forward.median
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
            names = ["DATASET" if k == "dataset" else "--" + k for k in missing]
            raise UsageError(f"missing {', '.join(names)}: give a dataset folder with --state and --motor, or a "
                             "job file (see sensorimotor train --help)")
        _check_dataset(Path(given["dataset"]))  # the commonest slip first, before PyArrow (feature sets) loads
        configs = [config_from_mapping(given, JobConfig(), "").validate()]
        single = True
        from sensorimotor.paths import check_not_input

        check_not_input(out, [configs[0].dataset])  # before "exists: pass --force", which would be refused
        check_output(out, force, kind="pair folder")
        # Checked again when the artifact is saved; here so that nothing is trained for a refused output.
        check_replace(out, force=force, kind="pair folder", is_kind=_is_pair_folder,
                      inputs=[configs[0].dataset], folder=True)
        _check_dataset(Path(configs[0].dataset))
    from sensorimotor.datasets.sql import check_where

    for config in configs:  # a filter that does not parse is refused before anything is trained
        check_where(config.where)
    the_engine = get_engine(engine, jobs)
    if not single:
        out.mkdir(parents=True, exist_ok=True)
    results: list[JobResult] = []
    with make_progress(quiet) as progress:
        task = progress.add_task("training", total=len(configs), info="")
        for result in run_jobs(configs, out, engine=the_engine, overwrite=force, single=single):
            results.append(result)
            failed = sum(1 for r in results if r.error)
            # "done" only when every job trained: else the last line says how many failed
            ended = {} if not failed else {OUTCOME: "failed" if failed == len(results) else f"{failed} failed"}
            progress.update(task, advance=1, info=result.name, **ended)
            for note in result.warnings:
                warn(note)
    if not single:
        summary = [{"name": r.name, "path": r.path, "metrics": r.metrics, "error": r.error,
                    "warnings": list(r.warnings)} for r in results]
        from sensorimotor.paths import write_text_atomic

        write_text_atomic(out / "metrics.json", json.dumps(summary, indent=2) + "\n")  # never through a link
    failed = [r for r in results if r.error]
    if len(results) > 1 or not failed:  # a result: printed with --quiet too (it hides progress only)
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
    from sensorimotor.datasets.sql import check_where

    check_pair_folder(model)  # the usage errors first, before scikit-learn and skops are imported
    _check_dataset(Path(dataset))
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
    check_where(where)
    from rich.table import Table

    from sensorimotor.training._artifacts import read_metadata
    from sensorimotor.training.evaluation import evaluate_artifact

    factory = executor_factory if execute else None
    with make_progress(quiet or as_json or not curve) as progress:
        metrics = evaluate_artifact(model, dataset, where=where, executor_factory=factory,
                                    curve_out=out if curve else None, progress=progress)
    meta = read_metadata(model)
    name = meta.get("name", str(model))
    if as_json:
        typer.echo(json.dumps(metrics, indent=2))
    else:  # the result, with --quiet too (it hides the progress only)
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


def check_pair_folder(path: Path) -> Path:
    """Refuse what is not a pair folder (from `train`) in one line saying what it is instead; no heavy import."""
    from sensorimotor.paths import has_magic

    path = Path(path)
    fix = "give a folder written by `sensorimotor train`"
    if not path.exists():
        raise UsageError(f"pair {str(path)!r} does not exist: {fix}")
    if not path.is_dir():
        if has_magic(path, b"\x89MCAP0\r\n"):
            raise UsageError(f"{str(path)!r} is a session log (MCAP), not a pair folder: convert it to a dataset "
                             "(`sensorimotor convert`) and train a pair on that (`sensorimotor train`)")
        raise UsageError(f"{str(path)!r} is a file, not a pair folder: {fix}")
    if not (path / "pair.json").is_file():
        raise UsageError(f"{str(path)!r} is not a pair folder (it has no pair.json): {fix}")
    return path


def _is_pair_folder(path: Path) -> bool:
    """A folder `train` wrote (pair.json of ours); skops is imported only when such a folder exists."""
    if not (Path(path) / "pair.json").is_file():
        return False
    from sensorimotor.training._artifacts import is_artifact_folder

    return is_artifact_folder(path)


def _check_dataset(path: Path) -> None:
    """Refuse a dataset that is not a folder, before any heavy import (PyArrow only to say what it is instead)."""
    from sensorimotor.errors import DatasetError

    if not path.exists():
        raise DatasetError(f"dataset {str(path)!r} does not exist")
    if not path.is_dir():
        from sensorimotor.datasets.format import not_a_dataset_folder

        raise DatasetError(not_a_dataset_folder(path))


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
        source: Path = typer.Argument(None, metavar="DATASET|JOB.toml", help="A dataset folder (one job from "
                                      "the flags) or a TOML job file (top-level keys, \\[grid] and \\[\\[job]] "
                                      "tables)."),
        out: Path = typer.Option(..., "-o", "--out", help="Output: a folder of pair folders (job file) or one "
                                 "artifact folder (flags)."),
        jobs: int = typer.Option(1, "--jobs", "-j", help="Parallel jobs (0 = one per CPU)."),
        engine: str = typer.Option("local", "--engine", help="local or ray."),
        force: bool = typer.Option(False, "--force", help="Overwrite existing outputs."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help=QUIET_HELP),
        dataset: str = typer.Option(None, "--dataset", metavar="DATASET", hidden=True,
                                    help="Old spelling of the DATASET argument (kept for one release)."),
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
        job_file = source
        if source is not None and Path(source).is_dir():  # `train DATASET --state ... --motor ...`
            if dataset is not None:
                raise UsageError(f"the dataset is given twice ({source} and --dataset {dataset}): give it once")
            job_file, dataset = None, str(source)
        flags = dict(zip(_FLAG_KEYS, (dataset, state, motor, history, where, object, backend, k, weights, hidden,
                                      max_iter, split, test_fraction, seed, error, name)))
        train_command(job_file, out, jobs, engine, force, quiet, flags, yes=yes)

    @app.command("evaluate", help=EVALUATE_HELP)
    @guarded
    def evaluate(
        pair: Path = typer.Argument(..., metavar="PAIR", help="Pair folder (written by `train`)."),
        dataset: Path = typer.Argument(None, metavar="DATASET", help="Dataset folder to evaluate on."),
        old_dataset: Path = typer.Option(None, "--dataset", metavar="DATASET", hidden=True,
                                         help="Old spelling of the DATASET argument (kept for one release)."),
        where: str = typer.Option(None, "--where", metavar="SQL", help="DuckDB SQL filter (a pair's stored filter "
                                  "is only shown: pass it again to use it)."),
        execute: bool = typer.Option(False, "--execute", help="Run the simulated commands on the robot."),
        curve: bool = typer.Option(False, "--learning-curve", help="Refit on log-spaced sample counts."),
        out: Path = typer.Option(None, "-o", "--out", help="Folder for the learning curve CSV and PNG."),
        force: bool = typer.Option(False, "--force", help="Overwrite existing outputs."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help=QUIET_HELP),
        as_json: bool = typer.Option(False, "--json", help="Print the metrics as JSON on stdout (nothing else)."),
    ) -> None:
        if dataset is not None and old_dataset is not None:
            raise UsageError(f"the dataset is given twice ({dataset} and --dataset {old_dataset}): give it once")
        if dataset is None and old_dataset is None:
            raise UsageError("sensorimotor evaluate: missing argument 'DATASET' (see sensorimotor evaluate --help)")
        evaluate_command(pair, dataset or old_dataset, where, execute, curve, out, force, quiet, executor_factory,
                         as_json)


__all__ = ["evaluate_command", "register", "train_command"]
