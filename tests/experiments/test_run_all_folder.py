"""`experiment run all -o DIR` makes DIR (one level, as a single experiment's folder is made); a missing parent is
still refused. The experiments themselves are stubbed: only the folder handling is under test."""

from __future__ import annotations

import pytest

from sensorimotor.errors import UsageError
from sensorimotor.experiments import cli as exp_cli
from sensorimotor.experiments import runner


def _stub(exp, options):
    assert options.out.parent.is_dir()
    return {"verdicts": {}, "reused": [], "folder": str(options.out), "wall_s": 0.0}


def test_run_all_makes_its_folder(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "run_experiment", _stub)
    out = tmp_path / "experiments"
    summaries = exp_cli.run_command("all", out, 0, True, False, False, 1, "local", True)
    assert out.is_dir() and len(summaries) >= 7
    assert {s["folder"] for s in summaries} == {str(out / name) for name in {p.rsplit("/", 1)[1] for p in
                                                                              (s["folder"] for s in summaries)}}


def test_run_all_refuses_a_missing_parent(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "run_experiment", _stub)
    with pytest.raises(UsageError, match="does not exist"):
        exp_cli.run_command("all", tmp_path / "no" / "experiments", 0, True, False, False, 1, "local", True)
    assert not (tmp_path / "no").exists()
