"""The `sensorimotor` command: one CLI, subcommands registered by each package's `cli` module."""

from __future__ import annotations

import os
import sys
from typing import Any

from sensorimotor import interrupts

interrupts.install()

try:  # A Ctrl-C while the CLI itself loads (before any command routes signals) ends it in one line, exit 130.
    import typer

    from sensorimotor.console import LOG_JSON_ENV, CommandGroup
except KeyboardInterrupt:
    sys.stderr.write("interrupted\n")
    raise SystemExit(130) from None

HELP = """Record, convert, train and replay a robot's sensorimotor experience.

Examples:

  sensorimotor record babble --arm left --duration 2m --seed 0 -o a.mcap

  sensorimotor inspect a.mcap

  sensorimotor convert a.mcap b.mcap -o ds

  sensorimotor train ds --state hand_xyz --motor arm_joints -o pair

  sensorimotor replay a.mcap --pair pair -o a.rrd

The words: a session (.mcap log), a dataset (Parquet folder), a pair (forward/inverse model folder).
"""

app = typer.Typer(
    name="sensorimotor",
    cls=CommandGroup,
    help=HELP,
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        from sensorimotor import __version__

        typer.echo(f"sensorimotor {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
    log_json: bool = typer.Option(False, "--log-json",
                                  help="Progress and errors as JSON lines on stderr (for logs and pipelines)."),
) -> None:
    """Record, convert, train and replay a robot's sensorimotor experience."""
    if log_json:
        os.environ[LOG_JSON_ENV] = "1"


def _sim_executor(**kwargs: Any) -> Any:
    """The recorder's `SimExecutor`, imported (with MuJoCo) only when `evaluate --execute` runs."""
    from sensorimotor.recorder.world.execute import SimExecutor

    return SimExecutor(**kwargs)


def _foreign_inspect(*args: Any) -> None:
    """`inspect BAG --mapping MAP`: the datasets' foreign-log reader, handed to the recorder's `inspect`."""
    from sensorimotor.datasets.ros_cli import foreign_inspect

    foreign_inspect(*args)


def _register() -> None:
    # An explicit list (no registration by import side effect): each package adds its own commands.
    # The cli modules import no heavy library at module level, so `--help` and `--version` answer at once.
    from sensorimotor.datasets import cli as datasets_cli
    from sensorimotor.recorder import cli as recorder_cli
    from sensorimotor.replay import cli as replay_cli
    from sensorimotor.training import cli as training_cli

    recorder_cli.register(app, foreign_inspect=_foreign_inspect)
    datasets_cli.register(app)
    # training never imports MuJoCo: the recorder's executor is handed to it here, for `evaluate --execute`.
    training_cli.register(app, executor_factory=_sim_executor)
    replay_cli.register(app)
    __import__("sensorimotor.experiments.cli", fromlist=["register"]).register(app)


try:
    _register()
except KeyboardInterrupt:
    sys.stderr.write("interrupted\n")
    raise SystemExit(130) from None


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:  # a Ctrl-C while typer builds the command tree, before a command routes signals
        sys.stderr.write("interrupted\n")
        raise SystemExit(130) from None


if __name__ == "__main__":
    main()
