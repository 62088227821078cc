"""`experiment run self-other --quick`: every figure recomputed from results.json (and the dataset) equals the report's."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

NAME = "self-other"


@pytest.fixture(scope="module")
def run(quick_run):
    return quick_run(NAME)


@pytest.fixture(scope="module")
def ds(run):
    from sensorimotor.datasets import open_dataset

    return open_dataset(run / "dataset" / "ds")


def test_a_t_statistic_recomputed_with_scipy(run, exp):
    res = exp.results(run)
    a = res["a"]
    nao, puma = np.array(a["errors_mm"]["a-mlp"]["nao"]), np.array(a["errors_mm"]["a-mlp"]["puma"])
    t, p = stats.ttest_ind(nao, puma)
    shown = res["a"]["tests"]["a-mlp"]["nao"]
    assert shown["t"] == pytest.approx(t, rel=1e-9) and shown["p"] == pytest.approx(p, rel=1e-9)
    assert shown["df"] == len(nao) + len(puma) - 2
    thesis, ours = exp.report_row(run, "t (df)")
    assert thesis == "4.55 (563)"
    assert ours == f"{t:.2f} ({len(nao) + len(puma) - 2})"
    assert exp.number(exp.report_row(run, "mean prediction error, Nao (mm)")[1]) == pytest.approx(nao.mean(), rel=5e-3)
    # the old posing is the negative control: reported, no longer a verdict
    assert res["figures"]["a"]["self_advantage"] == bool(nao.mean() < puma.mean() and p < 0.001)
    assert "a_self_advantage" not in res["verdicts"]
    # every frame of both 3-cycle trajectories with the effector seen, 8 simulated seconds each
    assert 150 < len(nao) <= 201 and 150 < len(puma) <= 201


def test_report_has_no_unfilled_fields(run):
    import re

    text = (run / "report.md").read_text()
    assert re.search(r"\{\w", text) is None  # a missing f-prefix leaves "{name}" in the text
    assert "(4 rad/s instead of the recorder's 1 rad/s)" in text


def test_a_errors_are_the_pairs_own_simulation(run, ds, exp):
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.training import load_pair

    res = exp.results(run)
    sid = session_ids(ds)[res["setup"]["sessions"]["tests"]["trajectories"]["puma"]["file"]]
    tr = ds.transitions("hand_xyz", "hand_displacement", 1, where=f"session = '{sid}'")
    tr = tr.select(np.argsort(tr.frame))
    for name, motor_dim in (("a-mlp", 3), ("a-mlp-joint", 4)):  # M = hand displacement; joint displacement (4.3.3)
        pair = load_pair(run / "models" / name)
        # oracle: S* = forward(S(t-1), inverse(S(t-1), S(t))) computed here, then the distance in mm
        m = pair.inverse.predict(np.hstack([tr.state_hist[:, 0], tr.state_next]))
        assert m.shape == (len(tr), motor_dim)
        s = pair.forward.predict(np.hstack([tr.state_hist[:, 0], m]))
        np.testing.assert_allclose(1000 * np.linalg.norm(s - tr.state_next, axis=1),
                                   res["a"]["errors_mm"][name]["puma"], rtol=1e-9)
    assert res["a"]["frames"]["puma"] == tr.frame.tolist()
    joint = next(x for x in res["setup"]["trained"] if x["name"] == "a-mlp-joint")
    assert (joint["topology_inverse"], joint["topology_forward"]) == ("6-10-4", "7-10-3")


def test_b_cells_recomputed_from_the_per_frame_errors(run, exp):
    res = exp.results(run)
    b = res["b"]
    cells = {(c["config"], c["trajectory"]): c for c in b["cells"]}
    assert len(cells) == 18
    for traj in b["trajectories"]:
        for config in ("A", "B", "C"):
            e = traj["errors"][config]
            robot, teacher = np.array(e["robot"]), np.array(e["teacher"])
            assert len(robot) == len(teacher) == len(traj["frames"]) == 80
            cell = cells[(config, traj["label"])]
            t, p = stats.ttest_ind(robot, teacher)
            assert cell["t"] == pytest.approx(t, rel=1e-9) and cell["p"] == pytest.approx(p, rel=1e-9, abs=1e-300)
            own, other = (robot, teacher) if traj["mover"] == "robot" else (teacher, robot)
            assert cell["own_other"] == pytest.approx(own.mean() / other.mean(), rel=1e-12)
    # the report's table rows are these cells
    for table_row in ("robot trajectory 1", "teacher trajectory 3"):
        ours = exp.report_row(run, table_row)  # the first table: configuration A
        cell = cells[("A", table_row)]
        assert ours[4:] == [f"{cell['mean_robot']:.3g}", f"{cell['mean_teacher']:.3g}",
                            f"{cell['t']:.1f} ({cell['df']})", ours[7], f"{cell['own_other']:.3f}"]
        assert ours[:4] in (["0.000612323", "0.001230746", "4.4365E-225", "0.498"],
                            ["0.005777802", "0.000589336", "0", "0.102"])
    ok = sum(c["own_other"] < 1 and c["p"] < 0.001 for c in b["cells"])
    assert exp.report_row(run, "cells with the self-advantage at p < 0.001") == ["18 of 18", f"{ok} of 18"]
    assert res["verdicts"]["b_self_advantage_all_cells"] == (ok == 18)
    misses = sum(c["own_other"] > 0.5 for c in b["cells"])
    assert exp.report_row(run, "cells missing a 2× own/other margin") == ["5 of 18", f"{misses} of 18"]
    worst = max(b["cells"], key=lambda c: c["own_other"])
    assert exp.report_row(run, "largest own/other") == [
        "0.737 (C, robot trajectory 2)", f"{worst['own_other']:.3f} ({worst['config']}, {worst['trajectory']})"]


def test_window_accuracy_recomputed_by_brute_force(run, exp):
    res = exp.results(run)
    b = res["b"]
    w = b["window_frames"]
    assert w == 25
    for config in ("A", "B", "C"):
        right = []
        for traj in b["trajectories"]:
            f = np.array(traj["frames"])
            e = {m: np.array(traj["errors"][config][m]) for m in ("robot", "teacher")}
            mine = []
            for end in f[f >= f[0] + w - 1]:
                inside = (f > end - w) & (f <= end)
                mine.append("robot" if e["robot"][inside].mean() <= e["teacher"][inside].mean() else "teacher")
            stored = next(r for r in b["windows"][config] if r["trajectory"] == traj["label"])
            assert stored["predicted"] == mine
            right += [p == traj["mover"] for p in mine]
        acc = float(np.mean(right))
        assert b["window_accuracy"][config]["overall"] == pytest.approx(acc, abs=1e-12)
        row = exp.report_row(run, config)
        assert exp.number(row[0]) == pytest.approx(100 * acc, abs=0.05)
        per = [np.mean([p == r["mover"] for p in r["predicted"]]) for r in b["windows"][config]]
        assert row[2] == f"{sum(x > 0.5 for x in per)} of 6"


def test_test_trajectories_are_held_out_and_their_frames_seen(run, ds, exp):
    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    ses = res["setup"]["sessions"]
    train_seeds = {r["seed"] for m in ("robot", "teacher") for r in ses[m]}
    test_seeds = {r["seed"] for m in ("robot", "teacher") for r in ses["tests"][m]}
    assert train_seeds.isdisjoint(test_seeds) and len(test_seeds) == 6
    ids = session_ids(ds)
    kinds = dict(zip(ds.sessions.column("session").to_pylist(), ds.sessions.column("kind").to_pylist()))
    test_ids = {ids[t["file"]] for t in res["b"]["trajectories"]}
    assert sorted(kinds[i] for i in test_ids) == ["babble"] * 3 + ["teach"] * 3
    for m in ("robot", "teacher", "a-mlp"):
        name = f"{m}-A" if m != "a-mlp" else m
        used = set(json.loads((run / "models" / name / "pair.json").read_text())["sessions"])
        assert used and used.isdisjoint(test_ids | {ids[r["file"]] for r in ses["tests"]["trajectories"].values()})
    # oracle from the markers table: each test frame and the 4 before it show the effector; they are the first 80
    for traj in res["b"]["trajectories"]:
        sid = ids[traj["file"]]
        eff = ds.session_row(sid)["effector"]
        mk = ds.markers(sid, eff).to_pandas().sort_values("frame")
        seen = set(mk.frame[mk.detected].tolist())
        ok = [f for f in sorted(seen) if all(f - i in seen for i in range(1, 5))]
        assert traj["frames"] == ok[:80]


def test_outputs_and_replays(run, ds, exp):
    import pyarrow as pa
    from rerun.chunk import RrdReader

    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    for f in ("report.md", "results.json", "run.json", *res["files"]["figures"], res["files"]["replay"],
              res["files"]["replay_a"]):
        assert (run / f).is_file(), f
    for f in res["files"]["figures"]:
        assert (run / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ids = session_ids(ds)
    reader = RrdReader(str(run / res["files"]["replay"]))
    stores = {r.recording_id: r for r in reader.recordings() if r.kind == "recording"}
    teacher = next(t for t in res["b"]["trajectories"] if t["mover"] == "teacher")
    assert set(stores) == {ids[res["b"]["trajectories"][0]["file"]], ids[teacher["file"]]}
    # the competition probabilities in the replay are the normalised inverse errors of results.json
    chunks = [c for c in reader.stream(store=stores[ids[teacher["file"]]])
              if c.entity_path == "/competition/probability/robot-A" and not c.is_static]
    tbl = pa.Table.from_batches([c.to_record_batch() for c in chunks])
    col = next(n for n in tbl.column_names if n.endswith("Scalars:scalars"))
    shown = dict(zip(np.asarray(tbl["frame"]).tolist(), [v[0] for v in tbl[col].to_pylist()]))
    e = teacher["errors"]["A"]
    for f, er, et in zip(teacher["frames"], e["robot"], e["teacher"]):
        assert shown[f] == pytest.approx((1 / er) / (1 / er + 1 / et), rel=1e-5)
    reader_a = RrdReader(str(run / res["files"]["replay_a"]))
    for r in reader_a.recordings():
        if r.kind == "recording":
            assert any(c.entity_path.startswith("/overlays/a-mlp") for c in reader_a.stream(store=r))


def test_resume_reuses_every_stage(run, cli):
    before = (run / "results.json").read_text()
    res = cli("run", NAME, "--quick", "-o", run, "--resume", "--quiet")
    assert res.exit_code == 0, res.output
    runs = json.loads((run / "run.json").read_text())["runs"]
    assert len(runs) >= 2 and not any(s["reused"] for s in runs[0]["stages"])
    assert runs[-1]["resume"] and runs[-1]["stages"] and all(s["reused"] for s in runs[-1]["stages"])
    assert (run / "results.json").read_text() == before


def test_validate_stage_runs_before_any_test_trajectory(run):
    stages = list(json.loads((run / "stages.json").read_text()))
    assert stages.index("validate") < stages.index("record-tests") < stages.index("dataset")
    # the test recordings' key depends on the validate stage's: the stage keys prove the order
    res = json.loads((run / "results.json").read_text())
    val = res["validate"]
    assert set(val["seeds"]).isdisjoint(s for m in ("robot", "teacher") for s in
                                        [r["seed"] for r in res["setup"]["sessions"]["tests"][m]])
    assert val["criterion"]["a"] and val["hypotheses"]["a"]


def test_one_step_and_baselines_recomputed_from_the_positions(run, ds, exp):
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.experiments.stats import strokes
    from sensorimotor.training import load_pair

    res = exp.results(run)
    a = res["a"]
    ids = session_ids(ds)
    for label in ("nao", "puma-matched"):
        f = res["setup"]["sessions"]["tests"]["trajectories"][label]["file"]
        tr = ds.transitions("hand_xyz", "hand_displacement", 2, where=f"session = '{ids[f]}'")
        tr = tr.select(np.argsort(tr.frame))
        s2, s1, s0 = tr.state_hist[:, 0], tr.state_hist[:, 1], tr.state_next
        assert a["strokes"][label] == strokes(s0[:, 0]).tolist()  # the units: reversals along x
        np.testing.assert_allclose(a["baselines_mm"]["no_motion"][label], 1000 * np.linalg.norm(s0 - s1, axis=1),
                                   rtol=1e-9)
        np.testing.assert_allclose(a["baselines_mm"]["constant_velocity"][label],
                                   1000 * np.linalg.norm(s0 - (s1 + (s1 - s2)), axis=1), rtol=1e-9)
        # the pair by hand: the inverse on (S(t-2), S(t-1)) gives the last displacement, the forward model adds
        # it to S(t-1)
        pair = load_pair(run / "models" / "a-mlp")
        m = pair.inverse.predict(np.hstack([s2, s1]))
        pred = pair.forward.predict(np.hstack([s1, m]))
        np.testing.assert_allclose(a["one_step_mm"]["a-mlp"][label], 1000 * np.linalg.norm(pred - s0, axis=1),
                                   rtol=1e-6)


def test_a_bootstrap_interval_recomputed_with_its_seed(run, exp):
    res = exp.results(run)
    a, au = res["a"], res["a_units"]
    key = "one-step a-mlp − constant velocity"
    per = {lab: np.array(a["one_step_mm"]["a-mlp"][lab]) - np.array(a["baselines_mm"]["constant_velocity"][lab])
           for lab in ("nao", "puma-matched")}
    means = {}
    for lab, e in per.items():
        ids = np.array(a["strokes"][lab])
        means[lab] = np.array([e[ids == k].mean() for k in np.unique(ids[ids >= 0])])
    np.testing.assert_allclose(au[key]["nao_strokes_mm"], means["nao"], rtol=1e-9)
    np.testing.assert_allclose(au[key]["other_strokes_mm"], means["puma-matched"], rtol=1e-9)
    # the interval by hand: the same generator draws, in the order a_units makes them
    rng = np.random.default_rng([0, 18])
    for name in au:
        x, y = np.array(au[name]["nao_strokes_mm"]), np.array(au[name]["other_strokes_mm"])
        boots = x[rng.integers(0, len(x), (2000, len(x)))].mean(axis=1) - \
            y[rng.integers(0, len(y), (2000, len(y)))].mean(axis=1)
        if name == key:
            lo, hi = np.percentile(boots, [2.5, 97.5])
            assert au[key]["diff"]["low"] == pytest.approx(lo) and au[key]["diff"]["high"] == pytest.approx(hi)
    assert res["verdicts"]["a_one_step_self_advantage"] == (au[key]["diff"]["high"] < 0)


def test_b_holm_recomputed_over_the_18_cells(run, exp):
    res = exp.results(run)
    cells = res["b_units"]["cells"]
    assert len(cells) == 18
    p = np.array([c["p_blocks"] for c in cells])
    order = np.argsort(p, kind="stable")
    adj = np.minimum(1, np.maximum.accumulate((18 - np.arange(18)) * p[order]))
    back = np.empty(18)
    back[order] = adj
    np.testing.assert_allclose([c["p_blocks_holm"] for c in cells], back, rtol=1e-12)
    # one cell's block p-value by scipy, from the per-frame errors
    b = res["b"]
    traj = b["trajectories"][0]
    frames = np.array(traj["frames"])
    block = (frames - frames[0]) // res["b_units"]["block_frames"]
    own = np.array([np.mean(np.array(traj["errors"]["A"]["robot"])[block == k]) for k in np.unique(block)])
    other = np.array([np.mean(np.array(traj["errors"]["A"]["teacher"])[block == k]) for k in np.unique(block)])
    assert cells[0]["p_blocks"] == pytest.approx(stats.ttest_rel(other, own).pvalue, rel=1e-9)
    assert cells[0]["mean_diff"] == pytest.approx((other - own).mean(), rel=1e-9)
    assert res["verdicts"]["b_units_all_cells_holm"] == all(c["self_advantage"] for c in cells)


def test_no_import_cycle_between_self_other_and_its_report():
    import ast
    from pathlib import Path

    import sensorimotor.experiments as pkg

    root = Path(pkg.__file__).parent

    def imports(name):
        tree = ast.parse((root / f"{name}.py").read_text())
        top = {id(n) for n in tree.body}
        out = []
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                mods = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
                out += [(m, id(node) in top) for m in mods]
        return out

    report = [m for m, _ in imports("self_other_report")]
    assert "sensorimotor.experiments.self_other" not in report
    assert "sensorimotor.experiments.self_other_config" in report
    # self_other imports its report at module level only, never inside a function
    uses = [(m, top) for m, top in imports("self_other") if m.endswith("self_other_report")]
    assert uses and all(top for _, top in uses)


def _raw_steps_mm(ds, sid):
    """(n,) steps (mm per frame) of a session's effector between consecutive frames, from the markers table's true
    positions themselves (not the feature sets, not the generator's parameters)."""
    eff = ds.session_row(sid)["effector"]
    mk = ds.markers(sid, eff).to_pandas().sort_values("frame")
    xyz, frame = np.stack(mk.xyz_true.to_numpy()), mk.frame.to_numpy()
    ok = np.diff(frame) == 1
    return 1000 * np.linalg.norm(np.diff(xyz, axis=0), axis=1)[ok]


def test_matched_puma_has_the_naos_mean_and_peak_speed(run, ds, exp):
    """Oracle: the speeds of the test trajectories recomputed from the dataset's marker rows; the PUMA matched on
    the validation seed moves at the Nao's mean and peak (p99) speed, while the unmatched PUMA does not."""
    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    ids = session_ids(ds)
    trajs = res["setup"]["sessions"]["tests"]["trajectories"]
    sp = {}
    for label in ("nao", "puma", "puma-matched"):
        step = _raw_steps_mm(ds, ids[trajs[label]["file"]])
        moving = step[step > 0.2]
        sp[label] = (moving.mean(), np.percentile(moving, 99))
    for i in (0, 1):  # mean, peak
        assert sp["puma-matched"][i] == pytest.approx(sp["nao"][i], rel=0.15), sp
    # only the profile differs: the matched PUMA's peak/mean ratio is the Nao's, the constant-velocity PUMA's is ~1
    assert sp["puma"][1] / sp["puma"][0] < 1.15 < sp["nao"][1] / sp["nao"][0]
    val = res["validate"]
    assert val["matched"] == {k: next(r for r in val["matching"] if r["mismatch"] == val["matched_mismatch"])[k]
                              for k in ("puma_move", "puma_ramp")}
    assert val["matched_mismatch"] == min(r["mismatch"] for r in val["matching"])


def test_efference_copy_recomputed_from_the_frames_and_the_forward_model(run, ds, exp):
    """Oracle: the robot's own command is its arm's joint displacement read from the frames table; the
    comparator's errors are the forward model's prediction from it, against the seen effector."""
    from sensorimotor.datasets.dataset import fsl_to_numpy
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.recorder.log.schemas import NAO_JOINTS
    from sensorimotor.training import load_pair

    res = exp.results(run)
    ec = res["a_efference"]
    ids = session_ids(ds)
    pair = load_pair(run / "models" / ec["pair"])
    arm = [NAO_JOINTS.index("L" + j) for j in ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll")]
    for label in ("nao", "puma-matched"):
        sid = ids[res["setup"]["sessions"]["tests"]["trajectories"][label]["file"]]
        f = ds.frames(sid, ["frame", "joint_position"]).sort_by("frame")
        q = fsl_to_numpy(f.column("joint_position"), len(NAO_JOINTS))[:, arm]
        qframe = f.column("frame").to_numpy()
        eff = ds.session_row(sid)["effector"]
        mk = ds.markers(sid, eff).to_pandas().sort_values("frame")
        mk = mk[mk.detected]
        pos = dict(zip(mk.frame.tolist(), np.stack(mk.xyz.to_numpy())))
        rows = [(t, pos[t - 1], q[i] - q[i - 1], pos[t]) for i, t in enumerate(qframe)
                if i and t - 1 in pos and t in pos and qframe[i - 1] == t - 1]
        assert [r[0] for r in rows] == ec["frames"][label]
        prev, m, nxt = (np.array([r[k] for r in rows]) for k in (1, 2, 3))
        q0 = np.array([q[i - 1] for i, t in enumerate(qframe) if t in set(ec["frames"][label])])
        # the displacement the command causes through the body map, added to the last seen position
        pred = prev + pair.forward.predict(q0 + m) - pair.forward.predict(q0)
        np.testing.assert_allclose(ec["errors_mm"][label], 1000 * np.linalg.norm(pred - nxt, axis=1), rtol=1e-6)
        np.testing.assert_allclose(ec["no_motion_mm"][label], 1000 * np.linalg.norm(prev - nxt, axis=1), rtol=1e-9)
        if label.startswith("puma"):  # the Nao sent no arm command while the PUMA moved
            assert np.abs(m).sum(axis=1).mean() < 0.1 * ec["command_rad"]["nao"]
    eu = res["a_efference_units"]["comparator"]
    assert res["verdicts"]["a_efference_self_advantage"] == (eu["diff"]["high"] < 0)
    assert res["validate"]["criterion"]["a_efference"] and res["validate"]["hypotheses"]["a_efference"]
    # the hypotheses are in the report before any test number
    text = (run / "report.md").read_text()
    assert text.index("Hypothesis (a_efference)") < text.index("## (a) Nao vs PUMA") < text.index("efference copy:")


def test_b_baselines_recomputed_from_the_states(run, ds, exp):
    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    b = res["b"]
    ids = session_ids(ds)
    cells = {(c["config"], c["trajectory"]): c for c in b["cells"]}
    for traj in b["trajectories"]:
        tr = ds.transitions("hand_xyz+arm_joints", "joint_velocity", 2, where=f"session = '{ids[traj['file']]}'")
        tr = tr.select(np.isin(tr.frame, traj["frames"]))
        tr = tr.select(np.argsort(tr.frame))
        s2, s1, s0 = tr.state_hist[:, 0], tr.state_hist[:, 1], tr.state_next
        nm, cv = np.linalg.norm(s0 - s1, axis=1).mean(), np.linalg.norm(s0 - 2 * s1 + s2, axis=1).mean()
        for c in ("A", "B", "C"):
            cell = cells[(c, traj["label"])]
            assert cell["mean_no_motion"] == pytest.approx(nm, rel=1e-9)
            assert cell["mean_constant_velocity"] == pytest.approx(cv, rel=1e-9)
            own = np.mean(traj["errors"][c][traj["mover"]])
            assert cell["own_beats_baselines"] == bool(own < min(nm, cv))
    won = sum(c["own_beats_baselines"] for c in b["cells"])
    assert res["verdicts"]["b_own_beats_baselines_all_cells"] == (won == 18)
    assert f"{won} of 18" in (run / "report.md").read_text().split("own pair's error below both baselines")[1][:80]


def test_test_trajectories_are_recorded_only_after_the_validate_stage(run, cli, tmp_path, monkeypatch):
    """Resume a copy without the validate stage (the first) and what follows it: every recording and conversion
    of a test-seed file must find the validate stage's key already in stages.json; a validation file before it."""
    import shutil

    from sensorimotor.experiments import recording, sessions

    out = tmp_path / "again"
    shutil.copytree(run, out)
    stages = json.loads((out / "stages.json").read_text())
    assert list(stages)[0] == "validate"
    (out / "stages.json").write_text("{}")
    events = []

    def validated():
        return "validate" in json.loads((out / "stages.json").read_text())

    real = {"configs": recording.record_configs, "each": recording.record_each, "convert": sessions.convert_sessions}

    def record(run_, items, *a, **k):
        events.extend((p.name, validated()) for _, p in items)
        return real["configs"](run_, items, *a, **k)

    def each(run_, folder, make, *, label, seeds, **k):
        events.extend((f"{label}-s{s}", validated()) for s in seeds)
        return real["each"](run_, folder, make, label=label, seeds=seeds, **k)

    def convert(run_, files, *a, **k):
        events.extend((f"convert:{p.name}", validated()) for p in files)
        return real["convert"](run_, files, *a, **k)

    monkeypatch.setattr(recording, "record_configs", record)
    monkeypatch.setattr(recording, "record_each", each)
    monkeypatch.setattr(sessions, "convert_sessions", convert)
    res = cli("run", NAME, "--quick", "-o", out, "--jobs", "1", "--quiet", "--resume")
    assert res.exit_code == 0, res.output
    tests = json.loads((run / "results.json").read_text())["setup"]["sessions"]["tests"]
    test_seeds = {r["seed"] for m in ("robot", "teacher") for r in tests[m]} | \
        {r["seed"] for r in tests["trajectories"].values()}
    uses = [(name, ok) for name, ok in events if any(f"-s{s}" in name for s in test_seeds)]
    assert len(uses) >= 2 * 7 and all(ok for _, ok in uses), uses
    assert any(not ok for name, ok in events if "validate-" in name)
    assert (out / "results.json").read_text() == (run / "results.json").read_text()


def test_models_stage_builds_each_training_set_once_and_saves_what_fit_saves(run, tmp_path):
    """`self_other_train.fit_pairs` (shared training sets, largest pair first) against the plain way, each pair
    built from its own training set by `ModelPair.fit` and `save_pair`: the same skops files byte for byte, the
    infos in the pairs' order, one load per distinct training set."""
    import warnings
    from dataclasses import replace

    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments import self_other_train as T
    from sensorimotor.experiments.self_other_config import A_SETS, B_SETS, config
    from sensorimotor.training import ModelPair, save_pair

    cfg = config(quick=True)
    ds_path = run / "dataset" / "ds"
    robot = tuple(json.loads((run / "stages.json").read_text())["record-robot"]["value"][i]["file"]
                  for i in range(2))
    mlp = replace(cfg.mlp, hidden_layer_size=5, max_iter=8)
    pairs = [(str(ds_path), "knn", *A_SETS, 1, robot, 300, None, "knn", cfg.a_knn, "euclidean", 0),
             (str(ds_path), "b-mlp", *B_SETS, 2, robot, 300, 4, "mlp", mlp, "euclidean", 0),
             (str(ds_path), "mlp-seed3", *A_SETS, 1, robot, 300, None, "mlp", mlp, "euclidean", 3)]
    pairs = [(*p, str(tmp_path / "new" / p[1])) for p in pairs]

    class SerialRun:
        def __init__(self):
            self.calls = []

        def map(self, fn, items, description, info=None):
            self.calls.append((fn.__name__, len(items)))
            return [fn(i) for i in items]

    r = SerialRun()
    infos = T.fit_pairs(r, pairs)
    assert r.calls == [("_load", 2), ("_train", 3)]  # knn and mlp-seed3 share one training set
    assert [i["name"] for i in infos] == ["knn", "b-mlp", "mlp-seed3"]
    assert [i.get("epochs_forward") for i in infos][1:] == [8, 8] and infos[0]["k"] == cfg.a_knn.n_neighbors
    ds = open_dataset(ds_path)
    for _, name, state, motor, history, files, samples, align, backend, params, error, seed, _ in pairs:
        tr = T.training_set(ds, state, motor, history, list(files), samples, align)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # 8 epochs do not converge
            pair = ModelPair.fit(tr, backend=backend, params=params, error=error, name=name, random_state=seed)
        pair.info.update(dataset=ds.fingerprint, sessions=sorted(set(tr.session.tolist())), samples=samples,
                         where=T._where(ds, list(files)))
        save_pair(pair, tmp_path / "old" / name)
        for f in ("forward.skops", "inverse.skops", "pair.json"):
            assert (tmp_path / "old" / name / f).read_bytes() == (tmp_path / "new" / name / f).read_bytes(), f
