"""`experiment run recognition-self --quick`: accuracy, confusion matrix, winners and early table recomputed from
results.json's per-frame values equal the report's; the errors are the pairs' own Mahalanobis simulation."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.distance import mahalanobis

NAME = "recognition-self"
ACTIONS = ("approach", "displace", "withdraw")


@pytest.fixture(scope="module")
def run(quick_run):
    return quick_run(NAME)


@pytest.fixture(scope="module")
def ds(run):
    from sensorimotor.datasets import open_dataset

    return open_dataset(run / "dataset" / "ds")


def scored(res, labels):
    actual = [a for s in res["sessions"] for a in s["actual"]]
    pred = [p for s in res["sessions"] for p in s["predicted"]]
    keep = [a in labels for a in actual]
    return [a for a, k in zip(actual, keep) if k], [p for p, k in zip(pred, keep) if k]


def test_accuracy_and_confusion_recomputed_from_the_per_frame_predictions(run, exp):
    res = exp.results(run)
    actual, pred = scored(res, ACTIONS)
    assert len(actual) > 500 and set(actual) == set(ACTIONS)
    acc = np.mean([a == p for a, p in zip(actual, pred)])
    assert exp.report_row(run, "accuracy") == ["78.40 %", f"{100 * acc:.2f} %"]
    assert res["figures"]["accuracy"] == pytest.approx(acc, abs=1e-12)
    assert res["verdicts"]["accuracy"] == bool(acc >= 0.9)
    for a in ACTIONS:
        row = exp.report_row(run, a)
        n = sum(x == a for x in actual)
        ours = [100 * sum(x == a and p == b for x, p in zip(actual, pred)) / n for b in ACTIONS]
        assert row[1::2][:3] == [f"{v:.2f} %" for v in ours]
        assert sum(exp.number(c) for c in row[1::2][:3]) == pytest.approx(100, abs=0.02)
        assert row[-1] == f"{n:,}"
    # the thesis' Table 4.5, read by actual class, rows summing to 100
    assert exp.report_row(run, "withdraw")[0::2][:3] == ["27.26 %", "0.00 %", "72.74 %"]


def test_winners_are_the_least_trailing_mean_error(run, exp):
    res = exp.results(run)
    w = res["setup"]["window"]
    assert w == 3
    for s in res["sessions"]:
        e = np.column_stack([s["errors"][c] for c in s["candidates"]])
        assert s["candidates"] == list(ACTIONS) and e.shape[0] == len(s["frames"]) == len(s["predicted"])
        mine = [s["candidates"][int(np.argmin(e[max(0, i - w + 1): i + 1].mean(axis=0)))] for i in range(len(e))]
        assert mine == s["predicted"]


def test_errors_are_mahalanobis_in_units_of_the_training_residuals(run, ds, exp):
    from sensorimotor.experiments.recognition import training_set
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.training import load_pair

    res = exp.results(run)
    s = res["sessions"][0]
    sid = session_ids(ds)[s["file"]]
    files = [r["file"] for r in res["setup"]["sessions"]["train"]]
    tr = ds.transitions("hand_object_d+arm_joints", "joint_displacement", 1, object="object_1",
                        where=f"session = '{sid}'")
    tr = tr.select(np.argsort(tr.frame))
    tr = tr.select(np.isin(tr.frame, s["frames"]))
    assert tr.frame.tolist() == s["frames"]
    moving = np.abs(tr.motor_prev).max(axis=1) >= 0.002
    assert s["moving"] == moving.tolist()
    for a in ("approach", "withdraw"):
        pair = load_pair(run / "models" / a)
        # oracle: the residual covariance from the pair's training transitions, S* by hand, scipy's distance
        train = training_set(ds, "hand_object_d+arm_joints", "joint_displacement", a, ["object_1"], files, 400,
                             by_target=False)
        def sim(t):
            m = pair.inverse.predict(np.hstack([t.state_hist[:, 0], t.state_next]))
            return pair.forward.predict(np.hstack([t.state_hist[:, 0], m]))
        cov = np.cov(sim(train) - train.state_next, rowvar=False)
        np.testing.assert_allclose(pair.covariance, cov, rtol=1e-9, atol=1e-15)
        VI = np.linalg.inv(cov)
        expected = [mahalanobis(p, t, VI) for p, t in zip(sim(tr), tr.state_next)]
        np.testing.assert_allclose(s["errors"][a], expected, rtol=1e-6)


def test_early_table_recomputed_from_the_frames_since_the_segment_began(run, exp):
    res = exp.results(run)
    fps = res["setup"]["fps"]
    assert fps == 25
    since = np.array([x for s in res["sessions"] for x, a in zip(s["since"], s["actual"]) if a in ACTIONS])
    actual, pred = scored(res, ACTIONS)
    right = np.array([a == p for a, p in zip(actual, pred)])
    sel = (since / fps >= 0.2) & (since / fps < 0.4)
    assert exp.report_row(run, "0.2–0.4 s") == [f"{sel.sum():,}", f"{100 * right[sel].mean():.1f} %"]
    assert sum(e["frames"] for e in res["figures"]["early"]) == len(actual)
    moving = np.array([m for s in res["sessions"] for m, a in zip(s["moving"], s["actual"]) if a in ACTIONS])
    assert 0 < moving.sum() < len(moving)
    assert exp.report_row(run, "accuracy where the arm moves") == [f"{moving.sum():,} frames",
                                                                   f"{100 * right[moving].mean():.2f} %"]
    assert exp.report_row(run, "accuracy where the arm is at rest") == [f"{(~moving).sum():,} frames",
                                                                        f"{100 * right[~moving].mean():.2f} %"]


def test_test_sessions_are_held_out(run, ds, exp):
    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    ses = res["setup"]["sessions"]
    train, test = {r["seed"] for r in ses["train"]}, {r["seed"] for r in ses["test"]}
    assert train == {1000, 1001} and test == {5000}
    ids = session_ids(ds)
    for s in res["sessions"]:
        row = ds.session_row(ids[s["file"]])
        assert row["kind"] == "explore" and s["file"] == "explore-test-s5000.mcap"
    train_ids = {ids[f"explore-train-s{s}.mcap"] for s in train}
    for a in ACTIONS:
        meta = json.loads((run / "models" / a / "pair.json").read_text())
        assert meta["sessions"] and set(meta["sessions"]) <= train_ids
        assert ids["explore-test-s5000.mcap"] not in json.dumps(meta)


def test_training_is_deterministic(run, tmp_path):
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments import recognition_self as S
    from sensorimotor.experiments.recognition import train_pair
    from sensorimotor.training import load_pair

    cfg = S.config(quick=True)
    files = [f"explore-train-s{s}.mcap" for s in (1000, 1001)]
    mlp = {**cfg.mlp, "hidden_layer_size": cfg.hidden}
    train_pair((str(run / "dataset" / "ds"), "displace", S.STATE, S.MOTOR, ["object_1"], False, files, 400, "mlp",
                mlp, 0, {"object_1": str(tmp_path / "d")}, {"object_1": "displace"}))
    again, stored = load_pair(tmp_path / "d"), load_pair(run / "models" / "displace")
    tr = open_dataset(run / "dataset" / "ds").transitions(S.STATE, S.MOTOR, 1, object="object_1")
    np.testing.assert_array_equal(again.simulate_transitions(tr).error, stored.simulate_transitions(tr).error)
