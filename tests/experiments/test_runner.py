"""The runner with a tiny fake experiment: stage caching by content hash, --resume, folder identity, CLI errors."""

from __future__ import annotations

import json
import types
from dataclasses import dataclass

import pytest

from sensorimotor.errors import OutputExistsError, UsageError
from sensorimotor.experiments.runner import Outcome, RunOptions, run_experiment


@dataclass(frozen=True)
class FakeConfig:
    n: int = 3


def fake_experiment(calls: list[str], n_override: int | None = None):
    def config(quick=False, seed=0):
        return FakeConfig(n=n_override or (2 if quick else 3))

    def run(r, cfg):
        def make(folder):
            calls.append("make")
            (folder / "data.txt").write_text(",".join(str(r.seed * 100 + i) for i in range(cfg.n)))
            return {"n": cfg.n}

        def total(folder):
            calls.append("total")
            values = [int(v) for v in (r.folder / "make" / "data.txt").read_text().split(",")]
            return {"sum": sum(values)}

        made = r.stage("make", {"n": cfg.n}, make)
        summed = r.stage("total", {}, total, deps=["make"])
        return Outcome({"made": made, "sum": summed["sum"]}, f"# fake\n\nsum {summed['sum']}\n", {"ok": True})

    return types.SimpleNamespace(name="fake", config=config, run=run)


def test_stages_run_once_and_resume_reuses_them(tmp_path):
    calls: list[str] = []
    out = tmp_path / "fake"
    summary = run_experiment(fake_experiment(calls), RunOptions(out=out, seed=1, quiet=True))
    assert calls == ["make", "total"] and summary["reused"] == []
    assert json.loads((out / "results.json").read_text())["sum"] == 100 + 101 + 102
    summary = run_experiment(fake_experiment(calls), RunOptions(out=out, seed=1, resume=True, quiet=True))
    assert calls == ["make", "total"] and summary["reused"] == ["make", "total"]


def test_a_changed_file_reruns_its_stage_and_what_depends_on_its_content(tmp_path):
    calls: list[str] = []
    out = tmp_path / "fake"
    run_experiment(fake_experiment(calls), RunOptions(out=out, quiet=True))
    (out / "make" / "data.txt").write_text("5")  # tampered: the stage is redone, its output differs from "5"
    calls.clear()
    run_experiment(fake_experiment(calls), RunOptions(out=out, resume=True, quiet=True))
    assert calls == ["make"]  # redone, and identical to before: "total" still matches its input's content
    (out / "total" / "extra").write_text("x")  # an extra file is a change too
    calls.clear()
    run_experiment(fake_experiment(calls), RunOptions(out=out, resume=True, quiet=True))
    assert calls == ["total"]


def test_changed_parameters_rerun_the_stage_and_everything_after(tmp_path):
    calls: list[str] = []
    out = tmp_path / "fake"
    run_experiment(fake_experiment(calls), RunOptions(out=out, quiet=True))
    calls.clear()
    summary = run_experiment(fake_experiment(calls, n_override=5), RunOptions(out=out, resume=True, quiet=True))
    assert calls == ["make", "total"] and summary["reused"] == []
    assert json.loads((out / "results.json").read_text())["sum"] == sum(range(5))


def test_folder_identity_is_checked(tmp_path):
    calls: list[str] = []
    out = tmp_path / "fake"
    run_experiment(fake_experiment(calls), RunOptions(out=out, seed=2, quiet=True))
    with pytest.raises(UsageError, match=r"^cannot resume .*: it holds experiment 'fake' with seed 2 \(full\), not "
                                         r"experiment 'fake' with seed 3 \(full\)$"):
        run_experiment(fake_experiment(calls), RunOptions(out=out, seed=3, resume=True, quiet=True))
    with pytest.raises(UsageError, match=r"with seed 2 \(full\), not experiment 'fake' with seed 2 \(quick\)$"):
        run_experiment(fake_experiment(calls), RunOptions(out=out, seed=2, quick=True, resume=True, quiet=True))
    with pytest.raises(OutputExistsError, match="pass --resume to continue it or --force to start over"):
        run_experiment(fake_experiment(calls), RunOptions(out=out, seed=2, quiet=True))
    calls.clear()
    run_experiment(fake_experiment(calls), RunOptions(out=out, seed=2, force=True, quiet=True))
    assert calls == ["make", "total"]
    other = tmp_path / "other"
    other.mkdir()
    (other / "mine.txt").write_text("keep")
    with pytest.raises(UsageError, match="exists and is not an experiment folder"):
        run_experiment(fake_experiment(calls), RunOptions(out=other, force=True, quiet=True))
    assert (other / "mine.txt").read_text() == "keep"


def test_list_and_unknown_name(cli):
    res = cli("list")
    assert res.exit_code == 0
    for name in ("strategies", "pointing", "action-selection", "tool-use"):
        assert name in res.output
    res = cli("run", "nope")
    assert res.exit_code == 2
    assert res.output.strip() == ("error: unknown experiment 'nope': valid experiments are strategies, pointing, "
                                  "action-selection, tool-use, self-other, recognition-self, recognition-demo, all")


def test_bad_engine_and_resume_with_force(cli, tmp_path):
    res = cli("run", "pointing", "--engine", "spark", "-o", tmp_path / "x")
    assert res.exit_code == 2 and res.output.strip() == "error: unknown engine 'spark': valid engines are local, ray"
    res = cli("run", "pointing", "--resume", "--force", "-o", tmp_path / "x")
    assert res.exit_code == 2 and "not both" in res.output
    assert not (tmp_path / "x").exists()
