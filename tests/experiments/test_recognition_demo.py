"""`experiment run recognition-demo --quick`: accuracies and confusion matrices of every inference tool recomputed
from results.json's per-frame predictions equal the report's; each candidate is its action's pair fed its object's
relation; the likelihood variant recomputed; same seed, same results."""

from __future__ import annotations

import json

import numpy as np
import pytest

NAME = "recognition-demo"
CLASSES4 = ("approach-object_1", "displace-object_1", "approach-object_2", "displace-object_2")
CLASSES6 = CLASSES4 + ("withdraw-object_1", "withdraw-object_2")
LABEL = {"mlp": "MLP", "knn5": "5-NN", "knn11": "11-NN", "knn55": "55-NN"}
THESIS = {"mlp": "89.45 %", "knn5": "61.81 %", "knn11": "63.82 %", "knn55": "64.82 %"}


@pytest.fixture(scope="module")
def run(quick_run):
    return quick_run(NAME)


@pytest.fixture(scope="module")
def ds(run):
    from sensorimotor.datasets import open_dataset

    return open_dataset(run / "dataset" / "ds")


def scored(sessions, labels, key="predicted"):
    pairs = [(a, p) for s in sessions for a, p in zip(s["actual"], s[key]) if a in labels]
    return [a for a, _ in pairs], [p for _, p in pairs]


def percent_rows(actual, pred, labels):
    rows = {}
    for a in labels:
        n = sum(x == a for x in actual)
        if n:
            rows[a] = [100 * sum(x == a and p == b for x, p in zip(actual, pred)) / n for b in labels]
    return rows


def test_accuracy_of_every_tool_recomputed_from_the_per_frame_predictions(run, exp):
    res = exp.results(run)
    assert set(res["runs"]) == set(LABEL)
    for name, label in LABEL.items():
        actual, pred = scored(res["runs"][name]["4-class"]["sessions"], CLASSES4)
        assert len(actual) > 50 and set(pred) <= set(CLASSES4)
        acc = np.mean([a == p for a, p in zip(actual, pred)])
        assert exp.report_row(run, f"accuracy {label}") == [THESIS[name], f"{100 * acc:.2f} %"]
        assert res["figures"]["accuracy"][name] == pytest.approx(acc, abs=1e-12)
        actual6, pred6 = scored(res["runs"][name]["6-class"]["sessions"], CLASSES6)
        assert len(actual6) > len(actual) and set(actual6) - set(actual) <= {"withdraw-object_1", "withdraw-object_2"}
        assert res["figures"]["accuracy_6class"][name] == pytest.approx(
            np.mean([a == p for a, p in zip(actual6, pred6)]), abs=1e-12)
    assert res["verdicts"]["mlp_accuracy"] == bool(res["figures"]["accuracy"]["mlp"] >= 0.95)


def test_mlp_confusion_matrix_recomputed_rows_sum_to_100(run, exp):
    res = exp.results(run)
    actual, pred = scored(res["runs"]["mlp"]["4-class"]["sessions"], CLASSES4)
    rows = percent_rows(actual, pred, CLASSES4)
    assert len(rows) >= 3
    for a in CLASSES4:
        row = exp.report_row(run, a.replace("object_", "obj"))  # the first table: the MLP's
        if a in rows:
            assert row[1:8:2] == [f"{v:.2f} %" for v in rows[a]]
            assert sum(exp.number(c) for c in row[1:8:2]) == pytest.approx(100, abs=0.02)
        else:
            assert row[1:8:2] == ["–"] * 4
        assert row[-1] == f"{sum(x == a for x in actual):,}"
    # thesis Table 4.7 read by actual class
    assert exp.report_row(run, "approach-obj2")[0:8:2] == ["24.45 %", "0.00 %", "73.33 %", "2.22 %"]


def test_candidates_are_each_action_pair_fed_each_objects_relation(run, ds, exp):
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.training import load_pair

    res = exp.results(run)
    s = res["runs"]["mlp"]["6-class"]["sessions"][0]
    sid = session_ids(ds)[s["file"]]
    for obj in ("object_1", "object_2"):
        tr = ds.transitions("hand_object", "hand_velocity", 1, object=obj, where=f"session = '{sid}'")
        tr = tr.select(np.argsort(tr.frame))
        tr = tr.select(np.isin(tr.frame, s["frames"]))
        assert tr.frame.tolist() == s["frames"]
        for action in ("displace", "withdraw"):
            # the same estimators saved for both objects; S* by hand, the Mahalanobis error with its covariance
            pair = load_pair(run / "models" / "mlp" / f"{action}-{obj}")
            assert pair.spec.object == obj
            m = pair.inverse.predict(np.hstack([tr.state_hist[:, 0], tr.state_next]))
            d = pair.forward.predict(np.hstack([tr.state_hist[:, 0], m])) - tr.state_next
            e = np.sqrt(np.einsum("ni,ij,nj->n", d, np.linalg.inv(pair.covariance), d))
            np.testing.assert_allclose(s["errors"][f"{action}-{obj}"], e, rtol=1e-6)
    # the labels are the segments' action and target
    seg = ds.segments.to_pandas()
    seg = seg[seg.session == sid]
    for f, a in zip(s["frames"], s["actual"]):
        hit = seg[(seg.start_frame <= f) & (seg.end_frame > f)]
        assert a == (f"{hit.action.iloc[0]}-{hit.target.iloc[0]}" if len(hit) else "")


def test_winners_and_the_likelihood_variant_recomputed_from_the_stored_errors(run, exp):
    res = exp.results(run)
    w = res["setup"]["window"]
    for name in ("mlp", "knn55"):
        for key, labels in (("4-class", CLASSES4), ("6-class", CLASSES6)):
            sessions = res["runs"][name][key]["sessions"]
            for s in sessions:
                e = np.column_stack([s["errors"][c] for c in s["candidates"]])
                nll = 0.5 * e ** 2 + 0.5 * np.array([s["logdet"][c] for c in s["candidates"]])
                for values, stored in ((e, s["predicted"]), (nll, None)):
                    mine = [s["candidates"][int(np.argmin(values[max(0, i - w + 1): i + 1].mean(axis=0)))]
                            for i in range(len(values))]
                    if stored is not None:
                        assert mine == stored
                    else:
                        s["mine_lik"] = mine
            actual, pred = scored(sessions, labels, "mine_lik")
            acc = np.mean([a == p for a, p in zip(actual, pred)])
            assert res["figures"]["likelihood_accuracy"][name][key] == pytest.approx(acc, abs=1e-12)


def test_test_demonstrations_are_held_out(run, ds, exp):
    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    ses = res["setup"]["sessions"]
    assert {r["seed"] for r in ses["train"]} == {3000, 3001} and {r["seed"] for r in ses["test"]} == {6000}
    ids = session_ids(ds)
    train_ids = {ids[r["file"]] for r in ses["train"]}
    for name in LABEL:
        for c in CLASSES6:
            meta = json.loads((run / "models" / name / c / "pair.json").read_text())
            assert meta["sessions"] and set(meta["sessions"]) <= train_ids
    assert ds.session_row(ids["demo-test-s6000.mcap"])["kind"] == "demo"


def test_same_seed_same_results(run, cli, tmp_path):
    out = tmp_path / "again"
    res = cli("run", NAME, "--quick", "-o", out, "--jobs", "1", "--quiet")
    assert res.exit_code == 0, res.output
    assert (out / "results.json").read_text() == (run / "results.json").read_text()
    assert (out / "report.md").read_text() == (run / "report.md").read_text()


def test_outputs_and_the_replays_competition(run, ds, exp):
    import pyarrow as pa
    from rerun.chunk import RrdReader

    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    for f in ("report.md", "results.json", "run.json", *res["files"]["figures"], res["files"]["replay"]):
        assert (run / f).is_file(), f
    for f in res["files"]["figures"]:
        assert (run / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    s = res["runs"]["mlp"]["4-class"]["sessions"][0]
    reader = RrdReader(str(run / res["files"]["replay"]))
    stores = {r.recording_id: r for r in reader.recordings() if r.kind == "recording"}
    assert set(stores) == {session_ids(ds)[s["file"]]}
    chunks = [c for c in reader.stream(store=next(iter(stores.values())))
              if c.entity_path == "/competition/probability/approach-object_2" and not c.is_static]
    tbl = pa.Table.from_batches([c.to_record_batch() for c in chunks])
    col = next(n for n in tbl.column_names if n.endswith("Scalars:scalars"))
    shown = dict(zip(np.asarray(tbl["frame"]).tolist(), [v[0] for v in tbl[col].to_pylist()]))
    # the replay's probabilities: the normalised inverse raw (unsmoothed) errors of the 4 candidates
    assert sorted(shown) == s["frames"]
    inv = np.column_stack([1 / np.asarray(s["errors"][c]) for c in CLASSES4])
    expected = inv[:, CLASSES4.index("approach-object_2")] / inv.sum(axis=1)
    np.testing.assert_allclose([shown[f] for f in s["frames"]], expected, rtol=1e-5)
