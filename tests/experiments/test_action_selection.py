"""`experiment run action-selection --quick`: the figures recomputed from results.json equal the report's."""

from __future__ import annotations

import numpy as np
import pytest

NAME = "action-selection"


@pytest.fixture(scope="module")
def run(quick_run):
    return quick_run(NAME)


def test_agreement_recomputed_from_choices_and_executed_errors(run, exp):
    res = exp.results(run)
    shown = exp.report_row(run, "agreement of the choice with execution (there)")
    for i, backend in enumerate(("mlp", "knn")):
        rows = res["targets"][backend]
        ex = np.array([[r["executed_error"]["left"], r["executed_error"]["right"]] for r in rows])
        best = np.where(ex[:, 0] <= ex[:, 1], "left", "right")
        differ = np.abs(ex[:, 0] - ex[:, 1]) > 0.01
        choice = np.array([r["choice"] for r in rows])
        agreement = float(np.mean(choice[differ] == best[differ]))
        assert agreement == pytest.approx(res["figures"][backend]["agreement"], abs=1e-12)
        assert exp.number(shown[i]) == pytest.approx(100 * agreement, abs=0.05)
        assert res["verdicts"][f"agreement_{backend}"] == (agreement >= 0.95)
        # the choice is the arm with the smaller simulated error, P its normalised inverse error
        sim = np.array([[r["sim_error"]["left"], r["sim_error"]["right"]] for r in rows])
        np.testing.assert_array_equal(choice, np.where(sim[:, 0] <= sim[:, 1], "left", "right"))
        p_left = (1 / sim[:, 0]) / (1 / sim[:, 0] + 1 / sim[:, 1])
        np.testing.assert_allclose([r["p"]["left"] for r in rows], p_left, rtol=1e-9)


def test_targets_are_the_fixed_grid_and_executed_errors_are_real(run, exp):
    from sensorimotor.recorder.world.execute import SimExecutor

    res = exp.results(run)
    rows = res["targets"]["mlp"]
    t = np.array([r["target"] for r in rows])
    assert len(t) == 5 * 13 * 3 == res["figures"]["mlp"]["n_targets"]
    assert set(np.round(t[:, 0], 3)) == {0.05, 0.1, 0.15, 0.2, 0.25} and set(np.round(t[:, 2], 3)) == {0.0, 0.1, 0.2}
    # oracle: executing the stored commands again on a fresh simulated robot reaches the stored hands
    some = rows[::40]
    for arm in ("left", "right"):
        reached = SimExecutor(arm).execute(np.array([r["motor"][arm] for r in some]), motor_set="arm_targets")
        np.testing.assert_allclose(reached, [r["reached"][arm] for r in some], atol=1e-9)
        err = np.linalg.norm(reached - t[::40], axis=1)
        np.testing.assert_allclose(err, [r["executed_error"][arm] for r in some], atol=1e-9)


def test_training_sizes_and_outputs(run, exp):
    res = exp.results(run)
    assert res["setup"]["samples"] == {"left": 1200, "right": 1000}
    assert {t["name"]: t["samples"] for t in res["setup"]["trained"]}["left arm (mlp)"] == 1200
    assert exp.report_row(run, "left-arm training samples") == ["73,149", "1,200"]
    for f in ("report.md", "results.json", "selection_map.png", "replay/replay.rrd", "run.json"):
        assert (run / f).is_file(), f
    assert (run / "selection_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from rerun.chunk import RrdReader

    reader = RrdReader(str(run / "replay" / "replay.rrd"))
    stores = [s for s in reader.recordings() if s.kind == "recording"]
    assert len(stores) == 2  # the first session of each arm
    paths = {c.entity_path for store in stores for c in reader.stream(store=store)}
    assert {"/world/annotations/targets", "/world/annotations/reached", "/competition/winner_index"} <= paths
    assert any(p.startswith("/overlays/left_arm") for p in paths) and any(p.startswith("/overlays/right_arm")
                                                                          for p in paths)


def test_resume_reuses_every_stage_and_gives_the_same_results(run, cli):
    before = (run / "results.json").read_text()
    res = cli("run", NAME, "--quick", "-o", run, "--resume", "--quiet")
    assert res.exit_code == 0, res.output
    import json

    runs = json.loads((run / "run.json").read_text())["runs"]
    assert len(runs) >= 2 and not any(s["reused"] for s in runs[0]["stages"])
    assert runs[-1]["resume"] and runs[-1]["stages"] and all(s["reused"] for s in runs[-1]["stages"])
    assert (run / "results.json").read_text() == before


def test_resume_refuses_another_seed_or_experiment(run, cli):
    res = cli("run", NAME, "--quick", "-o", run, "--resume", "--seed", "1")
    assert res.exit_code == 2
    assert res.output.strip().splitlines()[-1] == (
        f"error: cannot resume '{run}': it holds experiment 'action-selection' with seed 0 (quick), not experiment "
        "'action-selection' with seed 1 (quick)")
    res = cli("run", "pointing", "--quick", "-o", run, "--resume")
    assert res.exit_code == 2 and "it holds experiment 'action-selection' with seed 0 (quick), not experiment " \
                                   "'pointing'" in res.output
    res = cli("run", NAME, "--quick", "-o", run)
    assert res.exit_code == 2 and "pass --resume to continue it or --force to start over" in res.output


def test_pair_quality_on_held_out_babbling(run, exp):
    from sensorimotor.datasets import open_dataset
    from sensorimotor.recorder.world.execute import SimExecutor
    from sensorimotor.training import load_pair

    res = exp.results(run)
    q = res["pair_quality"]
    assert set(q) == {"left-mlp", "left-knn", "right-mlp", "right-knn"}
    train_seeds = {s["seed"] for arm in ("left", "right") for s in res["setup"]["sessions"][arm]}
    assert not train_seeds & {1900, 2900} and q["left-knn"]["session"] == "left-rw-s1900.mcap"
    cells = exp.report_row(run, "left-knn")
    assert exp.number(cells[3]) == pytest.approx(q["left-knn"]["executed"]["median"], rel=5e-3)
    # oracle: the held-out executed error again, from the artifact, the held-out dataset and the simulator
    pair = load_pair(run / "models" / "left-knn")
    tr = open_dataset(run / "heldout" / "ds").transitions("hand_xyz", "arm_targets", 0, where="arm = 'left'")
    sim = pair.simulate(tr.state_hist, tr.state_next)
    reached = SimExecutor("left").execute(sim.motor, motor_set="arm_targets")
    median = float(np.median(np.linalg.norm(reached - tr.state_next, axis=1)) * 1000)
    assert median == pytest.approx(q["left-knn"]["executed"]["median"], rel=1e-9)


def test_side_rule_baseline_recomputed(run, exp):
    res = exp.results(run)
    for i, backend in enumerate(("mlp", "knn")):
        rows = res["targets"][backend]
        t = np.array([r["target"] for r in rows])
        rule = np.where(t[:, 1] > 0, "left", "right")
        best = np.array([r["best"] for r in rows])
        differ = np.array([r["differ"] for r in rows])
        agree = np.array([r["agree"] for r in rows])
        band = differ & (np.abs(t[:, 1]) < 0.06)
        c = res["baseline"][backend]
        assert c["rule"] == rule.tolist()
        assert c["baseline_agreement"] == pytest.approx(np.mean(rule[differ] == best[differ]))
        wrong = differ & (rule != best)
        assert c["n_baseline_wrong"] == int(wrong.sum())
        if wrong.any():
            assert c["model_agreement_where_baseline_wrong"] == pytest.approx(np.mean(agree[wrong]))
        assert c["n_band"] == int(band.sum())
        if band.any():
            assert c["model_agreement_band"] == pytest.approx(np.mean(agree[band]))
            assert res["verdicts"][f"beats_side_rule_band_{backend}"] == bool(
                np.mean(agree[band]) > np.mean(rule[band] == best[band]))
        assert exp.number(exp.report_row(run, "agreement: baseline")[i]) == pytest.approx(
            100 * c["baseline_agreement"], abs=0.05)
        # the per-target bootstrap interval, by hand with its seed
        d = agree[differ].astype(float) - (rule[differ] == best[differ]).astype(float)
        idx = np.random.default_rng(len(rows)).integers(0, len(d), size=(2000, len(d)))
        lo, hi = np.percentile(d[idx].mean(axis=1), [2.5, 97.5])
        assert c["agreement_diff"] == pytest.approx(d.mean()) and c["agreement_diff_ci"] == pytest.approx([lo, hi])


def test_validate_stage_chooses_before_the_test_seeds_are_read(run, exp):
    import json

    stages = list(json.loads((run / "stages.json").read_text()))
    v = stages.index("validate")
    # every stage that reads the grid or the held-out (test) babbling comes after the choices
    assert all(stages.index(s) > v for s in ("models", "select", "record-heldout", "heldout", "quality"))
    res = exp.results(run)
    val = res["validate"]
    assert val["seeds"] == [1800, 2800]
    for key, tag in val["chosen"].items():
        mine = [r for r in val["rows"] if f"{r['arm']}-{r['backend']}" == key]
        assert tag == min(mine, key=lambda r: r["executed_median_mm"])["candidate"]
    # the pairs used are the chosen candidates
    chosen = {t["name"]: t["candidate"] for t in res["setup"]["trained"]}
    assert chosen["left arm (knn)"] == val["chosen"]["left-knn"]


#: The quick run's stage parameters (sha256 of their canonical JSON, as `stages.json` keeps them), computed before
#: `action_selection.Config` and `tool_use.Config` came to share `SelectionConfig` (issue 18, item 8): the
#: stages whose parameters come from the config. A change here changes those stages' keys — bump on purpose.
QUICK_STAGE_PARAMS = {
    "record-left": "8c082d7eca712824bc5f1877ce09a6a3bf24536dbe27498db09f3d4bab699bc9",
    "record-right": "7fc95f737b11204749e4ce179be3fe05c1c8320a9cf99341bac5728fd86fb5a3",
    "record-validate": "0f4c219dd4efada9a7e66af1facf0318910db97c5fe4751e177ee4429e427060",
    "validate": "9c3ae47a5abb761614bf4047b7ff022d2d1eb0fb84069fe55df11f3178a0e97f",
    "select": "33992b405aad7ae64f8b297a978ae4f11d182e9c0cae966b64b199dd9a042b2f",
    "record-heldout": "be6d84ce9b4da9a44bf2df4914a729dba666f1f66c262bddcf1f3617194d7aba",
}


def test_stage_keys_unchanged_by_the_shared_config(run):
    import json

    from sensorimotor.experiments.runner import canonical, sha256_text

    stages = json.loads((run / "stages.json").read_text())
    got = {k: stages[k]["params"] for k in QUICK_STAGE_PARAMS}
    assert got == QUICK_STAGE_PARAMS
    # the hash is of the stage's parameters alone: one recomputed by hand
    from sensorimotor.experiments.action_selection import config

    cfg = config(quick=True)
    params = {"arm": "left", "tool": False, "strategy": cfg.strategy, "samples": cfg.samples_left,
              "session_s": cfg.session_s, "first_seed": cfg.first_seed_left}
    assert sha256_text(canonical(params)) == QUICK_STAGE_PARAMS["record-left"]


class _SerialRun:
    """A stand-in for `runner.Run` whose `map` runs in this process and keeps every batch of items it was given."""

    def __init__(self) -> None:
        self.batches: list[list] = []

    def map(self, fn, items, description, info=None):
        self.batches.append(list(items))
        return [fn(item) for item in items]


def test_select_executes_each_command_list_once_and_reuses_identical_ones(run):
    """One map executes every backend's and arm's commands; a second selection with the same pairs and targets
    (tool-use's right arm, selected with and without the tool) reuses them — and the reused positions are the
    simulator's (oracle: a fresh robot executing the stored commands)."""
    from sensorimotor.experiments import arms as A
    from sensorimotor.experiments.action_selection import config
    from sensorimotor.recorder.world.execute import SimExecutor

    cfg = config(quick=True)
    arms = cfg.arms()
    targets = A.grid(cfg.grid_x, cfg.grid_y, cfg.grid_z)[::25]
    fake, executed = _SerialRun(), {}
    first = A.select_backends(fake, run / "models", arms, ("mlp", "knn"), targets, settle_s=cfg.settle_s,
                              differ_m=cfg.differ_m, executed=executed)
    assert [len(b) for b in fake.batches] == [4] and len(executed) == 4  # (mlp, knn) × (left, right), one map
    again = A.select_backends(fake, run / "models", arms, ("mlp", "knn"), targets, settle_s=cfg.settle_s,
                              differ_m=cfg.differ_m, executed=executed)
    assert [len(b) for b in fake.batches] == [4, 0]  # nothing executed twice
    for b in ("mlp", "knn"):
        assert again[b]["summary"] == first[b]["summary"]
        for arm in ("left", "right"):
            motor = np.array([r["motor"][arm] for r in first[b]["targets"]])
            reached = SimExecutor(arm, settle_s=cfg.settle_s).execute(motor, motor_set="arm_targets")
            np.testing.assert_array_equal([r["reached"][arm] for r in again[b]["targets"]], reached)
    # a different settle time is another execution, never a reuse
    A.select_backends(fake, run / "models", arms, ("knn",), targets, settle_s=0.5, differ_m=cfg.differ_m,
                      executed=executed)
    assert [len(b) for b in fake.batches] == [4, 0, 2]


def test_validate_candidate_rows_recomputed_from_its_artifact(run, exp):
    """Oracle for the validate stage's one-map path (fit, simulate, execute per candidate): one k-NN candidate's
    simulation and executed medians again, from its saved artifact, the validation dataset and the simulator."""
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments import arms as A
    from sensorimotor.recorder.world.execute import SimExecutor
    from sensorimotor.training import load_pair

    res = exp.results(run)
    row = next(r for r in res["validate"]["rows"] if (r["arm"], r["backend"], r["candidate"]) == ("right", "knn", "k5"))
    tr = open_dataset(run / "validate" / "ds").transitions("hand_xyz", "arm_targets", 0, where="arm = 'right'")
    tr = tr.select(np.lexsort((tr.frame, tr.session)))
    pick = np.sort(np.random.default_rng([0, A.VALIDATE_OFFSET]).choice(len(tr), row["n_executed"], replace=False))
    sim = load_pair(run / "validate" / "candidates" / "right-knn-k5").simulate(tr.state_hist, tr.state_next)
    assert row["n"] == len(tr) and row["simulation_median_mm"] == pytest.approx(np.median(sim.error) * 1000, rel=1e-12)
    reached = SimExecutor("right").execute(sim.motor[pick], motor_set="arm_targets")
    executed = np.median(np.linalg.norm(reached - tr.state_next[pick], axis=1)) * 1000
    assert row["executed_median_mm"] == pytest.approx(executed, rel=1e-12)
