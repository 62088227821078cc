"""`sensorimotor convert` and `sensorimotor dataset {info,validate,export-lerobot,remove,merge}`."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from sensorimotor.console import (CommandGroup, check_output, check_parent, err_console, guarded, make_progress,
                                  note, out_console, plural, safe)
from sensorimotor.engine import ENGINE_NAMES
from sensorimotor.errors import DatasetError, InputFileError

# PyArrow, DuckDB and the MCAP reader are imported inside the commands: `--help` must not wait for them.

DATASET_HELP = """Inspect, check, export and edit datasets.

Examples:

  sensorimotor dataset info ds

  sensorimotor dataset validate ds

  sensorimotor dataset export-lerobot ds -o ds-lerobot

  sensorimotor dataset merge left-ds right-ds -o both-ds
"""

dataset_app = typer.Typer(help=DATASET_HELP, no_args_is_help=True, cls=CommandGroup)


@guarded
def convert_cmd(
    inputs: list[Path] = typer.Argument(..., help="MCAP session files, or folders of them."),
    out: Path = typer.Option(..., "-o", "--out", help="Dataset folder (created if missing, in an existing folder; "
                             "new sessions are appended)."),
    jobs: int = typer.Option(1, "--jobs", "-j", help="Parallel workers (0 = one per CPU)."),
    engine: str = typer.Option("local", "--engine", help=f"Execution engine: {', '.join(ENGINE_NAMES)}."),
    recover: bool = typer.Option(False, "--recover", help="Salvage the readable part of damaged/truncated files."),
    fail_fast: bool = typer.Option(False, "--fail-fast", help="Stop at the first bad file and commit nothing."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress (bar and per-file lines); the summary "
                               "and errors still print."),
) -> None:
    """Convert session logs (MCAP) into a Parquet dataset.

    Files already in the dataset (same content sha256) are skipped. The dataset changes only when
    every file is done, in one atomic, locked commit. A bad file gets one line naming it and the
    reason; the others still convert (unless --fail-fast) and the exit code is 1.

    Examples:

      sensorimotor convert left.mcap right.mcap -o ds

      sensorimotor convert sessions/ -o ds --jobs 2

      sensorimotor convert killed.mcap -o ds --recover
    """
    from sensorimotor.datasets.convert import ConvertConfig, FileOutcome, convert, expand_inputs

    from sensorimotor.engine import check_jobs

    check_parent(out)  # the dataset itself is created or appended to; its parent must exist (every command's rule)
    check_jobs(jobs)  # before the progress starts: a refused command shows no progress line
    files = expand_inputs(inputs)
    progress = make_progress(quiet)
    with progress:
        task = progress.add_task("convert", total=len(files), info="")

        def on_file(o: FileOutcome) -> None:
            progress.advance(task)
            if o.status == "failed" and not fail_fast:  # with --fail-fast the raised error says it, once
                err_console.print(f"[bold red]error:[/] {safe(o.reason, markup=True)}", markup=True)

        report = convert(ConvertConfig(tuple(files), out, jobs=jobs, engine=engine, recover=recover,
                                       fail_fast=fail_fast), on_file=on_file, on_wait=note)
    if not quiet:
        for o in report.files:
            if o.status == "added":
                out_console.print(f"added {safe(o.path)} -> {safe(o.session)} ({o.frames} frames"
                                  + (", recovered" if o.recovered else "") + ")")
            elif o.status == "skipped":
                out_console.print(f"skipped {safe(o.path)}: {safe(o.reason)}")
    out_console.print(f"{safe(out)}: {len(report.added)} added, {len(report.skipped)} skipped, "
                      f"{len(report.failed)} failed")
    if report.failed:
        raise InputFileError(f"{plural(len(report.failed), 'file')} failed: " + ", ".join(str(o.path) for o in report.failed))


@dataset_app.command("info")
@guarded
def info_cmd(
    dataset: Path = typer.Argument(..., help="Dataset folder."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
) -> None:
    """Print a dataset's format version, counts, fingerprint and sessions.

    Examples:

      sensorimotor dataset info ds

      sensorimotor dataset info ds --json | jq .counts
    """
    from sensorimotor.datasets.dataset import open_dataset

    ds = open_dataset(dataset)
    cols = ["session", "kind", "behaviour", "arm", "robot", "effector", "frames", "duration", "detections",
            "recovered", "frames_salvaged", "source_file"]
    sessions = ds.sessions.select(cols).to_pylist()
    data = {"path": str(dataset), "format_version": ds.info.format_version, "fingerprint": ds.fingerprint,
            "fps": ds.info.fps, "counts": ds.info.counts, "sessions": sessions, "robots": ds.info.robots,
            "features": {k: v.to_json() for k, v in ds.features.items()}}
    if as_json:
        typer.echo(json.dumps(data, indent=2))
        return
    c = ds.info.counts
    out_console.print(f"{safe(dataset)}: {ds.info.format_version}, fingerprint {ds.fingerprint}, fps {ds.info.fps}")
    out_console.print(f"{plural(c.get('sessions', 0), 'session')}, {plural(c.get('frames', 0), 'frame')}, "
                      f"{plural(c.get('markers', 0), 'marker row')}, {plural(c.get('segments', 0), 'segment')}")
    out_console.print("joints: " + "; ".join(f"{r} ({len(v['joints'])}: {', '.join(v['columns'])})"
                                             for r, v in ds.info.robots.items()))
    for s in sessions:
        extra = f", recovered ({s['frames_salvaged']} frames salvaged)" if s["recovered"] else ""
        out_console.print(f"  {safe(s['session'])}  {safe(s['behaviour'] or '-')} {safe(s['robot'] or '-')} "
                          f"{safe(s['arm'] or '-')}  {safe(s['effector'] or '-')}  {s['frames']} frames "
                          f"({_seconds(s['duration'])}), {s['detections']} detections  "
                          f"{safe(s['source_file'])}{extra}")


@dataset_app.command("validate")
@guarded
def validate_cmd(dataset: Path = typer.Argument(..., help="Dataset folder.")) -> None:
    """Check a dataset: schemas, partitions vs sessions, monotonic timestamps, NaN/Inf, stats.

    Exit code 0 when valid, 1 with one line per problem otherwise.

    Examples:

      sensorimotor dataset validate ds
    """
    from sensorimotor.datasets.validate import validate_dataset

    problems = validate_dataset(dataset)
    for p in problems:
        err_console.print(f"[bold red]problem:[/] {safe(p, markup=True)}", markup=True)
    if problems:
        raise DatasetError(f"dataset {str(dataset)!r} is not valid: {len(problems)} problem(s)")
    out_console.print(f"{safe(dataset)}: valid")


@dataset_app.command("export-lerobot")
@guarded
def export_cmd(
    dataset: Path = typer.Argument(..., help="Dataset folder."),
    out: Path = typer.Option(..., "-o", "--out", help="Output LeRobot v3.0 folder."),
    fps: int = typer.Option(25, "--fps", help="The dataset-wide fps LeRobot requires (sessions must match)."),
    force: bool = typer.Option(False, "--force", help="Overwrite the output folder."),
) -> None:
    """Export a dataset as LeRobot v3.0 (one episode per session).

    Examples:

      sensorimotor dataset export-lerobot ds -o ds-lerobot

      rerun ds-lerobot   # Rerun's LeRobot loader opens it
    """
    from sensorimotor.datasets.lerobot import export_lerobot

    check_output(out, force, kind="folder")
    info = export_lerobot(dataset, out, fps=fps, force=force)
    out_console.print(f"wrote {safe(out)}: LeRobot {info['codebase_version']}, {info['total_episodes']} episodes, "
                      f"{info['total_frames']} frames")


@dataset_app.command("remove")
@guarded
def remove_cmd(
    dataset: Path = typer.Argument(..., help="Dataset folder."),
    sessions: list[str] = typer.Argument(..., help="Session ids to remove (see `dataset info`)."),
) -> None:
    """Remove sessions from a dataset (atomic).

    Examples:

      sensorimotor dataset remove ds babble-3f2a9c01b7e4
    """
    from sensorimotor.datasets.surgery import remove_sessions

    removed = remove_sessions(dataset, sessions, on_wait=note)
    out_console.print(f"{safe(dataset)}: removed {safe(', '.join(removed))}")


@dataset_app.command("merge")
@guarded
def merge_cmd(
    a: Path = typer.Argument(..., metavar="DATASET", help="First dataset folder."),
    b: Path = typer.Argument(..., metavar="DATASET2", help="Second dataset folder."),
    out: Path = typer.Option(..., "-o", "--out", help="Output dataset folder (new)."),
    force: bool = typer.Option(False, "--force", help="Overwrite the output folder."),
) -> None:
    """Merge two datasets into a new one (features must agree; shared sessions taken once).

    Examples:

      sensorimotor dataset merge left-ds right-ds -o both-ds
    """
    from sensorimotor.datasets.surgery import merge_datasets
    from sensorimotor.paths import check_not_input

    check_not_input(out, [a, b])  # before "exists: pass --force", which would then be refused
    check_output(out, force, kind="folder")
    info = merge_datasets(a, b, out, force=force)
    out_console.print(f"wrote {safe(out)}: {plural(info.counts['sessions'], 'session')}, "
                      f"{plural(info.counts['frames'], 'frame')}")


def _seconds(value: float | None) -> str:
    return "? s" if value is None else f"{value:.1f} s"


def register(app: typer.Typer) -> None:
    """Add `convert` and the `dataset` commands to the root CLI."""
    app.command("convert")(convert_cmd)
    app.add_typer(dataset_app, name="dataset")
