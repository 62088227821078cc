"""`experiment run pointing --quick`: pointing angles recomputed from results.json equal the report's."""

from __future__ import annotations

import numpy as np
import pytest

NAME = "pointing"


@pytest.fixture(scope="module")
def run(quick_run):
    return quick_run(NAME)


def _angle(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


def test_median_angle_recomputed_from_per_target_angles(run, exp):
    res = exp.results(run)
    shoulder = np.array(res["robot"]["shoulder"])
    np.testing.assert_allclose(shoulder, [0.0, 0.098, 0.100], atol=1e-9)  # the documented left shoulder
    rows = res["targets"]
    # each angle from the target and the executed hand, by another formula (atan2 of cross and dot)
    angles = np.array([_angle(np.array(r["reached_3d"]) - shoulder, np.array(r["target"]) - shoulder) for r in rows])
    np.testing.assert_allclose(angles, [r["angle_3d_deg"] for r in rows], atol=1e-6)
    median = float(np.median(angles))
    assert median == pytest.approx(res["figures"]["median_angle_3d_deg"], abs=1e-6)
    cells = exp.report_row(run, "median pointing angle (deg)")
    assert exp.number(cells[0]) == pytest.approx(median, rel=5e-3)
    a2 = [r["angle_2d_deg"] for r in rows if r["angle_2d_deg"] is not None]
    assert exp.number(cells[1]) == pytest.approx(float(np.median(a2)), rel=5e-3)
    assert res["verdicts"]["median_angle_3d"] == (median <= 10.0)


def test_targets_are_held_out_and_out_of_reach(run, exp):
    res = exp.results(run)
    shoulder, neck = np.array(res["robot"]["shoulder"]), np.array(res["robot"]["neck"])
    t = np.array([r["target"] for r in res["targets"]])
    assert len(t) == 60
    assert (np.linalg.norm(t - shoulder, axis=1) >= 0.30 - 1e-12).all()
    assert (np.linalg.norm(t - neck, axis=1) <= 1.0 + 1e-12).all() and (t[:, 0] >= 0.05).all()
    # farther than any hand position the robot babbled: out of reach
    assert res["robot"]["kb_max_reach_m"] < 0.30
    seeds = {s["seed"] for s in res["setup"]["sessions"]}
    assert "3999" in res["setup"]["held_out"] and 3999 not in seeds


def test_executed_hands_are_what_the_simulator_reaches(run, exp):
    from sensorimotor.recorder.world.execute import SimExecutor

    rows = exp.results(run)["targets"][::15]
    reached = SimExecutor("left").execute(np.array([r["motor_3d"] for r in rows]), motor_set="arm_joints")
    np.testing.assert_allclose(reached, [r["reached_3d"] for r in rows], atol=1e-9)


def test_the_2d_map_is_ambiguous(run, exp):
    res = exp.results(run)
    amb = res["ambiguity"]
    uv = np.array(res["targets"][0]["pixel"])
    assert np.linalg.norm(uv - [160, 120]) < 2  # a fixated target appears at the image centre
    joints = np.array(amb["joints"])
    assert len(joints) == amb["samples"]["n"] >= 20
    rms = float(np.sqrt((np.degrees(joints - joints.mean(axis=0)) ** 2).sum(axis=1).mean()))
    assert rms == pytest.approx(res["figures"]["ambiguity_rms_deg_2d"], rel=1e-9)
    # one image point: configurations spread several times more than around one 3D hand position
    assert rms > 3 * res["figures"]["ambiguity_rms_deg_3d"]


def test_same_seed_same_results(run, quick_run, cli, tmp_path):
    again = tmp_path / "again"
    res = cli("run", NAME, "--quick", "-o", again, "--quiet")
    assert res.exit_code == 0, res.output
    assert (again / "results.json").read_text() == (run / "results.json").read_text()
    assert (again / "report.md").read_text() == (run / "report.md").read_text()


def test_nearest_direction_baseline_recomputed(run, exp):
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.pointing import angles_deg, config, knowledge_base

    res = exp.results(run)
    cfg = config(quick=True)
    kb = knowledge_base(open_dataset(run / "dataset" / "ds"), cfg, [s["file"] for s in res["setup"]["sessions"]])
    sh = np.asarray(res["robot"]["shoulder"])
    rows = res["targets"]
    t = np.array([r["target"] for r in rows])
    # by hand: the smallest angle between shoulder→sample and shoulder→target, one target at a time
    for i in range(0, len(t), 7):
        ang = angles_deg(np.tile(sh, (len(kb["xyz"]), 1)), kb["xyz"], np.tile(t[i], (len(kb["xyz"]), 1)))
        assert rows[i]["baseline_sample"] == int(np.argmin(ang))
        np.testing.assert_allclose(angles_deg(sh[None], np.asarray(rows[i]["reached_baseline"])[None], t[i][None]),
                                   rows[i]["angle_baseline_deg"], rtol=1e-9)
    med = float(np.median([r["angle_baseline_deg"] for r in rows]))
    assert res["figures"]["median_angle_baseline_deg"] == pytest.approx(med)
    assert res["verdicts"]["beats_nearest_direction"] == (res["figures"]["median_angle_3d_deg"] < med)
    # the bootstrap interval of the median angle over targets, by hand with its seed
    a = np.array([r["angle_3d_deg"] for r in rows])
    idx = np.random.default_rng(len(rows)).integers(0, len(a), size=(2000, len(a)))
    lo, hi = np.percentile(np.median(a[idx], axis=1), [2.5, 97.5])
    assert res["figures"]["median_angle_3d_ci_deg"] == pytest.approx([lo, hi])


def test_validate_stage_chooses_k_before_the_test_targets(run, exp):
    import json

    stages = list(json.loads((run / "stages.json").read_text()))
    assert stages.index("validate") < stages.index("evaluate")
    res = exp.results(run)
    val = res["validate"]
    assert val["seed"] == 3998 != 3999 and val["n_targets"] == 40
    assert val["k"] == min(val["rows"], key=lambda r: r["median_angle_deg"])["k"]
    assert [r["k"] for r in val["rows"]] == [1, 3, 5, 10]
