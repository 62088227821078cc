"""Arguments are checked before any heavy work (issue 16 item 7): what the recorder accepts the reader reads,
one duration bound for every spelling, usage errors of `train` and `replay` before scikit-learn/skops/Rerun are
imported, and `experiment run` leaves no folder behind for a refused argument."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.console import MAX_DURATION_S, parse_duration
from sensorimotor.errors import UsageError
from sensorimotor.seeds import SEED_MAX, check_seed

runner = CliRunner()


def one_line(result) -> str:
    lines = [ln for ln in result.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]


def test_the_seed_bound_is_the_int64_column_of_the_dataset():
    import numpy as np

    assert SEED_MAX == np.iinfo(np.int64).max  # the dataset's `seed` column (an oracle independent of ours)
    assert check_seed(SEED_MAX) == SEED_MAX and check_seed(0) == 0
    for bad in (-1, SEED_MAX + 1, True, 1.0):
        with pytest.raises(UsageError, match="invalid seed"):
            check_seed(bad)


@pytest.mark.parametrize("command", [["babble"], ["teach"], ["trajectory"], ["demo"], ["explore"]])
@pytest.mark.parametrize("seed", ["18446744073709551615", str(2**63), "-1"])
def test_every_recorder_refuses_a_seed_the_reader_would_refuse(tmp_path, command, seed):
    out = tmp_path / "x.mcap"
    res = runner.invoke(app, ["record", *command, "--seed", seed, "-o", str(out)])
    assert res.exit_code == 2
    assert one_line(res) == f"error: invalid seed {seed}: use an integer from 0 to {SEED_MAX}"
    assert not out.exists()


@pytest.mark.parametrize("text", ["1e9", "100000000h", "86401", "1441m", "1e999"])
def test_one_duration_bound_for_every_spelling(tmp_path, text):
    res = runner.invoke(app, ["record", "babble", "--duration", text, "-o", str(tmp_path / "x.mcap")])
    assert res.exit_code == 2
    assert one_line(res) == f"error: invalid duration {text!r}: at most 24h (86400 s)"


def test_the_bound_is_24_hours_in_each_unit_and_stated_in_help():
    assert [parse_duration(t) for t in ("86400", "1440m", "24h", "8.64e4", "1e3")] == [MAX_DURATION_S] * 4 + [1e3]
    for command in ("babble", "teach", "explore"):
        text = " ".join(runner.invoke(app, ["record", command, "--help"], env={"COLUMNS": "300"}).output.split())
        assert "at most 24h" in text and "DURATION" in text


_NOT_IMPORTED = """
import sys
from sensorimotor.cli import app
try:
    app(sys.argv[1:])
except SystemExit as e:
    code = e.code
# The libraries of seconds (PyArrow, some 0.3 s, may come with the feature-set registry that names the choices).
heavy = sorted(m for m in ("sklearn", "skops", "rerun", "mujoco", "scipy", "matplotlib") if m in sys.modules)
print(code, ",".join(heavy), file=sys.__stdout__)
"""


@pytest.mark.parametrize("args", [
    ["train", "--dataset", "nonexist", "--state", "hand_xyz", "--motor", "arm_joints", "-o", "{tmp}/p"],
    ["train", "nonexist", "--state", "bogus", "--motor", "arm_joints", "-o", "{tmp}/p"],
    ["train", "--dataset", "nonexist", "--state", "hand_xyz", "--motor", "arm_joints", "--backend", "zz",
     "-o", "{tmp}/p"],
    ["train", "jobs.toml", "-o", "{tmp}/p"],
    ["replay", "nonexist.mcap", "-o", "{tmp}/x.rrd"],
    ["replay", "{tmp}", "--pair", "nopair", "-o", "{tmp}/x.rrd"],
    ["replay", "{tmp}", "--port", "0", "--serve"],
    ["evaluate", "nopair", "nonexist"],
])
def test_usage_errors_answer_before_the_heavy_imports(tmp_path, args):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
    run = subprocess.run([sys.executable, "-c", _NOT_IMPORTED, *argv], capture_output=True, text=True,
                         cwd=tmp_path, timeout=120)
    code, heavy = run.stdout.split("\n")[0].split(" ", 1) if " " in run.stdout else (run.stdout.strip(), "")
    assert code in ("1", "2"), run.stdout + run.stderr
    assert "error:" in run.stderr and "Traceback" not in run.stderr
    assert heavy.strip() == "", f"{args[0]} imported {heavy.strip()} before refusing: {run.stderr}"


def test_experiment_run_refuses_a_bad_seed_before_making_the_folder(tmp_path):
    out = tmp_path / "ex"
    res = runner.invoke(app, ["experiment", "run", "pointing", "--quick", "--seed", "-1", "-o", str(out)])
    assert res.exit_code == 2
    assert one_line(res) == "error: invalid seed -1: use an integer from 0 to 1000000000"
    assert not out.exists()


@pytest.mark.parametrize("args", [["--jobs", "-1"], ["--engine", "nope"], ["--resume", "--force"]])
def test_experiment_run_leaves_no_folder_behind_on_an_early_error(tmp_path, args):
    out = tmp_path / "ex"
    res = runner.invoke(app, ["experiment", "run", "pointing", "--quick", *args, "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert not out.exists()


def test_experiment_run_creates_no_missing_parent(tmp_path):
    out = tmp_path / "nodir" / "sub" / "x"
    res = runner.invoke(app, ["experiment", "run", "pointing", "--quick", "-o", str(out)])
    assert res.exit_code == 2
    assert one_line(res) == f"error: cannot write {str(out)!r}: folder {str(out.parent)!r} does not exist"
    assert not (tmp_path / "nodir").exists()


def test_an_experiment_failing_in_its_first_stage_leaves_no_folder(tmp_path, monkeypatch):
    from sensorimotor.experiments import runner as runner_mod
    from sensorimotor.experiments.registry import get_experiment

    exp = get_experiment("pointing")

    class Failing:
        name, config = exp.name, staticmethod(exp.config)

        @staticmethod
        def run(run, config):
            raise UsageError("refused in the first stage")

    out = tmp_path / "ex"
    with pytest.raises(UsageError):
        runner_mod.run_experiment(Failing, runner_mod.RunOptions(out=out, seed=0, quick=True, resume=False,
                                                                 force=False, jobs=1, engine="local", quiet=True))
    assert not out.exists()
