"""Stages brought in from a sibling experiment folder (one `run all`): same key and intact files only, byte-identical
to computing them, recorded as reused; tampered, differently keyed or escaping siblings are not taken."""

from __future__ import annotations

import json
import os
import types
from dataclasses import dataclass
from pathlib import Path

from sensorimotor.experiments.runner import Outcome, RunOptions, run_experiment
from sensorimotor.paths import file_sha256


@dataclass(frozen=True)
class Cfg:
    n: int


def two_stage_experiment(name: str, calls: list[str], n: int = 3, extra: str = "a"):
    """A fake experiment: a shared "record" stage (params {"n": n}, a file in a subfolder) and an own "score"."""

    def run(r, cfg):
        def record(folder):
            calls.append(f"{name}:record")
            (folder / "sub").mkdir()
            (folder / "sub" / "data.bin").write_bytes(bytes(range(cfg.n)) * 1000)
            (folder / "list.txt").write_text(",".join(str(i * i) for i in range(cfg.n)))
            return {"files": ["sub/data.bin", "list.txt"]}

        def score(folder):
            calls.append(f"{name}:score")
            values = [int(v) for v in (r.folder / "record" / "list.txt").read_text().split(",")]
            (folder / "score.txt").write_text(f"{extra}{sum(values)}")
            return {"sum": sum(values)}

        rec = r.stage("record", {"n": cfg.n}, record)
        sc = r.stage("score", {"extra": extra}, score, deps=["record"])
        return Outcome({"record": rec, "sum": sc["sum"]}, f"# {name}\n\nsum {sc['sum']}\n", {"ok": True})

    return types.SimpleNamespace(name=name, config=lambda quick=False, seed=0: Cfg(n), run=run)


def files_of(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): file_sha256(p) for p in sorted(folder.rglob("*")) if p.is_file()}


def run_pair(tmp_path: Path, calls: list[str], *, n_b: int = 3) -> tuple[Path, Path]:
    a, b = tmp_path / "all" / "a", tmp_path / "all" / "b"
    (tmp_path / "all").mkdir()
    run_experiment(two_stage_experiment("a", calls), RunOptions(out=a, quiet=True, reuse_from=(b,)))
    return a, b


def test_an_equal_stage_is_brought_in_byte_identical_and_recorded_as_reused(tmp_path):
    calls: list[str] = []
    a, b = run_pair(tmp_path, calls)
    summary = run_experiment(two_stage_experiment("b", calls, extra="b"), RunOptions(out=b, quiet=True,
                                                                                    reuse_from=(a,)))
    assert calls == ["a:record", "a:score", "b:score"]  # b's record came from a; its own stage still ran
    assert summary["reused"] == ["record"]
    # the same as computing it: a fresh b without a sibling
    fresh = tmp_path / "fresh"
    run_experiment(two_stage_experiment("b", calls, extra="b"), RunOptions(out=fresh, quiet=True))
    assert calls[-2:] == ["b:record", "b:score"]
    assert files_of(b / "record") == files_of(fresh / "record") == files_of(a / "record") and files_of(b / "record")
    for f in ("results.json", "report.md"):
        assert (b / f).read_bytes() == (fresh / f).read_bytes()
    stages = json.loads((b / "stages.json").read_text())
    assert stages["record"]["reused_from"] == "../a" and "reused_from" not in stages["score"]
    fresh_stages = json.loads((fresh / "stages.json").read_text())
    assert {k: v for k, v in stages["record"].items() if k != "reused_from"} == fresh_stages["record"]
    assert stages["score"] == fresh_stages["score"]  # same key downstream: the deps' keys and file hashes agree
    runs = json.loads((b / "run.json").read_text())["runs"][-1]["stages"]
    assert [(s["name"], s["reused"], s["reused_from"]) for s in runs] == [("record", True, "../a"),
                                                                        ("score", False, None)]
    # same file system: hard links, not copies
    assert os.stat(b / "record" / "sub" / "data.bin").st_ino == os.stat(a / "record" / "sub" / "data.bin").st_ino
    # and a resume of b trusts its own (linked) files like any of its stages
    summary = run_experiment(two_stage_experiment("b", calls, extra="b"), RunOptions(out=b, quiet=True, resume=True))
    assert summary["reused"] == ["record", "score"] and calls[-1] == "b:score"


def test_without_hard_links_the_files_are_copied(tmp_path, monkeypatch):
    calls: list[str] = []
    a, b = run_pair(tmp_path, calls)

    def no_link(*args, **kwargs):
        raise OSError(18, "Invalid cross-device link")

    monkeypatch.setattr(os, "link", no_link)
    summary = run_experiment(two_stage_experiment("b", calls), RunOptions(out=b, quiet=True, reuse_from=(a,)))
    # both stages have a's keys here (same parameters, same dependency files): both are brought in
    assert calls == ["a:record", "a:score"] and summary["reused"] == ["record", "score"]
    assert files_of(b / "record") == files_of(a / "record") and files_of(b / "score") == files_of(a / "score")
    assert os.stat(b / "record" / "list.txt").st_ino != os.stat(a / "record" / "list.txt").st_ino


def test_a_tampered_sibling_file_is_not_reused_but_recomputed(tmp_path):
    calls: list[str] = []
    a, b = run_pair(tmp_path, calls)
    (a / "record" / "list.txt").write_text("0,1,999")  # the sibling's file no longer has its listed hash
    run_experiment(two_stage_experiment("b", calls, extra="b"), RunOptions(out=b, quiet=True, reuse_from=(a,)))
    assert calls == ["a:record", "a:score", "b:record", "b:score"]
    assert (b / "record" / "list.txt").read_text() == "0,1,4"
    assert "reused_from" not in json.loads((b / "stages.json").read_text())["record"]


def test_a_sibling_with_another_key_is_ignored(tmp_path):
    calls: list[str] = []
    a, b = run_pair(tmp_path, calls)
    run_experiment(two_stage_experiment("b", calls, n=4, extra="b"), RunOptions(out=b, quiet=True, reuse_from=(a,)))
    assert calls == ["a:record", "a:score", "b:record", "b:score"]
    assert (b / "record" / "list.txt").read_text() == "0,1,4,9"


def test_paths_from_the_sibling_stages_file_are_checked(tmp_path):
    """A sibling stages.json is a file from disk: a listed path that leaves the stage folder, or a file that is a
    link, is not brought in (the stage is computed)."""
    calls: list[str] = []
    a, b = run_pair(tmp_path, calls)
    secret = tmp_path / "secret.txt"
    secret.write_text("0,1,4")
    stages = json.loads((a / "stages.json").read_text())
    stages["record"]["files"] = {"../../../secret.txt": file_sha256(secret)}
    (a / "stages.json").write_text(json.dumps(stages))
    run_experiment(two_stage_experiment("b", calls, extra="b"), RunOptions(out=b, quiet=True, reuse_from=(a,)))
    assert calls[-2:] == ["b:record", "b:score"] and not (b / "record" / "secret.txt").exists()

    # a link planted in the sibling's stage folder, listed with its target's hash
    c = tmp_path / "all" / "c"
    (a / "record" / "list.txt").unlink()
    (a / "record" / "list.txt").symlink_to(secret)
    stages["record"]["files"] = {"list.txt": file_sha256(secret)}
    (a / "stages.json").write_text(json.dumps(stages))
    run_experiment(two_stage_experiment("c", calls, extra="c"), RunOptions(out=c, quiet=True, reuse_from=(a,)))
    assert calls[-2:] == ["c:record", "c:score"] and not (c / "record" / "list.txt").is_symlink()
    assert sorted(files_of(c / "record")) == ["list.txt", "sub/data.bin"]


def test_run_all_looks_in_every_other_experiment_folder(tmp_path, monkeypatch):
    """Order-independent: each experiment of `run all` may take stages from any of the others' folders; and
    action-selection (which records the babbling tool-use shares) runs before tool-use."""
    from sensorimotor.experiments import cli as exp_cli
    from sensorimotor.experiments import runner
    from sensorimotor.experiments.registry import EXPERIMENTS

    seen: dict[str, tuple[Path, ...]] = {}

    def fake_run(exp, options):
        seen[exp.name] = options.reuse_from
        return {"experiment": exp.name, "folder": str(options.out), "verdicts": {}, "wall_s": 0.0, "reused": []}

    monkeypatch.setattr(runner, "run_experiment", fake_run)
    exp_cli.run_command("all", tmp_path / "out", 0, True, False, False, 1, "local", True)
    names = list(EXPERIMENTS)
    assert list(seen) == names and names.index("action-selection") < names.index("tool-use")
    for name, folders in seen.items():
        assert sorted(folders) == sorted(tmp_path / "out" / n for n in names if n != name)
    seen.clear()
    exp_cli.run_command("tool-use", tmp_path / "one", 0, True, False, False, 1, "local", True)
    assert seen == {"tool-use": ()}  # an explicit folder of one experiment has no siblings


class _Stop(Exception):
    pass


def first_stage_keys(name: str, quick: bool, tmp_path: Path) -> dict[str, str]:
    """The keys of the stages experiment `name` runs before its first stage that depends on another (those keys
    are its parameters and the code version alone), computed by the runner's own `Run.key` without running them."""
    from sensorimotor.experiments.registry import EXPERIMENTS
    from sensorimotor.experiments.runner import Run

    exp = EXPERIMENTS[name]
    keys: dict[str, str] = {}

    class KeyRun(Run):
        def stage(self, stage, params, fn, deps=()):
            if list(deps):
                raise _Stop
            keys[stage] = self.key(stage, params)
            return []  # no sessions: what comes next is not run

    run = KeyRun(name, RunOptions(out=tmp_path / name, quick=quick), tmp_path / name, None, None)
    try:
        exp.run(run, exp.config(quick=quick, seed=0))
    except _Stop:
        pass
    return keys


def test_action_selection_and_tool_use_record_the_same_babbling(tmp_path):
    """The stages `run all` shares: equal keys for the babbling of both arms (quick and full), and not for the tool
    arm's, which action-selection does not record."""
    for quick in (True, False):
        a = first_stage_keys("action-selection", quick, tmp_path)
        t = first_stage_keys("tool-use", quick, tmp_path)
        assert set(a) == {"record-left", "record-right"} and set(t) == {"record-left", "record-left-tool",
                                                                         "record-right"}
        assert a["record-left"] == t["record-left"] and a["record-right"] == t["record-right"]
        assert t["record-left-tool"] not in a.values()
