"""`experiment run recognition-demo --quick`: accuracies and confusion matrices of every inference tool recomputed
from results.json's per-frame predictions equal the report's; each candidate is its action's pair fed its object's
relation; the chosen rules' winners, the Mahalanobis rule beside, the validate stage's choices, the baselines and a
bootstrap interval recomputed; the seed sets disjoint; same seed, same results."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _hmm_oracle import oracle_matrix, oracle_winners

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


@pytest.fixture(scope="module")
def ds_test(run):
    from sensorimotor.datasets import open_dataset

    return open_dataset(run / "dataset-test" / "ds")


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
    best = res["figures"]["best"]
    assert res["verdicts"]["best_accuracy"] == bool(res["figures"]["accuracy"][best] >= 0.92)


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


def test_candidates_are_each_action_pair_fed_each_objects_relation(run, ds, ds_test, exp):
    from sensorimotor.experiments.recognition import training_set
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.training import load_pair

    res = exp.results(run)
    train_files = [r["file"] for r in res["setup"]["sessions"]["train"]]
    s = res["runs"]["mlp"]["6-class"]["sessions"][0]
    sid = session_ids(ds_test)[s["file"]]
    for obj in ("object_1", "object_2"):
        tr = ds_test.transitions("hand_object", "hand_velocity", 1, object=obj, where=f"session = '{sid}'")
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
            # the motor evidence: M* against the observed hand velocity, in the inverse's residual units
            dm = m - tr.motor_prev
            train = training_set(ds, "hand_object", "hand_velocity", action, ["object_1", "object_2"], train_files,
                                 {"displace": 250, "withdraw": 150}[action], by_target=True)
            cm = np.cov(pair.inverse.predict(np.hstack([train.state_hist[:, 0], train.state_next])) - train.motor_prev,
                        rowvar=False)
            np.testing.assert_allclose(pair.info["motor_covariance"], cm, rtol=1e-9, atol=1e-15)
            em = np.sqrt(np.einsum("ni,ij,nj->n", dm, np.linalg.inv(cm), dm))
            np.testing.assert_allclose(s["errors_motor"][f"{action}-{obj}"], em, rtol=1e-6)
    # the labels are the segments' action and target
    seg = ds_test.segments.to_pandas()
    seg = seg[seg.session == sid]
    for f, a in zip(s["frames"], s["actual"]):
        hit = seg[(seg.start_frame <= f) & (seg.end_frame > f)]
        assert a == (f"{hit.action.iloc[0]}-{hit.target.iloc[0]}" if len(hit) else "")


def test_winners_of_the_chosen_rules_and_the_mahalanobis_beside_recomputed(run, ds, exp):
    res = exp.results(run)
    val = res["validate"]
    files = [r["file"] for r in res["setup"]["sessions"]["train"]]
    for key, labels in (("4-class", CLASSES4), ("6-class", CLASSES6)):
        A = oracle_matrix(ds, files, labels, by_target=True)
        np.testing.assert_allclose(val["transitions"][key]["matrix"], A, rtol=1e-12)
        for name in ("mlp", "knn55"):
            sets, ch = res["runs"][name][key], val["chosen"][key][name]
            rule = (ch["primary"]["rule"], ch["primary"]["param"])
            assert sets["rule"] == list(rule) and "loglik" in rule[0]
            for s in sets["sessions"]:
                assert oracle_winners(s, rule, A) == s["predicted"]
                s["mine"] = oracle_winners(s, ("mahalanobis", ch["mahalanobis"]["param"]), A)
            actual, pred = scored(sets["sessions"], labels, "mine")
            assert res["figures"]["mahalanobis_accuracy"][name][key] == pytest.approx(
                np.mean([a == p for a, p in zip(actual, pred)]), abs=1e-12)


def test_the_validate_stage_choices_are_the_best_rows(run, exp):
    res = exp.results(run)
    val = res["validate"]
    for key in ("4-class", "6-class"):
        rows = [r for r in val["table"] if r["classes"] == key]
        assert {r["backend"] for r in rows} == set(LABEL)
        for name in LABEL:
            mine = [r for r in rows if r["backend"] == name]
            primary = [r for r in mine if "loglik" in r["rule"]]
            assert {"loglik", "loglik+motor", "hmm-loglik-moving", "hmm4-loglik+motor"} <= {r["rule"] for r in primary}
            top = max(r["accuracy"] for r in primary)
            assert val["chosen"][key][name]["primary"] == next(r for r in primary if r["accuracy"] == top)
            maha = [r for r in mine if r["rule"] == "mahalanobis"]
            assert val["chosen"][key][name]["mahalanobis"]["accuracy"] == max(r["accuracy"] for r in maha)
        best = max(val["chosen"][key][n]["primary"]["accuracy"] for n in LABEL)
        assert val["chosen"][key]["best"]["backend"] == next(n for n in LABEL
                                                             if val["chosen"][key][n]["primary"]["accuracy"] == best)
    assert res["figures"]["best"] == val["chosen"]["4-class"]["best"]["backend"]


def test_baselines_and_one_bootstrap_interval_recomputed(run, ds, exp):
    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    ids = session_ids(ds)
    seg = ds.segments.to_pandas()
    train = seg[seg.session.isin([ids[r["file"]] for r in res["setup"]["sessions"]["train"]])]
    label = train.action + "-" + train.target
    frames = {c: int((train.end_frame - train.start_frame)[label == c].sum()) for c in CLASSES4}
    major = max(CLASSES4, key=lambda c: (frames[c], -CLASSES4.index(c)))
    best = res["figures"]["best"]
    sessions = res["runs"][best]["4-class"]["sessions"]
    actual, pred = scored(sessions, CLASSES4)
    base = res["figures"]["baselines"]["4-class"]
    assert base["majority"]["class"] == major
    assert base["majority"]["accuracy"] == pytest.approx(np.mean([a == major for a in actual]), abs=1e-12)
    prior = sum(frames[c] / sum(frames.values()) * np.mean([x == c for x in actual]) for c in CLASSES4)
    assert base["prior"]["accuracy"] == pytest.approx(prior, abs=1e-12)
    units = []
    for s in sessions:
        for g in sorted({g for g, a in zip(s["segment"], s["actual"]) if g >= 0 and a in CLASSES4}):
            units.append(np.mean([a == p for a, p, h in zip(s["actual"], s["predicted"], s["segment"]) if h == g]))
    eff = res["figures"]["effects"][best]["4-class"]
    assert eff["segments"] == len(units) > 3
    idx = np.random.default_rng([0, 0]).integers(0, len(units), size=(2000, len(units)))
    np.testing.assert_allclose(eff["model"]["ci95"], np.quantile(np.asarray(units)[idx].mean(axis=1),
                                                                  [0.025, 0.975]), rtol=1e-12)
    assert res["verdicts"]["beats_baselines"] == bool(res["figures"]["accuracy"][best] > max(
        base["majority"]["accuracy"], base["prior"]["accuracy"]))


def test_seed_sets_are_disjoint_and_the_test_demonstrations_held_out(run, ds, ds_test, exp):
    from sensorimotor.experiments import recognition_demo as M
    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    ses = res["setup"]["sessions"]
    seeds = {k: {r["seed"] for r in ses[k]} for k in ("train", "validate", "test")}
    assert seeds == {"train": {3000, 3001}, "validate": {8500}, "test": {6000}}
    for quick in (True, False):
        for seed in (0, 1):
            sets = M.config(quick=quick, seed=seed).seed_sets()
            assert set(sets) == {"train", "validate", "test"} and all(sets.values())
            assert not (sets["train"] & sets["validate"] or sets["train"] & sets["test"]
                        or sets["validate"] & sets["test"])
    assert set(session_ids(ds_test)) == {"demo-test-s6000.mcap"}
    assert "demo-test-s6000.mcap" not in session_ids(ds)
    ids = session_ids(ds)
    train_ids = {ids[r["file"]] for r in ses["train"]}
    for name in LABEL:
        for c in CLASSES6:
            meta = json.loads((run / "models" / name / c / "pair.json").read_text())
            assert meta["sessions"] and set(meta["sessions"]) <= train_ids
    test_ids = session_ids(ds_test)
    assert ds_test.session_row(test_ids["demo-test-s6000.mcap"])["kind"] == "demo"


def test_same_seed_same_results(run, cli, tmp_path):
    out = tmp_path / "again"
    res = cli("run", NAME, "--quick", "-o", out, "--jobs", "1", "--quiet")
    assert res.exit_code == 0, res.output
    assert (out / "results.json").read_text() == (run / "results.json").read_text()
    assert (out / "report.md").read_text() == (run / "report.md").read_text()


def test_outputs_and_the_replays_competition(run, ds_test, exp):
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
    assert set(stores) == {session_ids(ds_test)[s["file"]]}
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


def test_test_demonstrations_are_recorded_and_read_only_after_the_validate_stage(run, cli, tmp_path, monkeypatch):
    """Resume a copy without the validate stage and what follows it: every use of a test-seed file (recording,
    simulation) must find the validate stage's key already in stages.json."""
    import shutil

    from sensorimotor.experiments import recognition as G
    from sensorimotor.experiments import recording

    out = tmp_path / "again"
    shutil.copytree(run, out)
    stages = json.loads((out / "stages.json").read_text())
    names = list(stages)
    assert names.index("models") < names.index("validate") < names.index("record-test") < names.index(
        "dataset-test")
    (out / "stages.json").write_text(json.dumps(dict(list(stages.items())[:names.index("validate")])))
    events = []

    def validated():
        return "validate" in json.loads((out / "stages.json").read_text())

    real_record, real_stream = recording.record_configs, G.session_stream

    def record(run_, items, *a, **k):
        events.extend(("record", p.name, validated()) for _, p in items)
        return real_record(run_, items, *a, **k)

    def stream(ds_, session, *a, **k):
        events.append(("read", ds_.session_row(session)["source_file"], validated()))
        return real_stream(ds_, session, *a, **k)

    monkeypatch.setattr(recording, "record_configs", record)
    monkeypatch.setattr(G, "session_stream", stream)
    res = cli("run", NAME, "--quick", "-o", out, "--jobs", "1", "--quiet", "--resume")
    assert res.exit_code == 0, res.output
    assert ("read", "demo-validate-s8500.mcap", False) in events
    test_uses = [ok for _, f, ok in events if "-test-" in f]
    assert len(test_uses) >= 2 and all(test_uses)
    assert (out / "results.json").read_text() == (run / "results.json").read_text()
