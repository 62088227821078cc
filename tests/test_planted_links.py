"""Writes never follow a link they did not make (issue 16 items 1–2, DESIGN §11, docs/security.md rule 7).

Every case plants symbolic links where our files go (the fixed temp names of the old code, and the outputs
themselves) pointing into the `victim` tree of the `outside` fixture, runs the command, and checks that the
victim is unchanged, that nothing new appeared outside, and that the output is a real file of ours.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parent / "experiments"))
sys.path.insert(0, str(Path(__file__).parent / "datasets"))  # the logfactory helper

from logfactory import write_log  # noqa: E402

from sensorimotor.cli import app  # noqa: E402
from sensorimotor.datasets import ConvertConfig, convert  # noqa: E402
from sensorimotor.paths import write_bytes_atomic, write_text_atomic, write_via_temp  # noqa: E402

runner = CliRunner()


def test_the_atomic_writers_replace_a_planted_link_and_leave_its_target(tmp_path: Path, outside) -> None:
    guard = outside(tmp_path / "out")
    out = tmp_path / "out"
    out.mkdir()
    for name, write in (("a.txt", lambda p: write_text_atomic(p, "ours\n")),
                        ("b.bin", lambda p: write_bytes_atomic(p, b"ours\n")),
                        ("c.bin", lambda p: write_via_temp(p, lambda tmp: tmp.write_bytes(b"ours\n")))):
        (out / name).symlink_to(tmp_path / "victim" / "notes.txt")
        write(out / name)
        assert not (out / name).is_symlink() and (out / name).read_bytes() == b"ours\n"
    (out / "dangling").symlink_to(tmp_path / "victim" / "new.txt")  # a link to a file that does not exist yet
    write_text_atomic(out / "dangling", "ours\n")
    assert not (tmp_path / "victim" / "new.txt").exists() and (out / "dangling").read_text() == "ours\n"
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.bin", "c.bin", "dangling"]  # no temp left
    guard.assert_unchanged()


def test_a_failed_writer_leaves_no_temp_file(tmp_path: Path) -> None:
    def fail(tmp: Path) -> None:
        tmp.write_bytes(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        write_via_temp(tmp_path / "x.png", fail)
    assert list(tmp_path.iterdir()) == []


def test_an_experiment_folder_with_planted_temp_links_writes_nothing_through_them(tmp_path: Path, outside) -> None:
    from test_runner import fake_experiment

    from sensorimotor.experiments.runner import RunOptions, run_experiment

    out = tmp_path / "ex"
    run_experiment(fake_experiment([]), RunOptions(out=out, seed=1, quiet=True))
    victim = tmp_path / "victim" / "notes.txt"
    # The fixed temp names of the old runner, and a stage folder that is a link to a folder elsewhere.
    for name in ("experiment.json.tmp", "stages.json.tmp", "results.json.tmp", "run.json.tmp", "report.md.tmp"):
        (out / name).symlink_to(victim)
    (out / "make.tmp").symlink_to(tmp_path / "victim" / "sub")
    manifest = json.loads((out / "stages.json").read_text())
    manifest["make"]["key"] = "$(touch PWNED)"  # the folder's author chose this text: the stage is redone
    (out / "stages.json").write_text(json.dumps(manifest))
    guard = outside(out)
    run_experiment(fake_experiment([]), RunOptions(out=out, seed=1, resume=True, quiet=True))
    guard.assert_unchanged()
    assert victim.read_text() == "do not touch\n"
    for name in ("experiment.json", "stages.json", "results.json", "run.json", "report.md"):
        assert (out / name).is_file() and not (out / name).is_symlink()
    assert "PWNED" not in (out / "stages.json").read_text()
    assert json.loads((out / "results.json").read_text())["sum"] == 100 + 101 + 102


def test_a_stage_folder_that_is_a_link_is_replaced_not_followed(tmp_path: Path, outside) -> None:
    from test_runner import fake_experiment

    from sensorimotor.experiments.runner import RunOptions, run_experiment

    out = tmp_path / "ex"
    run_experiment(fake_experiment([]), RunOptions(out=out, seed=1, quiet=True))
    import shutil

    shutil.rmtree(out / "make")
    (out / "make").symlink_to(tmp_path / "victim" / "sub")  # would be emptied by rmtree through the link
    guard = outside(out)
    run_experiment(fake_experiment([]), RunOptions(out=out, seed=1, resume=True, quiet=True))
    guard.assert_unchanged()
    assert (out / "make").is_dir() and not (out / "make").is_symlink()
    assert (tmp_path / "victim" / "sub" / "data.bin").read_bytes() == bytes(range(256))


@pytest.fixture()
def data(tmp_path: Path) -> dict[str, Path]:
    base = tmp_path / "data"
    base.mkdir()
    write_log(base / "A.mcap", n=40, seed=1)
    convert(ConvertConfig((base / "A.mcap",), base / "A"))
    res = runner.invoke(app, ["train", "--dataset", str(base / "A"), "--state", "hand_xyz", "--motor", "arm_joints",
                              "--k", "1", "--split", "time", "-o", str(tmp_path / "model"), "-q"])
    assert res.exit_code == 0, res.output
    return {"A": base / "A", "model": tmp_path / "model"}


def test_train_jobs_metrics_json_link_is_replaced(data, tmp_path: Path, outside) -> None:
    (tmp_path / "jobs.toml").write_text(f'dataset = "{data["A"]}"\nstate = "hand_xyz"\nmotor = "arm_joints"\n'
                                        'k = 1\nsplit = "time"\n')
    mo = tmp_path / "mo"
    res = runner.invoke(app, ["train", str(tmp_path / "jobs.toml"), "-o", str(mo), "-q"])
    assert res.exit_code == 0, res.output
    (mo / "metrics.json").unlink()
    (mo / "metrics.json").symlink_to(tmp_path / "victim" / "notes.txt")
    guard = outside(mo)
    res = runner.invoke(app, ["train", str(tmp_path / "jobs.toml"), "-o", str(mo), "--force", "-q"])
    assert res.exit_code == 0, res.output
    guard.assert_unchanged()
    assert not (mo / "metrics.json").is_symlink() and json.loads((mo / "metrics.json").read_text())[0]["name"]


def test_learning_curve_links_are_replaced_and_a_dangling_one_creates_nothing(data, tmp_path: Path,
                                                                              outside) -> None:
    cu = tmp_path / "cu"
    cu.mkdir()
    (cu / "learning_curve.csv").symlink_to(tmp_path / "victim" / "notes.txt")
    (cu / "learning_curve.png").symlink_to(tmp_path / "victim" / "new.png")  # dangling: must not be created
    guard = outside(cu)
    res = runner.invoke(app, ["evaluate", str(data["model"]), "--dataset", str(data["A"]), "--learning-curve",
                              "-o", str(cu), "--force", "-q"])
    assert res.exit_code == 0, res.output
    guard.assert_unchanged()
    assert not (tmp_path / "victim" / "new.png").exists()
    assert (cu / "learning_curve.csv").read_text().startswith("n_train,")
    assert (cu / "learning_curve.png").read_bytes()[:4] == b"\x89PNG"
    assert not any(p.is_symlink() for p in cu.iterdir()) and len(os.listdir(cu)) == 2
