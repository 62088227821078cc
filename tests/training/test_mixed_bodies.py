"""`train` warns when a hand-position state is learnt from sessions of several arms or effectors."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.console import LOG_JSON_ENV
from sensorimotor.training.jobs import JobConfig, run_job

runner = CliRunner()
MIXED = ("job 'mixed': the selection mixes arms left, right and effectors hand_left, hand_right for the "
         "hand-position state 'hand_xyz': one pair then learns several bodies, and a session split may train on one "
         "and test on another; select one, e.g. --where \"arm = 'left' AND tool = false\"")


@pytest.fixture(scope="module")
def both_arms(record, tmp_path_factory):
    """A dataset of two left-arm sessions and one right-arm session, each with detections."""
    from sensorimotor.datasets import ConvertConfig, convert

    root = tmp_path_factory.mktemp("mixed") / "ds"
    files = (record(seed=0), record(seed=1), record(arm="right", duration=10.0, seed=0))
    assert not convert(ConvertConfig(files, root)).failed
    return root


def test_a_selection_of_both_arms_warns(both_arms, tmp_path):
    res = run_job(JobConfig(dataset=str(both_arms), state="hand_xyz", motor="arm_joints", name="mixed"),
                  tmp_path / "m")
    assert res.warnings == (MIXED,)
    res = run_job(JobConfig(dataset=str(both_arms), state="hand_xyz", motor="arm_joints", name="left",
                            where="arm = 'left'"), tmp_path / "l")
    assert res.warnings == ()
    # a joint-space state does not depend on which marker is the hand
    res = run_job(JobConfig(dataset=str(both_arms), state="arm_joints", motor="joint_displacement",
                            name="joints"), tmp_path / "j")
    assert res.warnings == ()


def test_train_prints_the_warning_and_still_trains(both_arms, tmp_path, monkeypatch):
    args = ["train", "--dataset", str(both_arms), "--state", "hand_xyz", "--motor", "arm_joints",
            "--name", "mixed", "-q"]
    res = runner.invoke(app, [*args, "-o", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    # --quiet hides progress, never results: the warning comes first, then the result table
    assert res.output.splitlines()[0] == f"warning: {MIXED}"
    assert res.output.count("warning:") == 1
    assert (tmp_path / "a" / "pair.json").is_file()
    monkeypatch.setenv(LOG_JSON_ENV, "0")
    res = runner.invoke(app, ["--log-json", *args, "-o", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    records = [json.loads(line) for line in res.output.splitlines() if line.startswith("{")]
    assert [r for r in records if r["level"] == "warning"] == [{"time": records[0]["time"], "level": "warning",
                                                              "message": MIXED}]
