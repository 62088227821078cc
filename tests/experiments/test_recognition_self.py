"""`experiment run recognition-self --quick`: accuracy, confusion matrix, winners, baselines, the per-segment
bootstrap and the early table recomputed from results.json's per-frame values equal the report's; the errors are
the pairs' own Mahalanobis simulation; the validate stage's choice recomputed on the validation session; the test
sessions are recorded and read only after the validate stage."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from _hmm_oracle import oracle_matrix, oracle_winners
from scipy.spatial.distance import mahalanobis

NAME = "recognition-self"
ACTIONS = ("approach", "displace", "withdraw")
STATE, MOTOR = "hand_object_d+arm_joints", "joint_displacement"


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


def scored(res, labels, key="predicted"):
    actual = [a for s in res["sessions"] for a in s["actual"]]
    pred = [p for s in res["sessions"] for p in s[key]]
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


def test_winners_of_the_chosen_rule_and_of_every_best_rule_recomputed(run, ds, exp):
    res = exp.results(run)
    val = res["validate"]
    files = [r["file"] for r in res["setup"]["sessions"]["train"]]
    A = oracle_matrix(ds, files, ACTIONS, by_target=False)
    np.testing.assert_allclose(val["transitions"]["matrix"], A, rtol=1e-12)
    rule = (val["chosen"]["rule"], val["chosen"]["param"])
    assert res["setup"]["rule"] == list(rule)
    for s in res["sessions"]:
        assert s["candidates"] == list(ACTIONS) and len(s["frames"]) == len(s["predicted"])
        assert oracle_winners(s, rule, A) == s["predicted"]
    for r, b in res["figures"]["beside"].items():
        for s in res["sessions"]:
            s["mine"] = oracle_winners(s, (r, b["param"]), A)
        actual, pred = scored(res, ACTIONS, "mine")
        assert b["test"] == pytest.approx(np.mean([a == p for a, p in zip(actual, pred)]), abs=1e-12)


def test_the_choice_is_the_best_validation_row_recomputed_on_the_validation_session(run, ds, exp):
    from sensorimotor.experiments import recognition_self as M

    res = exp.results(run)
    val = res["validate"]
    table = val["table"]
    assert len({(r["width"], r["rule"], r["param"]) for r in table}) == len(table) >= 2 * 100
    assert {r["width"] for r in table} == {14, 28}
    # every rule family is tried: window and HMM, with and without the motor evidence, both Erlang shapes
    assert {"mahalanobis", "loglik", "loglik+motor", "hmm-mahalanobis-moving", "hmm4-loglik+motor-moving",
            "hmm4-mahalanobis+motor"} <= {r["rule"] for r in table}
    best = max(r["accuracy"] for r in table)
    assert val["chosen"] == next(r for r in table if r["accuracy"] == best)
    for rule, b in val["best_of_rule"].items():
        mine = [r for r in table if (r["width"], r["rule"]) == (val["chosen"]["width"], rule)]
        assert b == next(r for r in mine if r["accuracy"] == max(x["accuracy"] for x in mine))
    assert exp.report_row(run, val["chosen"]["rule"]) is not None
    # the validation session simulated again with the chosen width, the chosen rule by the oracle: its accuracy
    files = [r["file"] for r in res["setup"]["sessions"]["validate"]]
    assert files == ["explore-validate-s8000.mcap"]
    sessions = M.simulate(M.config(quick=True), ds, run / "models" / f"h{val['chosen']['width']}", files,
                          "validation")
    A = np.array(val["transitions"]["matrix"])
    right = n = 0
    for s in sessions:
        for a, p in zip(s["actual"], oracle_winners(s, (val["chosen"]["rule"], val["chosen"]["param"]), A)):
            if a in ACTIONS:
                n += 1
                right += a == p
    assert n == val["frames"] and right / n == pytest.approx(val["chosen"]["accuracy"], abs=1e-12)


def test_baselines_and_one_bootstrap_interval_recomputed(run, ds, exp):
    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    ids = session_ids(ds)
    seg = ds.segments.to_pandas()
    train = seg[seg.session.isin([ids[r["file"]] for r in res["setup"]["sessions"]["train"]])]
    frames = {a: int((train.end_frame - train.start_frame)[train.action == a].sum()) for a in ACTIONS}
    actual, pred = scored(res, ACTIONS)
    major = max(ACTIONS, key=lambda a: frames[a])
    base = res["figures"]["baselines"]
    assert base["majority"]["class"] == major
    assert base["majority"]["accuracy"] == pytest.approx(np.mean([a == major for a in actual]), abs=1e-12)
    prior = sum(frames[a] / sum(frames.values()) * np.mean([x == a for x in actual]) for a in ACTIONS)
    assert base["prior"]["accuracy"] == pytest.approx(prior, abs=1e-12)
    row = exp.report_row(run, f"majority class ({major}, most training frames)")
    assert row[1] == f"{100 * base['majority']['accuracy']:.2f} %"
    # per segment: the model's share of right frames, the bootstrap of their mean with the run's seed
    units = []
    for s in res["sessions"]:
        for g in sorted({g for g, a in zip(s["segment"], s["actual"]) if g >= 0 and a in ACTIONS}):
            units.append(np.mean([a == p for a, p, h in zip(s["actual"], s["predicted"], s["segment"]) if h == g]))
    eff = res["figures"]["effects"]
    assert eff["segments"] == len(units) > 5
    assert eff["model"]["mean"] == pytest.approx(np.mean(units), abs=1e-12)
    idx = np.random.default_rng([0, 0]).integers(0, len(units), size=(2000, len(units)))
    means = np.asarray(units)[idx].mean(axis=1)
    np.testing.assert_allclose(eff["model"]["ci95"], np.quantile(means, [0.025, 0.975]), rtol=1e-12)
    assert res["verdicts"]["beats_baselines"] == bool(res["figures"]["accuracy"] > max(
        base["majority"]["accuracy"], base["prior"]["accuracy"]))


def test_errors_are_mahalanobis_in_units_of_the_training_residuals(run, ds, ds_test, exp):
    from sensorimotor.experiments.recognition import training_set
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.training import load_pair

    res = exp.results(run)
    s = res["sessions"][0]
    sid = session_ids(ds_test)[s["file"]]
    files = [r["file"] for r in res["setup"]["sessions"]["train"]]
    tr = ds_test.transitions(STATE, MOTOR, 1, object="object_1", where=f"session = '{sid}'")
    tr = tr.select(np.argsort(tr.frame))
    tr = tr.select(np.isin(tr.frame, s["frames"]))
    assert tr.frame.tolist() == s["frames"]
    moving = np.abs(tr.motor_prev).max(axis=1) >= 0.002
    assert s["moving"] == moving.tolist()
    width = res["validate"]["chosen"]["width"]
    for a in ("approach", "withdraw"):
        pair = load_pair(run / "models" / f"h{width}" / a)
        assert pair.forward.hidden_layer_size_ == width
        # oracle: the residual covariance from the pair's training transitions, S* by hand, scipy's distance
        train = training_set(ds, STATE, MOTOR, a, ["object_1"], files, 400, by_target=False)

        def sim(t):
            m = pair.inverse.predict(np.hstack([t.state_hist[:, 0], t.state_next]))
            return pair.forward.predict(np.hstack([t.state_hist[:, 0], m]))

        cov = np.cov(sim(train) - train.state_next, rowvar=False)
        np.testing.assert_allclose(pair.covariance, cov, rtol=1e-9, atol=1e-15)
        assert s["logdet"][a] == pytest.approx(np.linalg.slogdet(cov)[1], rel=1e-9)
        VI = np.linalg.inv(cov)
        expected = [mahalanobis(p, t, VI) for p, t in zip(sim(tr), tr.state_next)]
        np.testing.assert_allclose(s["errors"][a], expected, rtol=1e-6)
        # the motor evidence: the inverse's command against the observed joint displacement, in units of the
        # inverse's own residuals on the training set
        def command(t):
            return pair.inverse.predict(np.hstack([t.state_hist[:, 0], t.state_next]))

        cov_m = np.cov(command(train) - train.motor_prev, rowvar=False)
        assert s["logdet_motor"][a] == pytest.approx(np.linalg.slogdet(cov_m)[1], rel=1e-9)
        expected = [mahalanobis(m, o, np.linalg.inv(cov_m)) for m, o in zip(command(tr), tr.motor_prev)]
        np.testing.assert_allclose(s["errors_motor"][a], expected, rtol=1e-6)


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


def test_seed_sets_are_disjoint_and_the_test_sessions_held_out(run, ds, ds_test, exp):
    from sensorimotor.experiments import recognition_self as M
    from sensorimotor.experiments.sessions import session_ids

    res = exp.results(run)
    ses = res["setup"]["sessions"]
    seeds = {k: {r["seed"] for r in ses[k]} for k in ("train", "validate", "test")}
    assert seeds == {"train": {1000, 1001}, "validate": {8000}, "test": {5000}}
    assert {k: set(v) for k, v in res["setup"]["seed_sets"].items()} == seeds
    for quick in (True, False):
        for seed in (0, 1):
            sets = M.config(quick=quick, seed=seed).seed_sets()
            assert set(sets) == {"train", "validate", "test"} and all(sets.values())
            assert not (sets["train"] & sets["validate"] or sets["train"] & sets["test"]
                        or sets["validate"] & sets["test"])
    ids, test_ids = session_ids(ds), session_ids(ds_test)
    assert set(ids) == {f"explore-train-s{s}.mcap" for s in (1000, 1001)} | {"explore-validate-s8000.mcap"}
    assert set(test_ids) == {"explore-test-s5000.mcap"}
    assert ds_test.session_row(test_ids["explore-test-s5000.mcap"])["kind"] == "explore"
    train_ids = {ids[f"explore-train-s{s}.mcap"] for s in seeds["train"]}
    for w in (14, 28):
        for a in ACTIONS:
            meta = json.loads((run / "models" / f"h{w}" / a / "pair.json").read_text())
            assert meta["sessions"] and set(meta["sessions"]) <= train_ids


def test_bad_seed_sets_are_refused_in_one_line(cli, tmp_path):
    from dataclasses import replace

    from sensorimotor.errors import UsageError
    from sensorimotor.experiments import recognition as G
    from sensorimotor.experiments import recognition_self as M

    cfg = replace(M.config(quick=True), validate_seed=1001)
    with pytest.raises(UsageError, match=r"^train seeds and validate seeds overlap at \[1001\]"):
        G.check_seed_sets(cfg.seed_sets())


def test_test_sessions_are_recorded_and_read_only_after_the_validate_stage(run, cli, tmp_path, monkeypatch, exp):
    """Resume a copy without the validate stage and what follows it: every use of a test-seed file (recording,
    simulation) must find the validate stage's key already written to stages.json."""
    from sensorimotor.experiments import recognition as G
    from sensorimotor.experiments import recording

    out = tmp_path / "again"
    shutil.copytree(run, out)
    stages = json.loads((out / "stages.json").read_text())
    names = list(stages)
    assert names[:names.index("validate") + 1] == ["record-train", "record-validate", "dataset", "models",
                                                   "validate"]
    assert names.index("validate") < names.index("record-test") < names.index("dataset-test")
    keep = dict(list(stages.items())[:names.index("validate")])
    (out / "stages.json").write_text(json.dumps(keep))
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
    reads = [(f, ok) for kind, f, ok in events if kind == "read"]
    assert ("explore-validate-s8000.mcap", False) in reads
    test_uses = [ok for _, f, ok in events if "-test-" in f]
    assert test_uses and all(test_uses)
    assert (out / "results.json").read_text() == (run / "results.json").read_text()


def test_training_is_deterministic(run, tmp_path):
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments import recognition_self as S
    from sensorimotor.experiments.recognition import train_pair
    from sensorimotor.training import load_pair

    cfg = S.config(quick=True)
    files = [f"explore-train-s{s}.mcap" for s in (1000, 1001)]
    train_pair((str(run / "dataset" / "ds"), "displace", S.STATE, S.MOTOR, ["object_1"], False, files, 400, "mlp",
                cfg.mlp, 0, {"object_1": str(tmp_path / "d")}, {"object_1": "displace"}))
    again, stored = load_pair(tmp_path / "d"), load_pair(run / "models" / "h14" / "displace")
    assert again.forward.hidden_layer_size_ == 14
    tr = open_dataset(run / "dataset" / "ds").transitions(S.STATE, S.MOTOR, 1, object="object_1")
    np.testing.assert_array_equal(again.simulate_transitions(tr).error, stored.simulate_transitions(tr).error)
