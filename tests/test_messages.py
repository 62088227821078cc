"""The messages of issue 16 item 10, each exactly: one line naming the thing, the value and what to do."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def data(record, tmp_path_factory):
    """(mcap, dataset, pair): one 4 s session, its dataset and a pair trained on it."""
    root = tmp_path_factory.mktemp("messages")
    mcap = record(seed=0)
    assert run("convert", mcap, record(seed=1), "-o", root / "ds", "-q").exit_code == 0
    res = run("train", root / "ds", "--state", "hand_xyz", "--motor", "arm_joints", "-o", root / "pair", "-q")
    assert res.exit_code == 0, res.output
    return mcap, root / "ds", root / "pair"


def test_evaluate_of_a_session_log_says_what_it_is(data, one_line):
    mcap, ds, _ = data
    one_line(run("evaluate", mcap, ds), 2,
             f"{str(mcap)!r} is a session log (MCAP), not a pair folder: convert it to a dataset "
             "(`sensorimotor convert`) and train a pair on that (`sensorimotor train`)")


def test_merge_into_its_own_input_is_refused_before_any_force_hint(data, one_line):
    _, ds, _ = data
    line = one_line(run("dataset", "merge", ds, ds, "-o", ds), 2, f"cannot write {str(ds)!r}: it is the input")
    assert "--force" not in line


@pytest.mark.parametrize("command", ["train", "evaluate"])
def test_a_where_that_does_not_parse_is_refused_first_with_the_users_text(data, one_line, tmp_path, command):
    _, ds, pair = data
    args = (["train", ds, "--state", "hand_xyz", "--motor", "arm_joints", "-o", tmp_path / "p"] if command == "train"
            else ["evaluate", pair, ds])
    res = run(*args, "--where", "nonsense(((")
    line = one_line(res, 2, "invalid where 'nonsense(((': syntax error")
    assert "ORDER" not in line and "done" not in res.stderr and "training" not in res.stderr
    assert not (tmp_path / "p").exists()


def test_jobs_minus_one_says_the_whole_rule(data, one_line, tmp_path):
    mcap, _, _ = data
    res = run("convert", mcap, "-o", tmp_path / "ds", "--jobs", "-1")
    one_line(res, 2, "invalid --jobs -1: use a positive number of workers, or 0 for one per CPU")
    assert "convert:" not in res.stderr  # no progress line for a refused command


def test_one_session_is_singular(data):
    _, ds, _ = data
    out = run("dataset", "info", ds).output
    assert "2 sessions" in out
    from sensorimotor.console import plural

    assert (plural(1, "session"), plural(2, "session"), plural(0, "frame")) == ("1 session", "2 sessions",
                                                                                 "0 frames")


@pytest.mark.parametrize(("args", "expected"), [
    (["record", "babble", "--bogus"], "sensorimotor record babble: no such option: --bogus (see "),
    (["record", "babble", "--sed", "1"], "no such option: --sed (did you mean --seed?)"),
    (["replay", "x.mcap", "--bogus"], "sensorimotor replay: no such option: --bogus (see "),
])
def test_an_unknown_option_suggests_only_a_close_visible_one(args, expected, one_line):
    line = one_line(run(*args), 2, expected)
    assert "Possible options" not in line and "--out" not in line and "--models" not in line


def test_experiment_list_in_a_pipe_keeps_each_row_on_one_line():
    res = subprocess.run([str(Path(sys.executable).parent / "sensorimotor"), "experiment", "list"],
                         capture_output=True, text=True, timeout=60)
    from sensorimotor.experiments.registry import EXPERIMENTS

    rows = [ln for ln in res.stdout.splitlines() if ln.startswith("│")]
    assert len(rows) == len(EXPERIMENTS)  # one line per experiment: nothing wrapped at 80 columns
    for exp, row in zip(EXPERIMENTS.values(), rows):
        assert exp.name in row and exp.title in row
