"""Former tracebacks and misleading messages: each is now one line (or one JSON line) and a non-zero exit."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.console import LOG_JSON_ENV

runner = CliRunner()


def run(*args: object):
    return runner.invoke(app, [str(a) for a in args])


def one_line(result) -> str:
    lines = [ln for ln in result.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]


def error_record(result) -> dict:
    (line,) = [ln for ln in result.output.splitlines() if ln.strip()]
    record = json.loads(line)
    assert record["level"] == "error" and record["exit_code"] == result.exit_code
    return record


@pytest.fixture(scope="module")
def trained(record, tmp_path_factory):
    """(mcap, dataset, model): two 4 s left-arm sessions and a k-NN pair trained on them."""
    root = tmp_path_factory.mktemp("errors")
    a, b = record(seed=0), record(seed=1)
    assert run("convert", a, b, "-o", root / "ds", "-q").exit_code == 0
    res = run("train", "--dataset", root / "ds", "--state", "hand_xyz", "--motor", "arm_joints", "-o", root / "m",
              "-q")
    assert res.exit_code == 0, res.output
    return a, root / "ds", root / "m"


@pytest.fixture
def log_json(monkeypatch):
    monkeypatch.setenv(LOG_JSON_ENV, "0")  # restored after the test: --log-json sets it for the process


# -- record --seed -1 ---------------------------------------------------------------------------------

def test_negative_seed_is_one_line(tmp_path):
    res = run("record", "babble", "--seed", "-1", "--duration", "1", "-o", tmp_path / "a.mcap")
    assert res.exit_code == 2
    assert one_line(res) == "error: invalid seed -1: use an integer from 0 to 9223372036854775807"
    assert not (tmp_path / "a.mcap").exists()


def test_negative_seed_under_log_json(tmp_path, log_json):
    res = run("--log-json", "record", "babble", "--seed", "-1", "--duration", "1", "-o", tmp_path / "a.mcap")
    assert res.exit_code == 2
    assert error_record(res)["message"] == "invalid seed -1: use an integer from 0 to 9223372036854775807"


# -- train with a binary file or a folder as the job file --------------------------------------------

def test_a_session_log_as_job_file_is_one_line(trained, tmp_path):
    mcap, ds, _ = trained
    res = run("train", mcap, "-o", tmp_path / "m")
    assert res.exit_code == 2
    assert one_line(res) == (f"error: job file {str(mcap)!r} is an MCAP session log: convert it to a dataset and "
                             "train with --dataset")
    binary = tmp_path / "jobs.toml"
    binary.write_bytes(b"\xff\xfe\x00 not text")
    res = run("train", binary, "-o", tmp_path / "m")
    assert res.exit_code == 2 and one_line(res).endswith("is binary, not a TOML text file")


def test_a_dataset_folder_alone_asks_for_the_feature_sets(trained, tmp_path):
    _, ds, _ = trained
    res = run("train", ds, "-o", tmp_path / "m")
    assert res.exit_code == 2
    # A dataset folder is the one-job form now (`train DATASET --state ... --motor ...`): it asks for the rest.
    assert one_line(res) == ("error: missing --state, --motor: give a dataset folder with --state and --motor, "
                             "or a job file (see sensorimotor train --help)")


# -- evaluate --learning-curve -o FILE --force: refused before the work ------------------------------

def test_learning_curve_into_a_file_is_refused_before_any_work(trained, tmp_path, monkeypatch):
    _, ds, model = trained

    def never(*args, **kwargs):
        raise AssertionError("the learning curve ran before the output was checked")

    # Patched where it is used first: importing the module then binds the real function, restored afterwards.
    monkeypatch.setattr("sensorimotor.training.evaluation.learning_curve", never)
    monkeypatch.setattr("sensorimotor.training._evaluate.learning_curve", never)
    # The package exports its names lazily and keeps what it loaded: patch (and so restore) its name too,
    # first, so that what it keeps afterwards is the real function.
    monkeypatch.setattr("sensorimotor.datasets.open_dataset", never)
    monkeypatch.setattr("sensorimotor.datasets.dataset.open_dataset", never)
    existing = tmp_path / "curve"
    existing.write_text("keep")
    res = run("evaluate", model, "--dataset", ds, "--learning-curve", "-o", existing, "--force")
    assert res.exit_code == 2
    assert one_line(res) == (f"error: cannot write the learning curve into {str(existing)!r}: it is a file, "
                             "not a folder")
    assert existing.read_text() == "keep"


# -- a missing -o, and other usage errors: one line, not a box ---------------------------------------

def test_missing_out_is_one_line(trained):
    _, ds, _ = trained
    res = run("train", "--dataset", ds, "--state", "hand_xyz", "--motor", "arm_joints")
    assert res.exit_code == 2
    assert one_line(res) == ("error: sensorimotor train: missing option '-o' / '--out' "
                             "(see sensorimotor train --help)")


def test_missing_out_under_log_json(log_json):
    res = run("--log-json", "record", "babble")
    assert res.exit_code == 2
    assert error_record(res)["message"] == ("sensorimotor record babble: missing option '-o' / '--out' "
                                            "(see sensorimotor record babble --help)")


def test_a_bad_root_option_under_log_json(log_json):
    res = run("--log-json", "--bogus")
    assert res.exit_code == 2
    assert error_record(res)["message"] == "sensorimotor: no such option: --bogus (see sensorimotor --help)"


@pytest.mark.parametrize(("args", "message"), [
    (["recrd"], "sensorimotor: no such command 'recrd'. Did you mean 'record'? (see sensorimotor --help)"),
    (["--bogus"], "sensorimotor: no such option: --bogus (see sensorimotor --help)"),
    (["inspect"], "sensorimotor inspect: missing argument 'FILE' (see sensorimotor inspect --help)"),
])
def test_other_usage_errors_are_one_line(args, message):
    res = run(*args)
    assert res.exit_code == 2 and one_line(res) == f"error: {message}"


def test_a_group_without_a_command_still_shows_its_help():
    res = run("record")
    assert res.exit_code == 2 and "babble" in res.output and "error" not in res.output


# -- replay --spawn without a viewer or a display ----------------------------------------------------

def test_spawn_without_a_display_says_so_at_once(trained, monkeypatch):
    mcap, _, _ = trained
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sensorimotor.replay.recording.load_mcap", lambda *a: pytest.fail("loaded before the check"))
    res = run("replay", mcap, "--spawn")
    assert res.exit_code == 1
    assert one_line(res) == ("error: no Rerun viewer can start: there is no display (neither DISPLAY nor "
                             "WAYLAND_DISPLAY is set); write a file with -o and open it with `rerun FILE` where "
                             "there is one, or use --serve")


def test_spawn_without_a_viewer_executable_is_one_line(trained, monkeypatch):
    from sensorimotor.errors import ReplayError

    mcap, _, _ = trained
    monkeypatch.setenv("DISPLAY", ":0")

    def missing() -> str:
        raise ReplayError("the rerun binary is not installed")

    monkeypatch.setattr("sensorimotor.replay.recording.rerun_executable", missing)
    res = run("replay", mcap, "--spawn")
    assert res.exit_code == 1 and one_line(res).startswith("error: no Rerun viewer can start: no rerun executable")


def test_spawn_uses_the_venvs_viewer_even_when_it_is_not_on_path(trained, monkeypatch):
    import rerun as rr

    from sensorimotor.replay.recording import rerun_executable

    mcap, _, _ = trained
    monkeypatch.setenv("PATH", "")
    exe = rerun_executable()
    assert Path(exe).is_file()
    monkeypatch.setenv("DISPLAY", ":0")
    calls = []
    monkeypatch.setattr(rr, "spawn", lambda **kwargs: calls.append(kwargs))  # no real viewer in tests
    res = run("replay", mcap, "--spawn", "-q")
    assert res.exit_code == 0, res.output
    assert [c["executable_path"] for c in calls] == [exe]


# -- replay: a folder as output, a truncated file -----------------------------------------------------

def test_replay_refuses_a_folder_as_output(trained):
    mcap, ds, _ = trained
    before = sorted(p.name for p in ds.iterdir())
    res = run("replay", mcap, "-o", ds, "--force")
    assert res.exit_code == 2
    assert one_line(res) == f"error: cannot write {str(ds)!r}: it is a folder; give a file name such as session.rrd"
    assert sorted(p.name for p in ds.iterdir()) == before


def test_replay_of_a_truncated_file_has_converts_message(trained, tmp_path):
    mcap, _, _ = trained
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    res = run("replay", cut, "-o", tmp_path / "cut.rrd")
    assert res.exit_code == 1
    line = one_line(res)
    assert line == (f"error: {cut}: truncated or unfinished MCAP (no footer: the recorder was killed or the file "
                    "was cut); `sensorimotor convert --recover` salvages the readable part into a dataset, which "
                    "replay reads")
    assert not (tmp_path / "cut.rrd").exists()


# -- one rule for a missing parent folder -------------------------------------------------------------

@pytest.mark.parametrize("command", ["convert", "record", "replay"])
def test_every_command_refuses_a_missing_parent_folder(trained, tmp_path, command):
    mcap, _, _ = trained
    out = tmp_path / "nodir" / "out"
    args = {"convert": ["convert", mcap], "record": ["record", "babble", "--duration", "1"],
            "replay": ["replay", mcap]}[command]
    res = run(*args, "-o", out)
    assert res.exit_code == 2
    assert one_line(res) == f"error: cannot write {str(out)!r}: folder {str(out.parent)!r} does not exist"
    assert not out.parent.exists()


# -- rich markup does not eat brackets -----------------------------------------------------------------

def test_brackets_in_messages_survive(trained, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # as if the optional extra were not installed
    res = run("convert", trained[0], "-o", tmp_path / "ds", "--engine", "ray", "-q")
    assert res.exit_code == 2 and "pip install 'sensorimotor[ray]' (or use --engine local)" in one_line(res)


# -- paths that exist but are the wrong kind: say what they are --------------------------------------

def test_inspect_of_a_folder_says_it_is_a_folder(trained):
    _, ds, _ = trained
    res = run("inspect", ds)
    assert res.exit_code == 1 and one_line(res) == f"error: {ds}: is a folder, not an MCAP session file"


@pytest.mark.parametrize("command", [["dataset", "info"], ["dataset", "validate"], ["train-dataset"]])
def test_a_session_log_given_as_a_dataset_says_what_it_is(trained, tmp_path, command):
    mcap, _, _ = trained
    if command == ["train-dataset"]:
        args = ["train", "--dataset", mcap, "--state", "hand_xyz", "--motor", "arm_joints", "-o", tmp_path / "m",
                "-q"]
    else:
        args = [*command, mcap]
    res = run(*args)
    assert res.exit_code == 1
    expected = (f"{str(mcap)!r} is an MCAP session log, not a dataset folder: convert it first "
                f"(sensorimotor convert {mcap} -o DATASET)")
    assert expected in res.output and "does not exist" not in res.output and "Traceback" not in res.output


def test_a_plain_file_given_as_a_dataset(tmp_path):
    plain = tmp_path / "notes.txt"
    plain.write_text("hello")
    res = run("dataset", "info", plain)
    assert res.exit_code == 1 and one_line(res) == f"error: {str(plain)!r} is a file, not a dataset folder"
    res = run("dataset", "info", tmp_path / "nothing")
    assert res.exit_code == 1 and one_line(res) == f"error: dataset {str(tmp_path / 'nothing')!r} does not exist"


def test_train_refuses_a_session_log_as_dataset_before_any_progress(trained, tmp_path):
    mcap, _, _ = trained
    res = run("train", "--dataset", mcap, "--state", "hand_xyz", "--motor", "arm_joints", "-o", tmp_path / "m")
    assert res.exit_code == 1 and one_line(res) == (
        f"error: {str(mcap)!r} is an MCAP session log, not a dataset folder: convert it first "
        f"(sensorimotor convert {mcap} -o DATASET)")
