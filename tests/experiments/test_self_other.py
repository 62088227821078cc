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
    assert res["verdicts"]["a_self_advantage"] == bool(nao.mean() < puma.mean() and p < 0.001)
    # every frame of both 3-cycle trajectories with the effector seen, 8 simulated seconds each
    assert 150 < len(nao) <= 201 and 150 < len(puma) <= 201


def test_a_errors_are_the_pairs_own_simulation(run, ds, exp):
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.training import load_pair

    res = exp.results(run)
    pair = load_pair(run / "models" / "a-mlp")
    sid = session_ids(ds)[res["setup"]["sessions"]["tests"]["trajectories"]["puma"]["file"]]
    tr = ds.transitions("hand_xyz", "hand_displacement", 1, where=f"session = '{sid}'")
    tr = tr.select(np.argsort(tr.frame))
    # oracle: S* = forward(S(t-1), inverse(S(t-1), S(t))) computed here, then the distance in mm
    m = pair.inverse.predict(np.hstack([tr.state_hist[:, 0], tr.state_next]))
    s = pair.forward.predict(np.hstack([tr.state_hist[:, 0], m]))
    np.testing.assert_allclose(1000 * np.linalg.norm(s - tr.state_next, axis=1), res["a"]["errors_mm"]["a-mlp"]["puma"],
                               rtol=1e-9)
    assert res["a"]["frames"]["puma"] == tr.frame.tolist()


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
        assert ours[:4] in (["0.000612", "0.00123", "4.4365E-225", "0.50"], ["0.00578", "0.000589", "0", "0.10"])
    ok = sum(c["own_other"] < 1 and c["p"] < 0.001 for c in b["cells"])
    assert exp.report_row(run, "cells with the self-advantage at p < 0.001") == ["18 of 18", f"{ok} of 18"]
    assert res["verdicts"]["b_self_advantage_all_cells"] == (ok == 18)
    misses = sum(c["own_other"] > 0.5 for c in b["cells"])
    assert exp.report_row(run, "cells missing a 2× own/other margin") == ["5 of 18", f"{misses} of 18"]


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
        assert exp.number(exp.report_row(run, config)[0]) == pytest.approx(100 * acc, abs=0.05)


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
