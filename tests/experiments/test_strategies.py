"""`experiment run strategies --quick`: Table A.1/A.2 figures recomputed from results.json equal the report's."""

from __future__ import annotations

import numpy as np
import pytest

NAME = "strategies"
STRATEGIES = ("pr", "rw", "irw")


@pytest.fixture(scope="module")
def run(quick_run):
    return quick_run(NAME)


def _by_strategy(res):
    """strategy -> [(file, per-session values)] of the training sessions."""
    out = {s: [] for s in STRATEGIES}
    for f, v in res["sessions"].items():
        if f not in res["setup"]["test_sessions"]:
            out[f.split("-")[1]].append(v | {"file": f})
    return out


def test_detection_rates_recomputed_from_sessions(run, exp):
    res = exp.results(run)
    per = _by_strategy(res)
    cells = exp.report_row(run, "detections per s")
    for i, s in enumerate(STRATEGIES):
        assert len(per[s]) == 2
        rates = [v["detections"] / v["duration_s"] for v in per[s]]
        mean = float(np.mean(rates))
        assert mean == pytest.approx(res["figures"]["per_strategy"][s]["detections_per_s"]["mean"], rel=1e-12)
        assert cells[2 * i] == {"pr": "1.04", "rw": "4.63", "irw": "2.63"}[s]
        assert exp.number(cells[2 * i + 1]) == pytest.approx(mean, rel=5e-3)


def test_max_jump_and_distance_ratios(run, exp):
    res = exp.results(run)
    per = _by_strategy(res)
    jumps = exp.report_row(run, "max jump (deg), possible")
    assert [exp.number(c) for c in jumps] == [665, 641, 40, 40, 40, 40]  # thesis 665 = ours 640.5 unclipped
    assert res["figures"]["per_strategy"]["pr"]["max_jump_possible_deg"]["mean"] == pytest.approx(640.5, abs=0.05)
    means = {s: np.mean([v["distance_deg"] for v in per[s]]) for s in STRATEGIES}
    for r in STRATEGIES:
        for c in STRATEGIES:
            assert res["figures"]["distance_ratios"][r][c] == pytest.approx(means[c] / means[r], rel=1e-12)
    row = exp.report_row(run, "PR")  # first table with a PR row: distance covered
    assert float(row[1].split("/")[1]) == pytest.approx(means["rw"] / means["pr"], abs=6e-4)


def test_joint_distance_oracle_from_the_dataset(run, exp):
    """Distance covered, recomputed with DuckDB from the converted frames (not from the experiment's code)."""
    import duckdb

    res = exp.results(run)
    f = sorted(res["sessions"])[0]
    con = duckdb.connect()
    sid = con.execute(f"SELECT session FROM read_parquet('{run}/dataset/ds/sessions.parquet') "
                      "WHERE source_file = ?", [f]).fetchone()[0]
    frames = f"{run}/dataset/ds/frames/session={sid}/*.parquet"
    q = np.array(con.execute(f"SELECT joint_position FROM read_parquet('{frames}') ORDER BY frame")
                 .fetchnumpy()["joint_position"].tolist())
    idx = [0, 1, 6, 7, 8, 9]  # head and right arm (joint order of the log contract)
    expected = float(np.degrees(np.abs(np.diff(q[:, idx], axis=0))).sum())
    assert res["sessions"][f]["distance_deg"] == pytest.approx(expected, rel=1e-9)


def test_forward_errors_from_per_sample_errors_on_held_out_sessions(run, exp):
    res = exp.results(run)
    test_files = set(res["setup"]["test_sessions"])
    assert len(test_files) == 3 and not test_files & {v["file"] for s in _by_strategy(res).values() for v in s}
    train_seeds = {s["seed"] for s in res["setup"]["sessions"] if s["file"] not in test_files}
    test_seeds = {s["seed"] for s in res["setup"]["sessions"] if s["file"] in test_files}
    assert not train_seeds & test_seeds
    assert set(res["test_set"]["source"]) == test_files
    cells = exp.report_row(run, "forward error, full session (mm)")
    for i, s in enumerate(STRATEGIES):
        errs = [np.mean(v) for f, v in res["test_errors_mm"].items() if f.split("-")[1] == s]
        assert exp.number(cells[i]) == pytest.approx(float(np.mean(errs)), rel=5e-3)
    # ground truth is the executed hand: the test hands are where the simulator puts the stored configurations
    from sensorimotor.recorder.world.execute import SimExecutor

    q, hand = np.array(res["test_set"]["q"][:20]), np.array(res["test_set"]["hand"][:20])
    np.testing.assert_allclose(SimExecutor("right").execute(q, motor_set="arm_joints"), hand, atol=1e-9)


def test_ranking_verdicts_follow_the_figures(run, exp):
    res = exp.results(run)
    ps = res["figures"]["per_strategy"]
    det = sorted(STRATEGIES, key=lambda s: -ps[s]["detections_per_s"]["mean"])
    assert res["verdicts"]["detections_ranking_as_thesis"] == (det == ["rw", "irw", "pr"])
    text = (run / "report.md").read_text()
    word = "**met**" if det == ["rw", "irw", "pr"] else "**missed**"
    assert f"- detections ranking as the thesis' (RW > IRW > PR; not a target: reported): {word}" in text
    for f in ("learning_curves.png", "tables_a1_a2.png", "trajectories.png", "replay/replay.rrd"):
        assert (run / f).is_file()


def test_validate_stage_before_the_test_sessions(run, exp):
    import json

    stages = list(json.loads((run / "stages.json").read_text()))
    assert stages.index("record") < stages.index("validate") < stages.index("record-test") < stages.index("dataset")
    res = exp.results(run)
    val = res["validate"]
    assert val["seeds"] == [4060, 4160, 4260]
    assert val["k"] == min(val["rows"], key=lambda r: r["forward_mean_mm"])["k"]
    test_seeds = {s["seed"] for s in res["setup"]["sessions"] if s["file"] in res["setup"]["test_sessions"]}
    assert test_seeds == {4050, 4150, 4250} and not test_seeds & set(val["seeds"])


def test_goal_babbling_against_the_random_strategies(run, exp):
    """Goal joins: own seeds (train set), same duration and count; figures recomputed from the per-session
    values; the report says plainly whether goal wins on forward error."""
    res = exp.results(run)
    g = res["goal"]
    goal_files = [s["file"] for s in g["sessions"]]
    assert [s["seed"] for s in g["sessions"]] == [4300, 4301]
    assert {s["duration"] for s in g["sessions"]} == {60.0}
    test_seeds = {s["seed"] for s in res["setup"]["sessions"] if s["file"] in res["setup"]["test_sessions"]}
    assert not test_seeds & {4300, 4301}
    per = _by_strategy(res)
    for s in (*STRATEGIES, "goal"):
        fs = goal_files if s == "goal" else [v["file"] for v in per[s]]
        vox = [g["coverage"][f] for f in fs]
        assert g["per_strategy"][s]["voxels"]["mean"] == pytest.approx(np.mean(vox), rel=1e-12)
        errs = [(g["errors"][f] if s == "goal" else res["sessions"][f])["error_mean_mm"] for f in fs]
        errs = [e for e in errs if e is not None]
        assert g["per_strategy"][s]["forward_error_mm"]["mean"] == pytest.approx(np.mean(errs), rel=1e-12)
    fwd = {s: p["forward_error_mm"]["mean"] for s, p in g["per_strategy"].items() if p["forward_error_mm"]}
    assert g["goal_wins_forward_error"] == (min(fwd, key=fwd.get) == "goal")
    text = (run / "report.md").read_text()
    assert ("**Goal babbling does not win on forward error**" in text) == (not g["goal_wins_forward_error"])
    cells = exp.report_row(run, "coverage (voxels)")
    assert [exp.number(c.split("±")[0]) for c in cells] == pytest.approx(
        [g["per_strategy"][s]["voxels"]["mean"] for s in (*STRATEGIES, "goal")], rel=5e-3)


def test_goal_coverage_oracle_from_the_dataset(run, exp):
    """Coverage recomputed from the converted markers with DuckDB (not the experiment's code): distinct 1 cm cells."""
    import duckdb

    res = exp.results(run)
    con = duckdb.connect()
    for f in (res["goal"]["sessions"][0]["file"], sorted(res["sessions"])[0]):
        sid = con.execute(f"SELECT session FROM read_parquet('{run}/dataset/ds/sessions.parquet') "
                          "WHERE source_file = ?", [f]).fetchone()[0]
        eff = con.execute(f"SELECT effector FROM read_parquet('{run}/dataset/ds/sessions.parquet') "
                          "WHERE session = ?", [sid]).fetchone()[0]
        files = f"{run}/dataset/ds/markers/session={sid}/*.parquet"
        n = con.execute(f"SELECT count(*) FROM (SELECT DISTINCT floor(xyz[1] / 0.01), floor(xyz[2] / 0.01), "
                        f"floor(xyz[3] / 0.01) FROM read_parquet('{files}') WHERE detected AND marker = ?)",
                        [eff]).fetchone()[0]
        assert n > 0 and res["goal"]["coverage"][f] == n


def test_mean_predictor_baseline_recomputed(run, exp):
    """Oracle: the "no model" forward error is the distance from each held-out hand to the training session's mean
    detected hand, recomputed from the dataset; the verdict and the report's row follow it."""
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    ds = open_dataset(run / "dataset" / "ds")
    ids = session_ids(ds)
    hand = np.array(res["test_set"]["hand"])
    base = res["baseline"]
    for f, row in base["sessions"].items():
        tr = ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{ids[f]}'")
        mine = 1000 * np.linalg.norm(hand - tr.state_next.mean(axis=0), axis=1).mean()
        assert row["baseline_mm"] == pytest.approx(mine, rel=1e-9)
        assert row["model_mm"] == pytest.approx(np.mean(res["test_errors_mm"][f]), rel=1e-9)
    per = base["per_strategy"]
    assert res["verdicts"]["forward_beats_mean_predictor"] == all(
        v["model_mean_mm"] < v["baseline_mean_mm"] for v in per.values())
    row = exp.report_row(run, "RW forward error")
    assert exp.number(row[0]) == pytest.approx(per["rw"]["model_mean_mm"], rel=5e-3)
    assert exp.number(row[1]) == pytest.approx(per["rw"]["baseline_mean_mm"], rel=5e-3)


def test_uniform_coverage_baseline_recomputed(run, exp):
    """Oracle: the uniform draw reproduced from its seed inside the babbling ranges the sessions recorded, each
    session's N counted again from the markers with DuckDB, the baseline's voxels of the first N executed hand
    positions counted as distinct 1 cm cells, three draws executed again; the report's row follows."""
    import json

    import duckdb

    from sensorimotor.recorder.world.execute import SimExecutor

    res = exp.results(run)
    cb = res["coverage_baseline"]
    q, hand = np.array(cb["q"]), np.array(cb["hand"])
    con = duckdb.connect()
    sessions = f"read_parquet('{run}/dataset/ds/sessions.parquet')"
    params = json.loads(con.execute(f"SELECT params FROM {sessions} WHERE source_file = 'right-pr-s4000.mcap'")
                        .fetchone()[0])["babble"]
    assert cb["lower"] == params["lower"] and cb["upper"] == params["upper"]
    assert cb["seed"] == 4990
    assert q.shape == (max(cb["samples"].values()), 4) and hand.shape == (len(q), 3)
    np.testing.assert_array_equal(q, np.random.default_rng(4990).uniform(params["lower"], params["upper"],
                                                                         size=q.shape))
    np.testing.assert_allclose(SimExecutor("right", settle_s=0.0).execute(q[:3], motor_set="arm_joints"), hand[:3],
                               atol=1e-9)
    goal = [s["file"] for s in res["goal"]["sessions"]]
    train = [f for f in res["sessions"] if f not in res["setup"]["test_sessions"]] + goal
    assert set(cb["samples"]) == set(train)
    for f in train:
        sid, eff = con.execute(f"SELECT session, effector FROM {sessions} WHERE source_file = ?", [f]).fetchone()
        n = con.execute(f"SELECT count(*) FROM read_parquet('{run}/dataset/ds/markers/session={sid}/*.parquet') "
                        "WHERE detected AND marker = ?", [eff]).fetchone()[0]
        assert cb["samples"][f] == n > 0
        cells = {tuple(int(c) for c in np.floor(p / 0.01)) for p in hand[:n]}
        assert cb["baseline_voxels"][f] == len(cells)
    for st in (*STRATEGIES, "goal"):
        fs = goal if st == "goal" else [f for f in train if f.split("-")[1] == st]
        v = cb["per_strategy"][st]
        assert v["baseline_mean_voxels"] == pytest.approx(np.mean([cb["baseline_voxels"][f] for f in fs]), rel=1e-12)
        assert v["model_mean_voxels"] == pytest.approx(np.mean([res["goal"]["coverage"][f] for f in fs]), rel=1e-12)
    row = exp.report_row(run, "RW")
    assert row is not None
    rw = [line for line in (run / "report.md").read_text().splitlines() if line.startswith("| RW |")][-1]
    cells = [c.strip() for c in rw.strip("|").split("|")]
    assert exp.number(cells[3]) == pytest.approx(cb["per_strategy"]["rw"]["baseline_mean_voxels"], rel=5e-3)
    assert exp.number(cells[2]) == pytest.approx(cb["per_strategy"]["rw"]["model_mean_voxels"], rel=5e-3)
