"""Help text reads as help: plain metavars, no eaten brackets, examples on groups, the feature sets listed."""

from __future__ import annotations

import json
import re

import typer
from typer.testing import CliRunner

from sensorimotor.cli import app

runner = CliRunner()


def _all_help_pages():
    def walk(group, prefix):
        for name, cmd in group.commands.items():
            yield [*prefix, name]
            if getattr(cmd, "commands", None):
                yield from walk(cmd, [*prefix, name])

    yield []
    yield from walk(typer.main.get_command(app), [])


def test_no_python_types_or_eaten_brackets_in_any_help():
    for cmd in _all_help_pages():
        text = runner.invoke(app, [*cmd, "--help"], env={"COLUMNS": "200"}).output
        leaked = re.findall(r"<(?:bool|str|int|float|path|list\[[^>]*\])>", text)
        assert not leaked, (cmd, leaked)
        assert "(, [])" not in text and "{" not in text.split("\n", 3)[1], cmd  # usage line: INPUTS..., not {inputs}
    text = runner.invoke(app, ["train", "--help"], env={"COLUMNS": "200"}).output
    assert "TOML job file (top-level keys, [grid] and [[job]] tables)." in text
    assert "Usage: sensorimotor convert [OPTIONS] INPUTS..." in runner.invoke(app, ["convert", "--help"]).output


def test_groups_have_examples():
    for group in ("record", "dataset"):
        text = runner.invoke(app, [group, "--help"]).output
        assert "Examples" in text and f"sensorimotor {group} " in text, group


def test_state_and_motor_list_every_feature_set():
    from sensorimotor.datasets.features import FEATURE_SETS
    from sensorimotor.training.cli import FEATURE_SET_NAMES

    assert FEATURE_SET_NAMES.split(", ") == list(FEATURE_SETS)
    text = " ".join(runner.invoke(app, ["train", "--help"], env={"COLUMNS": "300"}).output.split())
    assert text.count(FEATURE_SET_NAMES) == 2  # --state and --motor


def test_evaluate_json_and_the_inverse_unit(record, tmp_path):
    ds, model = tmp_path / "ds", tmp_path / "m"
    assert runner.invoke(app, ["convert", str(record(seed=0)), str(record(seed=1)), "-o", str(ds), "-q"]).exit_code == 0
    res = runner.invoke(app, ["train", "--dataset", str(ds), "--state", "hand_xyz", "--motor", "arm_joints",
                              "-o", str(model), "-q"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["evaluate", str(model), "--dataset", str(ds), "--json"])
    assert res.exit_code == 0, res.output
    metrics = json.loads(res.stdout)  # nothing but the JSON on stdout
    assert metrics["unit"] == "mm" and metrics["inverse_unit"] == "rad" and metrics["subset"] == "held-out"
    assert set(metrics["forward"]) == {"mean", "median", "p95"} and metrics["n"] > 0
    table = runner.invoke(app, ["evaluate", str(model), "--dataset", str(ds)], env={"COLUMNS": "200"}).output
    (inverse_row,) = [line for line in table.splitlines() if "inverse" in line]
    assert inverse_row.split("│")[-2].strip() == "rad" and "arm_joints" not in inverse_row
    assert f"{metrics['inverse']['median']:.4g}" in inverse_row
