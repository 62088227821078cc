"""`train` and `evaluate` through typer's CliRunner: exit codes, one-line errors, outputs."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from sensorimotor.training.cli import register


class FakeExecutor:
    """Reaches exactly what a perfect robot would: returns the state the caller asked to check against."""

    def __init__(self):
        self.calls = []

    def execute(self, motor, *, motor_set):
        self.calls.append((motor.shape, motor_set))
        return np.zeros((len(motor), 3))


@pytest.fixture
def executor():
    return FakeExecutor()


@pytest.fixture
def app(executor):
    a = typer.Typer()
    def factory(**robot):
        executor.robot = robot  # the arm, tool and state of the pair's training sessions
        return executor

    register(a, executor_factory=factory)
    return a


@pytest.fixture(scope="module")
def runner():
    return CliRunner()


def run(runner, app, *args):
    return runner.invoke(app, [str(a) for a in args])


def test_every_command_has_help_with_examples(runner, app):
    for cmd in ("train", "evaluate"):
        res = run(runner, app, cmd, "--help")
        assert res.exit_code == 0 and "Examples" in res.output and f"sensorimotor {cmd}" in res.output


def test_train_flags_then_evaluate_execute_and_learning_curve(runner, app, executor, small_dataset, tmp_path):
    model = tmp_path / "model"
    res = run(runner, app, "train", "--dataset", small_dataset, "--state", "hand_xyz", "--motor", "arm_targets",
              "--history", 1, "--backend", "knn", "--k", 3, "--where", "arm = 'left'", "--test-fraction", 0.34,
              "-o", model, "--quiet")
    assert res.exit_code == 0, res.output
    meta = json.loads((model / "pair.json").read_text())
    assert meta["spec"]["state"] == "hand_xyz" and meta["hyperparameters"]["forward"]["n_neighbors"] == 3
    res = run(runner, app, "train", "--dataset", small_dataset, "--state", "hand_xyz", "--motor", "arm_targets",
              "-o", model)
    assert res.exit_code == 2 and "exists: pass --force" in res.output
    res = run(runner, app, "evaluate", model, "--dataset", small_dataset, "--execute")
    assert res.exit_code == 2 and "where \"arm = 'left'\" (stored in its pair.json: shown, not run)" in res.output
    assert "--where \"arm = 'left'\"" in res.output
    res = run(runner, app, "evaluate", model, "--dataset", small_dataset, "--where", "arm = 'left'", "--execute")
    assert res.exit_code == 0, res.output
    assert "held-out" in res.output and "simulation" in res.output and "executed" in res.output
    assert executor.calls and executor.calls[0][1] == "arm_targets"
    assert executor.robot == {"arm": "left", "tool": False, "state": "hand_xyz"}
    curve = tmp_path / "curve"
    res = run(runner, app, "evaluate", model, "--dataset", small_dataset, "--where", "arm = 'left'",
              "--learning-curve", "-o", curve, "-q")
    assert res.exit_code == 0, res.output
    rows = (curve / "learning_curve.csv").read_text().splitlines()
    assert rows[0].startswith("n_train,forward_mean") and len(rows) >= 4
    assert (curve / "learning_curve.png").read_bytes()[:4] == b"\x89PNG"


def test_train_job_file_grid_in_parallel(runner, app, small_dataset, tmp_path):
    job = tmp_path / "jobs.toml"
    job.write_text(f'dataset = "{small_dataset}"\nstate = "hand_xyz"\nmotor = "arm_targets"\n'
                   'where = "arm = \'left\'"\ntest_fraction = 0.34\n[grid]\nk = [1, 3]\n'
                   '[[job]]\nname = "mlp"\nbackend = "mlp"\nmax_iter = 30\n')
    out = tmp_path / "models"
    res = run(runner, app, "train", job, "-o", out, "--jobs", 2)
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "metrics.json").read_text())
    assert [s["name"] for s in summary] == ["hand_xyz-arm_targets-h1-knn1", "hand_xyz-arm_targets-h1-knn3", "mlp"]
    assert all((out / s["name"] / "pair.json").is_file() for s in summary)
    assert summary[2]["metrics"]["converged"] is False


@pytest.mark.parametrize("args, code, message", [
    (["--state", "hand", "--motor", "arm_targets"], 2, "unknown state feature set 'hand': valid sets are hand_xyz"),
    (["--state", "hand_xyz", "--motor", "arm_targets", "--backend", "svm"], 2,
     "backend 'svm' is unknown: use one of 'knn', 'mlp'"),
    (["--state", "hand_xyz", "--motor", "arm_targets", "--where", "session = 'x'"], 1, "is empty"),
    (["--state", "hand_xyz", "--motor", "arm_targets", "--where", "seed = 0"], 2,
     'single session (babble-'),
    (["--state", "hand_xyz", "--motor", "arm_targets", "--history", 1000], 2, "history 1000 is not shorter"),
    (["--state", "hand_xyz", "--motor", "arm_targets", "--engine", "spark"], 2, "unknown engine 'spark'"),
    (["--state", "hand_xyz"], 2, "missing --motor"),
])
def test_train_bad_input_one_line_errors(runner, app, small_dataset, tmp_path, args, code, message):
    res = run(runner, app, "train", "--dataset", small_dataset, *args, "-o", tmp_path / "m")
    assert res.exit_code == code, res.output
    assert message in res.output
    assert "Traceback" not in res.output and len(res.output.strip().splitlines()) <= 2


def test_train_job_file_and_flags_together_is_refused(runner, app, tmp_path):
    job = tmp_path / "j.toml"
    job.write_text('dataset = "x"\nstate = "hand_xyz"\nmotor = "arm_targets"\n')
    res = run(runner, app, "train", job, "--k", 5, "-o", tmp_path / "o")
    assert res.exit_code == 2 and "not both" in res.output


def test_evaluate_tampered_artifact_and_missing_executor(runner, small_dataset, tmp_path):
    app = typer.Typer()
    register(app)
    model = tmp_path / "m"
    res = run(runner, app, "train", "--dataset", small_dataset, "--state", "hand_xyz", "--motor", "arm_joints",
              "--history", 0, "--where", "arm = 'left'", "--test-fraction", 0.34, "-o", model, "-q")
    assert res.exit_code == 0, res.output
    res = run(runner, app, "evaluate", model, "--dataset", small_dataset, "--execute")
    assert res.exit_code == 2 and "--execute needs a robot executor" in res.output
    data = bytearray((model / "forward.skops").read_bytes())
    data[len(data) // 2] ^= 0x01
    (model / "forward.skops").write_bytes(bytes(data))
    res = run(runner, app, "evaluate", model, "--dataset", small_dataset)
    assert res.exit_code == 1 and "was modified" in res.output and "Traceback" not in res.output


def test_engine_ray_without_ray_is_a_clear_error(runner, app, tmp_path, monkeypatch):
    # As if the optional extra were not installed, whether or not it is here: `import ray` then fails.
    monkeypatch.setitem(sys.modules, "ray", None)
    job = tmp_path / "j.toml"
    job.write_text('dataset = "x"\nstate = "hand_xyz"\nmotor = "arm_targets"\n')
    res = run(runner, app, "train", job, "--engine", "ray", "-o", tmp_path / "o")
    assert res.exit_code == 2 and "needs the optional dependency ray" in res.output


def test_evaluate_artifact_library_equals_the_cli_and_takes_a_given_executor(runner, app, small_dataset, tmp_path):
    from sensorimotor.training import evaluate_artifact

    model = tmp_path / "m"
    res = run(runner, app, "train", "--dataset", small_dataset, "--state", "hand_xyz", "--motor", "arm_targets",
              "--where", "arm = 'left'", "-o", model, "--quiet")
    assert res.exit_code == 0, res.output
    from sensorimotor.training.cli import evaluate_command

    cli_metrics = evaluate_command(model, small_dataset, None, False, False, None, False, True, None)
    lib = evaluate_artifact(model, small_dataset)
    assert lib == cli_metrics and lib["subset"] == "held-out"
    given = FakeExecutor()
    out = evaluate_artifact(model, small_dataset, where="arm = 'left'", executor=given,
                            executor_factory=lambda **robot: pytest.fail("the given executor comes first"))
    assert given.calls and given.calls[0][1] == "arm_targets" and out["subset"] == "all selected"
    assert out["executed"]["median"] > 0  # the fake reaches the origin: the error is the targets' distance
