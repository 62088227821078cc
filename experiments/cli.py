"""`sensorimotor experiment list|run`: thin commands over `sensorimotor.experiments` (imported inside them)."""

from __future__ import annotations

from pathlib import Path

import typer

from sensorimotor.console import QUIET_HELP, CommandGroup, guarded

DEFAULT_OUT = Path("out/experiments")
#: Largest experiment seed: each experiment offsets its session seeds by up to 10,000 x seed + 10,000, and every
#: session seed must stay a valid one (`sensorimotor.seeds.SEED_MAX`).
MAX_EXPERIMENT_SEED = 10**9

GROUP_HELP = """Reproduce the thesis' experiments end to end: record, convert, train, evaluate, report.

Examples:

  sensorimotor experiment list

  sensorimotor experiment run pointing --quick

  sensorimotor experiment run all -o out/experiments --jobs 2
"""

LIST_HELP = """List the experiments, with the thesis section and the target each is checked against.

Examples:

  sensorimotor experiment list
"""

RUN_HELP = """Run one experiment, or all of them, end to end.

Each run records its sessions, converts, trains, evaluates, and writes report.md, results.json, PNG figures and
replay/replay.rrd into its folder.

-o is the experiment's folder (default out/experiments/NAME); with `all`, the folder that gets one subfolder per
experiment (default out/experiments). --quick runs the reduced version (about a minute each); --resume reuses
the finished stages of a folder of the same experiment, seed and size (by content hash); --force starts over.
A stage another experiment of the same parent folder has finished with the same key (action-selection's and
tool-use's babbling) is brought in from there (its files' sha256 checked), not recomputed.

Examples:

  sensorimotor experiment run action-selection --quick -o out/as-quick

  sensorimotor experiment run strategies --seed 1 --jobs 2

  sensorimotor experiment run all --resume --jobs 2

  sensorimotor experiment run tool-use --engine ray
"""


def list_command() -> list[tuple[str, str, str, str]]:
    """Print the experiments; returns (name, title, thesis, target) rows."""
    from rich.table import Table

    from sensorimotor.console import print_table
    from sensorimotor.experiments.registry import EXPERIMENTS

    rows = [(e.name, e.title, e.thesis, e.target) for e in EXPERIMENTS.values()]
    table = Table(title="experiments")
    for col in ("name", "what", "thesis", "target"):
        table.add_column(col, overflow="fold")
    for row in rows:
        table.add_row(*row)
    print_table(table)  # in a pipe as wide as its rows (rich would wrap every cell at 80 columns)
    return rows


def run_command(name: str, out: Path | None, seed: int, quick: bool, resume: bool, force: bool, jobs: int,
                engine: str, quiet: bool) -> list[dict]:
    """Run the `experiment run` command (importable for tests); returns one summary per experiment."""
    from sensorimotor.console import out_console
    from sensorimotor.engine import ENGINE_NAMES
    from sensorimotor.errors import UsageError
    from sensorimotor.experiments.registry import EXPERIMENTS, get_experiment
    from sensorimotor.experiments.runner import RunOptions, run_experiment

    from sensorimotor.console import check_parent
    from sensorimotor.seeds import check_seed

    # Every argument is checked before a folder is made: a refused run leaves nothing behind.
    chosen = list(EXPERIMENTS.values()) if name == "all" else [get_experiment(name)]
    check_seed(seed, high=MAX_EXPERIMENT_SEED)
    if engine not in ENGINE_NAMES:
        raise UsageError(f"unknown engine {engine!r}: valid engines are {', '.join(ENGINE_NAMES)}")
    if resume and force:
        raise UsageError("give either --resume (continue the folder) or --force (start over), not both")
    if out is not None:
        check_parent(out)  # like every command: no missing parent folder is created
        if name == "all" and not out.is_dir():  # `-o` is then the folder of the experiments' folders: made here,
            out.mkdir()  # one level, as a single experiment's own folder is (a missing parent is still refused)
    summaries = []
    layout = name == "all" or out is None  # <parent>/<experiment>: the other experiments' folders are siblings
    for exp in chosen:
        folder = (out or DEFAULT_OUT) / exp.name if layout else out
        # Stages another experiment of the same parent finished with the same key (action-selection's and
        # tool-use's babbling) are brought in, not recomputed; whichever of the two runs first.
        siblings = tuple((out or DEFAULT_OUT) / e for e in EXPERIMENTS if e != exp.name) if layout else ()
        options = RunOptions(out=folder, seed=seed, quick=quick, resume=resume, force=force, jobs=jobs,
                             engine=engine, quiet=quiet, reuse_from=siblings)
        summary = run_experiment(exp, options)
        summaries.append(summary)
        # The result: printed with --quiet too (it hides progress only).
        verdicts = ", ".join(f"{k}: {'met' if v else 'missed' if v is not None else 'not measured'}"
                             for k, v in summary["verdicts"].items())
        reused = f", reused {len(summary['reused'])} stages" if summary["reused"] else ""
        out_console.print(f"{exp.name}: {verdicts} — {summary['folder']}/report.md "
                          f"({summary['wall_s']:.0f} s{reused})")
    return summaries


def register(app: typer.Typer) -> None:
    """Add the `experiment` command group to `app`."""
    group = typer.Typer(help=GROUP_HELP, no_args_is_help=True, rich_markup_mode="rich", cls=CommandGroup)

    @group.command("list", help=LIST_HELP)
    @guarded
    def list_() -> None:
        list_command()

    @group.command("run", help=RUN_HELP)
    @guarded
    def run(
        name: str = typer.Argument(..., metavar="NAME|all", help="Experiment name (see `experiment list`) or all."),
        out: Path = typer.Option(None, "-o", "--out", help="Experiment folder (with all: the parent folder)."),
        seed: int = typer.Option(0, "--seed", help="Experiment seed; every session and split seed derives from it."),
        quick: bool = typer.Option(False, "--quick", help="The reduced version (about a minute; for tests)."),
        resume: bool = typer.Option(False, "--resume", help="Reuse finished stages of the same experiment and seed."),
        force: bool = typer.Option(False, "--force", help="Start over in an existing experiment folder."),
        jobs: int = typer.Option(1, "--jobs", "-j", help="Parallel workers (0 = one per CPU)."),
        engine: str = typer.Option("local", "--engine", help="local or ray."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help=QUIET_HELP),
    ) -> None:
        run_command(name, out, seed, quick, resume, force, jobs, engine, quiet)

    app.add_typer(group, name="experiment")


__all__ = ["list_command", "register", "run_command"]
