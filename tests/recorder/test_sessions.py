"""Kinesthetic teaching and test trajectories, tried as a user would: record with the CLI, inspect, convert, read the
speed profiles back from the dataset, replay, open the raw file with Rerun's own MCAP loader, train and evaluate."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.log.log_reader import open_session

runner = CliRunner()
AMPLITUDE, STROKE_S = 0.03, 1.2  # the trajectories' defaults (m, s per stroke)


def run(*args: str):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def sessions(tmp_path_factory) -> dict[str, Path]:
    """A 60 s teaching session, 3-cycle PUMA and Nao trajectories, a short babbling session; and their dataset."""
    root = tmp_path_factory.mktemp("sessions")
    files = {"teach": root / "teach.mcap", "puma": root / "puma.mcap", "nao": root / "nao.mcap",
             "babble": root / "babble.mcap"}
    for args in (["record", "teach", "--arm", "left", "--duration", "60", "--seed", "1", "-o", files["teach"]],
                 ["record", "trajectory", "--robot", "puma", "--pattern", "back-and-forth", "--cycles", "3", "--seed",
                  "1", "-o", files["puma"]],
                 ["record", "trajectory", "--robot", "nao", "--pattern", "back-and-forth", "--cycles", "3", "--seed",
                  "1", "-o", files["nao"]],
                 ["record", "babble", "--strategy", "pr", "--duration", "40", "-o", files["babble"]]):
        res = run(*args, "-q")
        assert res.exit_code == 0, res.output
    res = run("convert", *files.values(), "-o", root / "ds", "-q")
    assert res.exit_code == 0, res.output
    return files | {"ds": root / "ds", "root": root}


@pytest.fixture(scope="module")
def dataset(sessions):
    from sensorimotor.datasets import open_dataset

    ds = open_dataset(sessions["ds"])
    by = {}
    for row in ds.sessions.to_pylist():
        key = row["kind"] if row["kind"] != "trajectory" else row["robot"]
        by[key] = row["session"]
    return ds, by


def test_every_session_inspects_complete(sessions):
    for name in ("teach", "puma", "nao"):
        report = json.loads(run("inspect", sessions[name], "--json").output)
        assert report["complete"], (name, report["problem"])
        assert report["session"]["kind"] == ("teach" if name == "teach" else "trajectory")
    report = json.loads(run("inspect", sessions["puma"], "--json").output)
    assert report["session"]["robots"] == {"nao": list(S.NAO_JOINTS), "puma": list(S.PUMA_JOINTS)}
    assert report["session"]["effector"] == "puma_effector" and report["frames"] == 20 + 6 * 30 + 1


def test_teaching_commands_nothing_and_keeps_the_arm_compliant(sessions):
    reader = open_session(sessions["teach"], decode=(S.TOPIC_JOINT_COMMAND, S.TOPIC_JOINT_STATES))
    commands, efforts = [], []
    for m in reader.messages():
        if m.topic == S.TOPIC_JOINT_COMMAND:
            commands.append(len(m.msg.joints))
        else:
            efforts.append([j.effort for j in m.msg.joints])
    assert len(commands) == 1500 and set(commands) == {0}  # /robot/joint_command is empty
    efforts = np.array(efforts)
    left = [S.NAO_JOINTS.index(j) for j in ("LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll")]
    assert np.abs(efforts[:, left]).max() == 0.0  # servos off
    assert np.abs(efforts[:, S.NAO_JOINTS.index("RShoulderPitch")]).max() > 0  # the other arm holds its pose


def test_the_dataset_keeps_every_robots_joints_named(sessions, dataset):
    from sensorimotor.datasets.dataset import fsl_to_numpy

    ds, by = dataset
    info = json.loads((sessions["ds"] / "dataset.json").read_text())
    assert info["robots"]["puma"] == {"joints": list(S.PUMA_JOINTS), "columns": [
        "puma_joint_position", "puma_joint_velocity", "puma_joint_effort", "puma_joint_command"]}
    assert info["features"]["puma_joint_position"]["names"] == list(S.PUMA_JOINTS)
    # the PUMA's joints are those of the log, by name
    reader = open_session(sessions["puma"], decode=(S.TOPIC_JOINT_STATES,))
    logged = [{j.name: j.position for j in m.msg.joints} for m in reader.messages()]
    frames = ds.frames(by["puma"], ["puma_joint_position", "joint_position"])
    np.testing.assert_array_equal(fsl_to_numpy(frames.column("puma_joint_position"), 6),
                                  [[row[j] for j in S.PUMA_JOINTS] for row in logged])
    np.testing.assert_array_equal(fsl_to_numpy(frames.column("joint_position"), 10),
                                  [[row[j] for j in S.NAO_JOINTS] for row in logged])
    assert ds.frames(by["nao"], ["puma_joint_position"]).column("puma_joint_position").null_count == 201
    row = ds.session_row(by["puma"])
    assert set(row["sim_joints"]) == set(S.NAO_JOINTS) | set(S.PUMA_JOINTS)
    teach = ds.frames(by["teach"], ["joint_command", "mocap_pos"])
    assert teach.column("joint_command").null_count == 1500 and teach.column("mocap_pos").null_count == 0


def test_teaching_movements_are_bell_shaped_and_curved_ones_follow_the_power_law(dataset):
    """From the dataset's true hand positions: peak in the middle third, rise and fall within 20% of each other;
    on curved paths the speed rises with the radius of curvature."""
    from sensorimotor.datasets.profiles import segment_profiles

    ds, by = dataset
    profiles = segment_profiles(ds, by["teach"])
    assert len(profiles) >= 30
    for p in profiles:
        assert 1 / 3 <= p.peak_at <= 2 / 3, (p.segment, p.peak_at)
        assert abs(p.rise_s - p.fall_s) <= 0.2 * max(p.rise_s, p.fall_s), (p.segment, p.rise_s, p.fall_s)
    curved = [p for p in profiles if p.action == "curved"]
    assert len(curved) >= 8
    assert all(p.curvature_corr > 0.5 for p in curved), [round(p.curvature_corr, 2) for p in curved]


def test_the_puma_moves_at_constant_speed_along_the_naos_path(dataset):
    from sensorimotor.datasets.profiles import positions, segment_profiles

    ds, by = dataset
    puma = segment_profiles(ds, by["puma"])
    assert [p.action for p in puma] == ["forward", "back"] * 3
    for p in puma:
        assert p.variation <= 0.05, (p.segment, p.variation)
        assert np.median(p.speed) == pytest.approx(2 * AMPLITUDE / STROKE_S, rel=0.05)
    # same amplitude and centre in the torso frame: both hands are at the same ends at every stroke's start and
    # end (within 1 mm), AMPLITUDE either side of the centre along x
    ends = {}
    for robot in ("puma", "nao"):
        frames, x = positions(ds, by[robot])
        at = {int(f): i for i, f in enumerate(frames)}
        ends[robot] = np.array([[x[at[p.start]], x[at[p.end]]] for p in segment_profiles(ds, by[robot])])
    np.testing.assert_allclose(ends["puma"], ends["nao"], atol=1e-3)
    stroke = ends["puma"][:, 1] - ends["puma"][:, 0]
    np.testing.assert_allclose(np.abs(stroke[:, 0]), 2 * AMPLITUDE, atol=1e-3)
    np.testing.assert_allclose(stroke[:, 1:], 0, atol=1e-3)


def test_the_naos_own_profile_differs_from_both(dataset):
    from sensorimotor.datasets.profiles import segment_profiles

    ds, by = dataset
    for p in segment_profiles(ds, by["nao"]):
        assert p.variation > 0.5  # not constant: it moves, then holds the end
        assert p.peak_at < 1 / 3 and abs(p.rise_s - p.fall_s) > 0.2 * max(p.rise_s, p.fall_s)  # not a bell


def test_replay_holds_both_robots_transforms(sessions, tmp_path):
    from rerun.chunk import RrdReader

    out = tmp_path / "puma.rrd"
    res = run("replay", sessions["puma"], "-o", out)
    assert res.exit_code == 0, res.output
    entities = {}
    for chunk in RrdReader(str(out)).stream():
        if not chunk.is_static:
            entities.setdefault(chunk.entity_path, set()).update(chunk.to_record_batch().schema.names)
    flange = [e for e in entities if e.endswith("/PumaFlange")]
    hand = [e for e in entities if e.endswith("/LHand")]
    assert flange and hand
    for e in flange + hand:
        assert any(n.endswith("Transform3D:translation") for n in entities[e]), e


def test_rerun_draws_the_puma_from_the_raw_file(sessions, tmp_path):
    rerun = Path(sys.executable).parent / "rerun"
    if not rerun.exists():
        rerun = Path(shutil.which("rerun") or "rerun")
    out = tmp_path / "raw.rrd"
    subprocess.run([str(rerun), "mcap", "convert", str(sessions["puma"]), "-o", str(out)], check=True,
                   capture_output=True, env={"CI": "true", "PATH": ""})
    from rerun.chunk import RrdReader

    child_frames: set[str] = set()
    geometry = set()
    for chunk in RrdReader(out).stream():
        batch = chunk.to_record_batch()
        if chunk.entity_path == "/tf" and "Transform3D:child_frame" in batch.schema.names:
            for row in batch.column("Transform3D:child_frame").to_pylist():
                child_frames.update(row or [])
        if "/visual_geometries/" in chunk.entity_path:
            geometry.add(chunk.entity_path)
    assert {"PumaBase", "PumaLink1", "PumaLink6", "PumaFlange", "LHand", "Head"} <= child_frames
    assert any("PumaLink2" in e for e in geometry) and any("LBiceps" in e for e in geometry)


def test_teacher_pairs_train_and_a_nao_pair_evaluates_on_the_puma(sessions, tmp_path):
    ds = sessions["ds"]
    res = run("train", "--dataset", ds, "--where", "kind = 'teach'", "--state", "hand_xyz+arm_joints", "--motor",
              "joint_velocity", "--history", "1", "--split", "time", "--backend", "knn", "--k", "5", "-o",
              tmp_path / "teacher", "-q")
    assert res.exit_code == 0, res.output
    res = run("train", "--dataset", ds, "--where", "kind = 'babble'", "--state", "hand_xyz", "--motor",
              "hand_displacement", "--history", "1", "--split", "time", "--backend", "knn", "--k", "5", "-o",
              tmp_path / "nao", "-q")
    assert res.exit_code == 0, res.output
    for model, where in ((tmp_path / "nao", "robot = 'puma'"), (tmp_path / "teacher", "robot = 'nao'")):
        res = run("evaluate", model, "--dataset", ds, "--where", f"kind = 'trajectory' AND {where}")
        assert res.exit_code == 0, res.output
        assert "simulation" in res.output


@pytest.mark.parametrize(("args", "message"), [
    (["trajectory", "--robot", "r2d2"], "unknown robot 'r2d2': choose one of nao, puma"),
    (["trajectory", "--pattern", "circle"], "unknown pattern 'circle': choose one of back-and-forth"),
    (["trajectory", "--cycles", "0"], "invalid cycles 0: it must be a whole number of at least 1"),
    (["teach", "--arm", "middle"], "unknown arm 'middle': choose one of left, right"),
    (["teach", "--curved", "2"], "invalid curved fraction 2.0: use 0 to 1"),
])
def test_bad_input_is_one_line_naming_the_choices(tmp_path, args, message):
    res = run("record", *args, "-o", tmp_path / "x.mcap")
    assert res.exit_code == 2
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
    assert lines == [f"error: {message}"] and "Traceback" not in res.output
    assert not (tmp_path / "x.mcap").exists()


def test_progress_ends_at_the_last_frame_when_the_count_is_not_a_multiple(tmp_path):
    from sensorimotor.recorder.loop.session import BabbleConfig, record_session

    seen = []
    summary = record_session(BabbleConfig(duration=1.16, seed=0), tmp_path / "p.mcap", progress=seen.append,
                             progress_every=25)
    assert summary.frames == 29
    assert [p.frame for p in seen] == [25, 29] and seen[-1].frames == 29
