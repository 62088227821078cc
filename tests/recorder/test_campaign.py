"""`record campaign`: the plan from TOML, bad input in one line, parallel recording, SIGKILL and resume, the dataset
built as sessions land against converting the files afterwards."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sensorimotor.campaign import CONFIRM_ABOVE, plan, session_name
from sensorimotor.cli import app
from sensorimotor.errors import ConfigError

runner = CliRunner()
SCRIPT = str(Path(sys.executable).parent / "sensorimotor")
# Six sessions of 1.5 s each: three strategies x two seeds.
SIX = '[grid]\nstrategy = ["pr", "rw", "irw"]\nseed = [1, 2]\nduration = ["1.5s"]\n'


def one_line_error(result) -> str:
    lines = [ln for ln in result.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, result.output
    assert "Traceback" not in result.output
    return lines[0]


def test_grid_is_every_combination_and_sessions_follow(tmp_path):
    doc = {"grid": {"strategy": ["pr", "rw"], "seed": [1, 2, 3], "duration": "10m"},
           "session": [{"kind": "teach", "duration": 5, "seed": 7}]}
    specs = plan(doc, tmp_path)
    assert len(specs) == 7
    combos = [(s.kind, s.options["strategy"], s.options["seed"]) for s in specs[:6]]
    assert combos == [("babble", st, sd) for st in ("pr", "rw") for sd in (1, 2, 3)]
    assert all(s.options["duration"] == 600.0 for s in specs[:6])
    assert specs[6].kind == "teach" and specs[6].options == {"duration": 5.0, "seed": 7}
    # the name is the options' hash: the same options, written otherwise, give the same name
    assert specs[0].name == session_name("babble", {"strategy": "pr", "seed": 1, "duration": 600.0})
    assert specs[0].name == plan({"session": [{"duration": "600s", "seed": 1, "strategy": "pr"}]}, tmp_path)[0].name
    assert len({s.name for s in specs}) == 7 and all(s.file == f"sessions/{s.name}.mcap" for s in specs)


def test_robot_file_is_relative_to_the_campaign_file(tmp_path):
    (spec,) = plan({"session": [{"robot_file": "arm.urdf"}]}, tmp_path)
    assert spec.options["robot_file"] == str(tmp_path / "arm.urdf")


@pytest.mark.parametrize(("doc", "needle"), [
    ({"grid": {"stratgy": ["rw"]}}, "[grid]: unknown key 'stratgy': valid keys are kind, arm, strategy"),
    ({"gird": {}}, "unknown key 'gird': valid keys are grid, session"),
    ({"grid": {}}, "[grid] is empty"),
    ({}, "the campaign has no session"),
    ({"grid": {"seed": []}}, "seed = [] gives no session"),
    ({"grid": {"duration": [0]}}, "invalid duration 0: it must be greater than 0"),
    ({"grid": {"duration": ["0s"]}}, "invalid duration '0s': it must be greater than 0"),
    ({"grid": {"seed": ["one"]}}, "invalid seed 'one': it must be a int"),
    ({"grid": {"kind": ["dance"]}}, "unknown kind 'dance': valid kinds are babble, teach"),
    ({"grid": {"kind": ["demo"], "strategy": ["rw"]}}, "demo sessions have no option 'strategy'"),
    ({"session": [{"seed": 1}, {"seed": 1}]}, "appears twice"),
])
def test_bad_campaigns_are_one_line_naming_the_key(tmp_path, doc, needle):
    with pytest.raises(ConfigError) as err:
        plan(doc, tmp_path)
    assert needle in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(("text", "args", "needle"), [
    ("[grid\nseed = 1", [], "is not valid TOML"),
    ("[grid]\nsed = [1]", [], "unknown key 'sed': valid keys are kind, arm, strategy, duration, seed"),
    ("[grid]", [], "[grid] is empty"),
    ("", [], "the campaign has no session"),
    ('[grid]\nduration = ["0"]', [], "invalid duration '0'"),
    (SIX, ["--jobs", "-1"], "invalid --jobs -1"),
    ('[grid]\nstrategy = ["zz"]', [], "unknown strategy 'zz': choose one of pr, rw, irw, goal"),
    ('[grid]\nseed = [-1]', [], "invalid seed -1"),
    ('[grid]\nduration = [1e9]', [], "at most 24h"),
    (SIX, ["--engine", "spark"], "unknown engine 'spark': valid engines are local, ray"),
    (f"[grid]\nseed = {list(range(CONFIRM_ABOVE + 1))}", [], f"has {CONFIRM_ABOVE + 1} sessions, more than "
     f"{CONFIRM_ABOVE}: pass --yes"),
])
def test_cli_bad_input_is_one_line(tmp_path, text, args, needle):
    (tmp_path / "c.toml").write_text(text)
    result = runner.invoke(app, ["record", "campaign", str(tmp_path / "c.toml"), "-o", str(tmp_path / "out"), *args])
    assert result.exit_code == 2, result.output
    assert needle in one_line_error(result)
    assert not (tmp_path / "out").exists()


def test_jobs_0_with_ray_and_no_cluster_is_one_line(tmp_path, monkeypatch):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    (tmp_path / "c.toml").write_text(SIX)
    result = runner.invoke(app, ["record", "campaign", str(tmp_path / "c.toml"), "-o", str(tmp_path / "out"),
                                 "--engine", "ray", "--jobs", "0"])
    assert result.exit_code == 2, result.output
    line = one_line_error(result)
    try:
        import ray  # noqa: F401
    except ModuleNotFoundError:
        assert "needs the optional dependency ray" in line
    else:
        assert "--jobs 0 with --engine ray needs a cluster: set RAY_ADDRESS" in line
    assert not (tmp_path / "out").exists()


def test_a_folder_of_another_kind_is_refused(tmp_path):
    (tmp_path / "c.toml").write_text(SIX)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "thesis.tex").write_text("keep")
    result = runner.invoke(app, ["record", "campaign", str(tmp_path / "c.toml"), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2 and "is not a campaign folder" in one_line_error(result)
    assert os.listdir(tmp_path / "out") == ["thesis.tex"]


def _manifest(root: Path) -> dict:
    return {e["name"]: e for e in json.loads((root / "campaign.json").read_text())["sessions"]}


def _children(pid: int) -> list[int]:
    """Processes whose parent is `pid` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_campaign_killed_and_resumed_lands_in_one_dataset(tmp_path):
    """Six sessions with --jobs 2: SIGKILL of the parent mid-campaign, resume without redoing finished sessions;
    the dataset built as sessions land (--convert-into; first run: its hidden old spelling --dataset) equals
    converting the files afterwards."""
    toml = tmp_path / "six.toml"
    toml.write_text(SIX)
    out, ds = tmp_path / "camp", tmp_path / "ds"
    env = os.environ | {"SOURCE_DATE_EPOCH": "1700000000"}
    proc = subprocess.Popen([SCRIPT, "record", "campaign", str(toml), "-o", str(out), "--jobs", "2",
                             "--dataset", str(ds), "--quiet"], env=env, start_new_session=True,  # the old spelling
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "campaign.json").exists() and \
                sum(e["status"] == "recorded" for e in _manifest(out).values()) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the campaign ended before it could be killed"
    workers = _children(proc.pid)
    assert workers, "no worker processes found"
    os.kill(proc.pid, signal.SIGKILL)  # the parent only: its workers must not outlive it (PR_SET_PDEATHSIG)
    proc.wait()
    deadline = time.monotonic() + 2  # PR_SET_PDEATHSIG: at once; an orphan would finish its session first
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers), "a worker outlived the killed campaign"
    before = _manifest(out)
    finished = {n: (out / e["file"]).stat().st_mtime_ns for n, e in before.items() if e["status"] == "recorded"}
    assert 2 <= len(finished) < 6
    res = subprocess.run([SCRIPT, "record", "campaign", str(toml), "-o", str(out), "--jobs", "2",
                          "--convert-into", str(ds)], env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    after = _manifest(out)
    assert len(after) == 6 and all(e["status"] in ("recorded", "skipped") for e in after.values())
    for name, mtime in finished.items():
        assert after[name]["status"] == "skipped" and (out / after[name]["file"]).stat().st_mtime_ns == mtime
    assert not list((out / "sessions").glob(".*tmp-*"))
    assert sorted(p.name for p in (out / "sessions").iterdir()) == sorted(f"{n}.mcap" for n in after)
    assert "6 skipped" not in res.stdout and "sessions" in res.stdout and "total" in res.stdout
    from sensorimotor.recorder.log.log_reader import file_sha256

    for e in after.values():
        assert file_sha256(out / e["file"]) == e["sha256"] and e["dataset"] in ("added", "skipped")
    # the same files converted afterwards give the same dataset
    ds2 = tmp_path / "ds2"
    conv = subprocess.run([SCRIPT, "convert", str(out / "sessions"), "-o", str(ds2), "--quiet"], capture_output=True,
                          text=True, timeout=300)
    assert conv.returncode == 0, conv.stderr
    import pyarrow.parquet as pq

    a = pq.read_table(ds / "sessions.parquet").sort_by("session")
    b = pq.read_table(ds2 / "sessions.parquet").sort_by("session")
    assert a.num_rows == 6
    assert a.equals(b)
    for table in ("frames", "markers"):
        files_a = sorted(p.relative_to(ds) for p in (ds / table).rglob("*.parquet"))
        assert files_a == sorted(p.relative_to(ds2) for p in (ds2 / table).rglob("*.parquet")) and files_a
        for rel in files_a:
            # as JSON text: NaN (an undetected marker's position) equals NaN there
            assert json.dumps(pq.read_table(ds / rel).to_pylist()) == json.dumps(pq.read_table(ds2 / rel).to_pylist())
    # idempotent: a third run records nothing and changes nothing
    mtimes = {p.name: p.stat().st_mtime_ns for p in (out / "sessions").iterdir()}
    res = subprocess.run([SCRIPT, "record", "campaign", str(toml), "-o", str(out), "--convert-into", str(ds)],
                         env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and "0 recorded, 6 skipped, 0 failed" in res.stdout, res.stdout + res.stderr
    assert {p.name: p.stat().st_mtime_ns for p in (out / "sessions").iterdir()} == mtimes
    assert pq.read_table(ds / "sessions.parquet").num_rows == 6


class _DyingPool:
    """An engine whose pool breaks after the first session, as when the OS kills a local worker."""

    jobs = 2

    def map(self, fn, items):
        from concurrent.futures.process import BrokenProcessPool

        items = list(items)
        yield fn(items[0])
        raise BrokenProcessPool("A process in the process pool was terminated abruptly")


def test_a_killed_local_worker_fails_the_rest_and_the_next_run_redoes_them(tmp_path):
    from sensorimotor.campaign_run import run
    from sensorimotor.engine import LocalEngine

    specs = plan({"grid": {"seed": [1, 2, 3], "duration": [0.5]}}, tmp_path)
    report = run(specs, tmp_path / "c", engine=_DyingPool())
    assert [o.status for o in report.outcomes] == ["recorded", "failed", "failed"]
    assert "a worker process died" in report.outcomes[1].error
    m = _manifest(tmp_path / "c")
    assert [m[s.name]["status"] for s in specs] == ["recorded", "failed", "failed"]
    again = run(specs, tmp_path / "c", engine=LocalEngine(1))
    assert [o.status for o in again.outcomes] == ["skipped", "recorded", "recorded"]
