"""Every command of the one CLI has help text with examples, and `--version` works."""

from __future__ import annotations

import typer
from typer.testing import CliRunner

from sensorimotor import __version__
from sensorimotor.cli import app


def _commands(group, prefix: tuple[str, ...] = ()):
    for name, cmd in group.commands.items():
        if getattr(cmd, "commands", None):  # a group (typer ships its own click)
            yield from _commands(cmd, prefix + (name,))
        else:
            yield prefix + (name,)


def test_every_command_has_help_with_examples():
    runner = CliRunner()
    root = typer.main.get_command(app)
    commands = list(_commands(root))
    assert {("record", "babble"), ("inspect",), ("convert",), ("dataset", "info"), ("dataset", "validate"),
            ("dataset", "export-lerobot"), ("dataset", "remove"), ("dataset", "merge"), ("train",), ("evaluate",),
            ("replay",)} <= set(commands)
    for cmd in commands:
        result = runner.invoke(app, [*cmd, "--help"])
        assert result.exit_code == 0, cmd
        assert "Examples" in result.output and "sensorimotor " + cmd[0] in result.output, cmd


def test_version():
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == f"sensorimotor {__version__}"
