"""One vocabulary across commands (issue 16 item 11), checked on every command's parameters and help.

The conventions (docs/cli.md states them for users):
- a dataset is the positional argument DATASET (never an option: `--dataset` is only a hidden old spelling);
- a trained forward/inverse pair folder is PAIR: positional where it is what the command works on (`evaluate`),
  `--pair/-p PAIR` where it is added to something else (`replay`); `--models` is only a hidden old spelling;
- every duration is `--duration DURATION`, bounded the same everywhere (at most 24h), and says so;
- `--quiet/-q` hides progress, never results or errors, and its help says that;
- every output is `-o/--out PATH`;
- help text wraps cleanly at 80 columns: prose paragraphs reflow, example lines fit.
"""

from __future__ import annotations

import pytest
import typer
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.console import DURATION_HELP, plain_parameters

runner = CliRunner()
ROOT = typer.main.get_command(app)


def _commands():
    def walk(group, prefix):
        for name, cmd in group.commands.items():
            if getattr(cmd, "commands", None):
                yield from walk(cmd, [*prefix, name])
            else:
                yield [*prefix, name], cmd

    yield from walk(ROOT, [])


COMMANDS = list(_commands())
IDS = [" ".join(path) for path, _ in COMMANDS]


def _params(cmd):
    import click

    plain_parameters(cmd, click.Context(cmd))  # what the CLI does before showing help
    return cmd.params


@pytest.mark.parametrize(("path", "cmd"), COMMANDS, ids=IDS)
def test_each_thing_has_one_spelling(path, cmd):
    for p in _params(cmd):
        opts = set(p.opts) | set(getattr(p, "secondary_opts", []))
        hidden = getattr(p, "hidden", False)
        if "--dataset" in opts or "--models" in opts or "-m" in opts:
            assert hidden, f"{path}: {sorted(opts)} is an old spelling: hidden"
        if p.param_type_name == "argument" and "dataset" in (p.name or ""):
            assert p.metavar == "DATASET", (path, p.name, p.metavar)
        if "--pair" in opts or p.name == "pair":
            assert p.metavar == "PAIR", (path, p.name, p.metavar)
        if "--duration" in opts:
            assert p.metavar == "DURATION" and p.help == DURATION_HELP, path
        if "--quiet" in opts:
            assert "-q" in opts and p.help.startswith("No progress") and "still print" in p.help, (path, p.help)
        if "--out" in opts:
            assert "-o" in opts and p.metavar == "PATH", (path, p.metavar)


def test_the_dataset_and_the_pair_are_the_same_word_in_every_command():
    usage = {" ".join(path): runner.invoke(app, [*path, "--help"], env={"COLUMNS": "200"}).output.split("\n")[1]
             for path, _ in COMMANDS}
    for name in ("dataset info", "dataset validate", "dataset export-lerobot", "dataset remove"):
        assert " DATASET" in usage[name], (name, usage[name])
    assert "DATASET|JOB.toml" in usage["train"]
    assert "PAIR [DATASET]" in usage["evaluate"]
    text = runner.invoke(app, ["replay", "--help"], env={"COLUMNS": "200"}).output
    assert "--pair" in text and "PAIR" in text and "--models" not in text


def test_old_spellings_still_work_for_one_release(tmp_path):
    # Parsed and routed like the new ones: the refusal names the pair and the dataset it was given.
    res = runner.invoke(app, ["replay", str(tmp_path), "--models", str(tmp_path / "nopair"), "-o",
                              str(tmp_path / "x.rrd")])
    assert res.exit_code == 2 and "nopair" in res.output
    res = runner.invoke(app, ["evaluate", str(tmp_path), "--dataset", str(tmp_path / "nods")])
    assert res.exit_code == 2 and "pair" in res.output


GROUPS = [([name], cmd) for name, cmd in ROOT.commands.items() if getattr(cmd, "commands", None)]


@pytest.mark.parametrize(("path", "cmd"), [([], ROOT), *GROUPS, *COMMANDS],
                         ids=["sensorimotor", *(p[0] for p, _ in GROUPS), *IDS])
def test_help_wraps_cleanly_at_80_columns(path, cmd):
    text = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "80"}).output
    assert max(len(ln) for ln in text.split("\n")) <= 80, path
    prose = [ln[1:].rstrip() for ln in text.split("╭")[0].split("\n")[3:]]  # between usage and option boxes
    for line, nxt in zip(prose, prose[1:]):
        if not line or not nxt or nxt.startswith(("- ", "* ")):
            continue
        if line.lstrip().startswith("sensorimotor "):  # an example (groups show them unindented)
            assert nxt.lstrip().startswith(("sensorimotor ", "#")) or nxt.startswith("  "), \
                (path, f"example wrapped at 80 columns: {line!r} / {nxt!r}")
            continue
        if line.startswith("  "):  # an example line: the next line must not be its wrapped tail
            assert nxt.startswith("  "), (path, f"example wrapped at 80 columns: {line!r} / {nxt!r}")
            continue
        # Two prose lines of one paragraph: the first must be full (the next word did not fit), else the
        # docstring's own line break shows (a ragged edge).
        assert len(line) + 1 + len(nxt.split()[0]) > 78, (path, f"ragged break: {line!r} / {nxt!r}")
