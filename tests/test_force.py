"""`--force` replaces only an output of the command's own kind, never an input, a parent of an input, the
working folder or a folder of another kind (issue 9, DESIGN §11, `sensorimotor.paths.check_replace`)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parent / "datasets"))  # the logfactory helper

from logfactory import write_log  # noqa: E402

from sensorimotor.cli import app  # noqa: E402
from sensorimotor.datasets import ConvertConfig, convert, open_dataset  # noqa: E402

runner = CliRunner()


@pytest.fixture()
def data(tmp_path: Path) -> dict[str, Path]:
    """Two datasets A and B under tmp_path/data (beside a file of the user's), a log, a model of A."""
    base = tmp_path / "data"
    base.mkdir()
    (base / "readme.txt").write_text("the user's own file beside the datasets")
    for name, seed, arm in (("A", 1, "left"), ("B", 2, "right")):
        write_log(base / f"{name}.mcap", n=40, seed=seed, arm=arm)
        convert(ConvertConfig((base / f"{name}.mcap",), base / name))
    res = runner.invoke(app, ["train", "--dataset", str(base / "A"), "--state", "hand_xyz", "--motor", "arm_joints",
                              "--k", "1", "--split", "time", "-o", str(tmp_path / "model"), "-q"])
    assert res.exit_code == 0, res.output
    return {"base": base, "A": base / "A", "B": base / "B", "log": base / "A.mcap", "model": tmp_path / "model"}


def _refused(res, one_line, *texts: str) -> None:
    one_line(res, 2, *texts)


def test_merge_into_the_inputs_parent_is_refused(data, outside, one_line) -> None:
    guard = outside()
    res = runner.invoke(app, ["dataset", "merge", str(data["A"]), str(data["B"]), "-o", str(data["base"]), "--force"])
    _refused(res, one_line, f"it contains the input {str(data['A'])!r}")
    guard.assert_unchanged()


def test_export_over_its_input_is_refused(data, outside, one_line) -> None:
    guard = outside()
    for force in ([], ["--force"]):
        res = runner.invoke(app, ["dataset", "export-lerobot", str(data["A"]), "-o", str(data["A"]), *force])
        assert res.exit_code == 2 and "Traceback" not in res.output
    res = runner.invoke(app, ["dataset", "export-lerobot", str(data["A"]), "-o", str(data["A"] / "frames"),
                              "--force"])
    _refused(res, one_line, "it is inside the input")
    guard.assert_unchanged()
    assert open_dataset(data["A"]).session_ids


@pytest.mark.parametrize("command", ["merge", "export", "train", "train-jobs"])
def test_the_working_folder_is_never_replaced(command: str, data, tmp_path: Path, outside, one_line,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    work = tmp_path / "work"
    work.mkdir()
    (work / "thesis.tex").write_text("months of work")
    (tmp_path / "jobs.toml").write_text(f'dataset = "{data["A"]}"\nstate = "hand_xyz"\nmotor = "arm_joints"\n'
                                        'k = 1\nsplit = "time"\n')
    monkeypatch.chdir(work)
    guard = outside()
    args = {"merge": ["dataset", "merge", str(data["A"]), str(data["B"]), "-o", ".", "--force"],
            "export": ["dataset", "export-lerobot", str(data["A"]), "-o", ".", "--force"],
            "train": ["train", "--dataset", str(data["A"]), "--state", "hand_xyz", "--motor", "arm_joints",
                      "-o", ".", "--force", "-q"],
            "train-jobs": ["train", str(tmp_path / "jobs.toml"), "-o", ".", "--force", "-q"]}[command]
    _refused(runner.invoke(app, args), one_line, "--force does not replace '.'", "it is the working folder")
    res = runner.invoke(app, [a if a != "." else str(tmp_path) for a in args])  # a parent of the working folder
    assert res.exit_code == 2 and "Traceback" not in res.output
    guard.assert_unchanged()


@pytest.mark.parametrize("command, kind", [
    ("merge", "dataset"), ("export", "LeRobot folder"), ("train", "pair folder"),
    ("train-jobs", "folder of model artifacts"), ("curve", "learning-curve folder"),
    ("record", "session log (MCAP file)"), ("replay", "Rerun recording (.rrd file)"),
])
def test_an_output_of_another_kind_is_never_replaced(command: str, kind: str, data, tmp_path: Path, outside,
                                                     one_line) -> None:
    victim = tmp_path / "victim"
    target = victim / "notes.txt" if command in ("record", "replay") else victim
    (tmp_path / "jobs.toml").write_text(f'dataset = "{data["A"]}"\nstate = "hand_xyz"\nmotor = "arm_joints"\n')
    guard = outside()
    args = {"merge": ["dataset", "merge", str(data["A"]), str(data["B"]), "-o", str(target), "--force"],
            "export": ["dataset", "export-lerobot", str(data["A"]), "-o", str(target), "--force"],
            "train": ["train", "--dataset", str(data["A"]), "--state", "hand_xyz", "--motor", "arm_joints",
                      "-o", str(target), "--force", "-q"],
            "train-jobs": ["train", str(tmp_path / "jobs.toml"), "-o", str(target), "--force", "-q"],
            "curve": ["evaluate", str(data["model"]), "--dataset", str(data["A"]), "--learning-curve",
                      "-o", str(target), "--force", "-q"],
            "record": ["record", "babble", "--duration", "1", "-o", str(target), "--force", "-q"],
            "replay": ["replay", str(data["log"]), "-o", str(target), "--force", "-q"]}[command]
    _refused(runner.invoke(app, args), one_line, f"it is not a {kind}")
    guard.assert_unchanged()


def test_outputs_never_overlap_inputs(data, outside, one_line) -> None:
    guard = outside()
    cases = [(["train", "--dataset", str(data["A"]), "--state", "hand_xyz", "--motor", "arm_joints", "-o",
               str(data["A"]), "--force", "-q"], "it is the input"),
             (["evaluate", str(data["model"]), "--dataset", str(data["A"]), "--learning-curve", "-o",
               str(data["model"]), "--force", "-q"], "it is the input"),
             (["replay", str(data["log"]), "-o", str(data["log"]), "--force", "-q"], "it is the input"),
             (["replay", str(data["A"]), "-m", str(data["model"]), "-o", str(data["model"] / "x.rrd"), "-q"],
              "it is inside the input")]
    for args, text in cases:
        _refused(runner.invoke(app, args), one_line, text)
    guard.assert_unchanged()


def test_a_link_is_never_replaced(data, tmp_path: Path, outside, one_line) -> None:
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "victim")
    guard = outside()
    res = runner.invoke(app, ["dataset", "export-lerobot", str(data["A"]), "-o", str(link), "--force"])
    _refused(res, one_line, "it is a symbolic link")
    guard.assert_unchanged()


def test_an_output_of_the_same_kind_is_replaced(data, tmp_path: Path, record) -> None:
    out = tmp_path / "lr"
    for _ in range(2):
        res = runner.invoke(app, ["dataset", "export-lerobot", str(data["A"]), "-o", str(out), "--force"])
        assert res.exit_code == 0, res.output
    merged = tmp_path / "merged"
    merged.mkdir()  # an empty folder holds nothing to lose
    for _ in range(2):
        res = runner.invoke(app, ["dataset", "merge", str(data["A"]), str(data["B"]), "-o", str(merged), "--force"])
        assert res.exit_code == 0, res.output
    assert len(open_dataset(merged).session_ids) == 2
    res = runner.invoke(app, ["train", "--dataset", str(data["A"]), "--state", "hand_xyz", "--motor", "arm_joints",
                              "--k", "1", "--split", "time", "-o", str(data["model"]), "--force", "-q"])
    assert res.exit_code == 0, res.output
    rrd = tmp_path / "a.rrd"
    for _ in range(2):
        res = runner.invoke(app, ["replay", str(record(duration=1.0)), "-o", str(rrd), "--force", "-q"])
        assert res.exit_code == 0, res.output


@pytest.mark.parametrize("name", ["../../victim", "/tmp/x", ".hidden", "a/b"])
def test_job_names_from_a_job_file_never_leave_the_output(name: str, data, tmp_path: Path, outside,
                                                         one_line) -> None:
    """Each job writes <out>/<name>: a job file from someone else must not name a path."""
    (tmp_path / "jobs.toml").write_text(f'dataset = "{data["A"]}"\nstate = "hand_xyz"\nmotor = "arm_joints"\n'
                                        f'split = "time"\nk = 1\n[[job]]\nname = "{name}"\n')
    guard = outside(tmp_path / "out")
    res = runner.invoke(app, ["train", str(tmp_path / "jobs.toml"), "-o", str(tmp_path / "out"), "-q"])
    one_line(res, 2, "job name", "cannot be a file name")
    assert not (tmp_path / "out").exists()
    guard.assert_unchanged()


def test_an_experiment_folder_that_is_the_working_folder_is_never_deleted(tmp_path: Path, outside,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    from sensorimotor.experiments.runner import EXPERIMENT_FILE, FORMAT, RunOptions, prepare_folder

    work = tmp_path / "work"
    work.mkdir()
    (work / EXPERIMENT_FILE).write_text(f'{{"format": "{FORMAT}", "experiment": "pointing", "seed": 0}}')
    (work / "my-notes.txt").write_text("written in the experiment's folder")
    (tmp_path / "link").symlink_to(work)
    monkeypatch.chdir(work)
    guard = outside()
    from sensorimotor.errors import UsageError

    with pytest.raises(UsageError, match="it is the working folder"):
        prepare_folder("pointing", RunOptions(out=Path("."), force=True), {})
    with pytest.raises(UsageError, match="it is a symbolic link"):
        prepare_folder("pointing", RunOptions(out=tmp_path / "link", force=True), {})
    guard.assert_unchanged()
