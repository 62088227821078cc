"""The low-severity cases of issue 16 item 6 (DESIGN §11, docs/security.md): each built from crafted files in
the test, checking the one-line message and that nothing outside the paths the command was given changed."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parent / "datasets"))  # the logfactory helper

import logfactory  # noqa: E402
from logfactory import write_log  # noqa: E402

from sensorimotor.cli import app  # noqa: E402
from sensorimotor.datasets import ConvertConfig, convert  # noqa: E402
from sensorimotor.errors import UsageError  # noqa: E402

runner = CliRunner()


def cli(*args: object):
    return runner.invoke(app, [str(a) for a in args])


# -- inspect --json escapes what plain output escapes ----------------------------------------------------
def test_inspect_json_escapes_c1_controls_and_bidi_overrides(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    hostile = "\x9b31m\u202eevil\u2066"
    write_log(path, n=4, extra_metadata={"params": json.dumps({"note": hostile}),
                                         "vision": json.dumps({"mode": "geometric", "x": hostile})})
    res = cli("inspect", path, "--json")
    assert res.exit_code == 0, res.output
    assert not any(c in res.output for c in "\x9b\u202e\u2066"), repr(res.output)
    doc = json.loads(res.output)  # valid JSON, and the value is still there, escaped
    assert doc["session"]["params"]["note"] == hostile and doc["session"]["vision"]["x"] == hostile
    assert "\\u009b31m\\u202eevil\\u2066" in res.output


# -- evaluate: a model with huge finite values --------------------------------------------------------------
@pytest.fixture()
def data(tmp_path: Path) -> dict[str, Path]:
    base = tmp_path / "data"
    base.mkdir()
    write_log(base / "A.mcap", n=40, seed=1)
    convert(ConvertConfig((base / "A.mcap",), base / "A"))
    res = cli("train", "--dataset", base / "A", "--state", "hand_xyz", "--motor", "arm_joints", "--k", "1",
              "--split", "time", "-o", tmp_path / "model", "-q")
    assert res.exit_code == 0, res.output
    return {"A": base / "A", "log": base / "A.mcap", "model": tmp_path / "model"}


def test_evaluate_refuses_a_model_whose_errors_overflow(data, tmp_path: Path, outside, one_line) -> None:
    from sensorimotor.training import load_pair, save_pair

    pair = load_pair(data["model"])
    pair.forward.base_y_ = np.full_like(pair.forward.base_y_, 1e308)  # finite, so it passes the load checks
    save_pair(pair, data["model"], overwrite=True)
    guard = outside()
    for json_flag in (["--json"], []):
        res = cli("evaluate", data["model"], "--dataset", data["A"], *json_flag)
        line = one_line(res, 1, f"model {str(data['model'])!r} gives a non-finite forward.",
                        "its parameters are out of range or damaged; retrain it")
        assert "inf" in line and "Warning" not in res.output and "Infinity" not in res.stdout
        assert res.stdout == ""
    guard.assert_unchanged()


# -- the SQL sandbox: memory, threads, a private temp folder; amplifiers refused ------------------------------
def test_the_filter_connection_is_bounded_and_spills_to_a_private_folder(tmp_path: Path,
                                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    from sensorimotor.datasets import sql

    monkeypatch.chdir(tmp_path)
    con = sql.connect({})
    limit, threads, temp = con.execute("SELECT current_setting('memory_limit'), current_setting('threads'), "
                                       "current_setting('temp_directory')").fetchone()
    assert threads == 2 and limit.endswith(("MiB", "GiB")) and float(limit.split()[0]) < 1024
    assert Path(temp).is_absolute() and not Path(temp).is_relative_to(tmp_path)
    assert os.stat(Path(temp).parent).st_mode & 0o077 == 0  # only this user
    assert not (tmp_path / ".tmp").exists()


@pytest.mark.parametrize("where, name", [("(SELECT length(repeat('x',2000000000)))>0", "repeat()"),
                                         ("length('x'.\"rpad\"(2000000000, 'y')) > 0", "rpad()"),
                                         ("frame IN (SELECT range FROM range(1000000000000))", "range()")])
def test_a_filter_that_builds_a_huge_value_is_refused_at_once(where: str, name: str, data, outside,
                                                               one_line) -> None:
    from sensorimotor.datasets import open_dataset

    guard = outside()
    t0 = time.perf_counter()
    with pytest.raises(UsageError) as exc:
        open_dataset(data["A"]).select(where)
    assert str(exc.value) == (f"invalid where {where!r}: {name} is not allowed in a filter (it builds values of "
                              "any size); compare columns instead, e.g. arm = 'left'")
    assert time.perf_counter() - t0 < 5
    assert open_dataset(data["A"]).select("arm = 'left' AND behaviour <> 'repeat(x)'")  # literals are not searched
    guard.assert_unchanged()


# -- replay: an attached MJCF that names files --------------------------------------------------------------
@pytest.mark.parametrize("mjcf, shown", [
    ('<mujoco><include file="/etc/passwd"/><worldbody/></mujoco>', "<include file='/etc/passwd'>"),
    ('<mujoco><include file="/nonexistent/x.xml"/><worldbody/></mujoco>', "<include file='/nonexistent/x.xml'>"),
    ('<mujoco><asset><mesh name="m" file="../../victim/notes.txt"/></asset><worldbody/></mujoco>',
     "<mesh file='../../victim/notes.txt'>"),
    ('<mujoco><compiler meshdir="/etc"/><worldbody/></mujoco>', "<compiler meshdir='/etc'>")])
def test_replay_refuses_an_mjcf_that_names_files_before_compiling(mjcf: str, shown: str, tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch, outside,
                                                                  one_line) -> None:
    monkeypatch.setattr(logfactory, "MJCF", mjcf.encode())
    path = tmp_path / "a.mcap"
    write_log(path, n=4)
    guard = outside(tmp_path / "out.rrd")
    line = one_line(cli("replay", path, "-o", tmp_path / "out.rrd", "-q"), 1)
    assert line.endswith(f"the session's MJCF is refused: {shown}" + (
        "; a session's model must be self-contained" if "include" in shown else
        " names a file; a session's model must be self-contained")), line
    assert not (tmp_path / "out.rrd").exists()
    guard.assert_unchanged()


# -- Rich markup and emoji in file text ------------------------------------------------------------------
def test_dataset_info_prints_file_text_literally(tmp_path: Path) -> None:
    log = tmp_path / ":warning:[red]x[bold].mcap"
    write_log(log, n=10)
    convert(ConvertConfig((log,), tmp_path / "ds"))
    res = cli("dataset", "info", tmp_path / "ds")
    assert res.exit_code == 0, res.output
    assert ":warning:[red]x[bold].mcap" in res.output and "\u26a0" not in res.output


# -- a lock file that is not a file -------------------------------------------------------------------------
def test_a_lock_that_is_a_fifo_is_one_line_naming_it(data, tmp_path: Path, outside, one_line) -> None:
    lock = data["A"] / ".lock"
    lock.unlink(missing_ok=True)
    os.mkfifo(lock)
    write_log(tmp_path / "new.mcap", n=10, seed=5)
    guard = outside(data["A"])  # not the FIFO itself: reading it would wait for a writer
    for args in (["convert", tmp_path / "new.mcap", "-o", data["A"], "-q"],
                 ["dataset", "remove", data["A"], "babble-000000000000"]):
        assert one_line(cli(*args), 1) == f"error: {str(lock)!r} is a FIFO, not a lock file of ours: remove it"
    guard.assert_unchanged()


# -- convert: a linked .mcap inside an input folder ------------------------------------------------------
def test_a_linked_mcap_in_an_input_folder_is_refused_but_may_be_named(tmp_path: Path, outside, one_line) -> None:
    write_log(tmp_path / "victim" / "theirs.mcap", n=10, seed=7)
    folder = tmp_path / "in"
    folder.mkdir()
    write_log(folder / "own.mcap", n=10, seed=8)
    (folder / "link.mcap").symlink_to(tmp_path / "victim" / "theirs.mcap")
    guard = outside(tmp_path / "ds", tmp_path / "ds2")
    line = one_line(cli("convert", folder, "-o", tmp_path / "ds", "-q"), 2)
    assert line == (f"error: input folder {str(folder)!r} holds a symbolic link {str(folder / 'link.mcap')!r}: a "
                    "folder's files are converted only when they are its own (name a linked file directly)")
    assert not (tmp_path / "ds").exists()
    res = cli("convert", folder / "link.mcap", "-o", tmp_path / "ds2", "-q")  # named directly: the user's choice
    assert res.exit_code == 0, res.output
    guard.assert_unchanged()


# -- a job file that expands to very many jobs --------------------------------------------------------------
def test_a_job_file_over_the_job_limit_states_the_count_and_needs_yes(tmp_path: Path, outside, one_line) -> None:
    from sensorimotor.loads import parse_toml
    from sensorimotor.training.jobs import MAX_JOBS, count_jobs

    job = tmp_path / "jobs.toml"
    values = ", ".join(str(i) for i in range(1, 91))
    text = (f'dataset = "missing"\nstate = "hand_xyz"\nmotor = "arm_joints"\n[grid]\nk = [{values}]\n'
            f"seed = [{values}]\nmax_iter = [{values}]\n")
    job.write_text(text)
    assert len(text) < 1200 and count_jobs(parse_toml(text)) == 90**3 == 729_000 > MAX_JOBS
    guard = outside(job)
    t0 = time.perf_counter()
    line = one_line(cli("train", job, "-o", tmp_path / "mo"), 2)
    assert line == (f"error: job file {str(job)!r} expands to 729,000 jobs, more than 1,000: pass --yes to train "
                    "them all, or make the grid smaller")
    assert time.perf_counter() - t0 < 5
    job.write_text(text.replace(f"seed = [{values}]\nmax_iter = [{values}]\n", "seed = [1, 2, 3, 4, 5, 6, 7, 8, 9, "
                                                                               "10, 11, 12]\n"))  # 1,080 jobs
    assert "expands to 1,080 jobs" in one_line(cli("train", job, "-o", tmp_path / "mo"), 2)
    assert not (tmp_path / "mo").exists()
    guard.assert_unchanged()  # refused before anything was written
    res = cli("train", job, "-o", tmp_path / "mo", "-q", "--yes")  # past the bound: each job then fails alone
    assert res.exit_code == 1 and "expands to" not in res.output and "1080 of 1080 jobs failed" in res.output
