"""`experiment run tool-use --quick`: the region fractions recomputed from results.json equal the report's."""

from __future__ import annotations

import numpy as np
import pytest

NAME = "tool-use"


@pytest.fixture(scope="module")
def run(quick_run):
    return quick_run(NAME)


def test_fractions_recomputed_from_per_target_choices(run, exp):
    res = exp.results(run)
    shoulder = np.array([0.0, -0.098, 0.100])
    far_cells = exp.report_row(run, "far-right targets given to the left arm")
    near_cells = exp.report_row(run, "near-chest targets given to the right arm")
    for c, condition, left in ((0, "tool", "left-tool"), (2, "no_tool", "left")):
        for i, backend in enumerate(("mlp", "knn")):
            rows = res["targets"][condition][backend]
            t = np.array([r["target"] for r in rows])
            # the regions, from the geometry alone
            right = t[:, 1] < 0
            far = right & (np.linalg.norm(t - shoulder, axis=1) >= 0.20)
            near = right & (t[:, 0] <= 0.10 + 1e-9) & (np.abs(t[:, 1]) <= 0.15 + 1e-9) & ~far
            assert far.tolist() == res["setup"]["regions"]["far_right"]
            assert near.tolist() == res["setup"]["regions"]["near_chest"]
            choice = np.array([r["choice"] for r in rows])
            to_left = float(np.mean(choice[far] == left))
            to_right = float(np.mean(choice[near] == "right"))
            fig = res["figures"][backend][condition]
            assert to_left == pytest.approx(fig["far_right_to_left"], abs=1e-12)
            assert to_right == pytest.approx(fig["near_chest_to_right"], abs=1e-12)
            assert exp.number(far_cells[c + i]) == pytest.approx(100 * to_left, abs=0.05)
            assert exp.number(near_cells[c + i]) == pytest.approx(100 * to_right, abs=0.05)
            if condition == "tool":
                assert f"far_right_switch_{backend}" not in res["verdicts"]  # the old posing, reported only
                assert res["verdicts"][f"near_chest_right_{backend}"] == (to_right >= 0.8)


def test_agreement_with_execution_and_the_tool_really_on_the_left(run, exp):
    from sensorimotor.recorder.world.execute import SimExecutor

    res = exp.results(run)
    cells = exp.report_row(run, "agreement with execution (differ > 1 cm)")
    rows = res["targets"]["tool"]["mlp"]
    ex = np.array([[r["executed_error"]["left-tool"], r["executed_error"]["right"]] for r in rows])
    choice = np.array([r["choice"] for r in rows])
    differ = np.abs(ex[:, 0] - ex[:, 1]) > 0.01
    best = np.where(ex[:, 0] <= ex[:, 1], "left-tool", "right")
    assert exp.number(cells[0]) == pytest.approx(100 * np.mean(choice[differ] == best[differ]), abs=0.05)
    # the stored tool-arm outcomes are the tool tip's: executing with the tool reproduces them, without it not
    some = rows[::50]
    motor = np.array([r["motor"]["left-tool"] for r in some])
    with_tool = SimExecutor("left", tool=True).execute(motor, motor_set="arm_targets")
    np.testing.assert_allclose(with_tool, [r["reached"]["left-tool"] for r in some], atol=1e-9)
    bare = SimExecutor("left").execute(motor, motor_set="arm_targets")
    assert np.median(np.linalg.norm(with_tool - bare, axis=1)) > 0.15  # the tip is ~20 cm beyond the hand


def test_sizes_and_figures(run, exp):
    res = exp.results(run)
    assert res["setup"]["samples"] == {"left": 1200, "left-tool": 1600, "right": 1000}
    assert exp.report_row(run, "tool-arm training samples") == ["130,151", "1,600"]
    assert exp.report_row(run, "right-arm training samples") == ["56,844", "1,000"]
    for f in ("reachable_spaces.png", "selection_map_tool.png", "selection_map_no_tool.png", "replay/replay.rrd"):
        assert (run / f).is_file(), f


def test_tool_reach_region_from_the_training_clouds_by_brute_force(run, exp):
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.sessions import ordered_transitions

    res = exp.results(run)
    ds = open_dataset(run / "dataset" / "ds")
    files = [r["file"] for k in ("left", "left-tool", "right") for r in res["setup"]["sessions"][k]]
    clouds = {}
    for label, arm, tool in (("left-tool", "left", "true"), ("right", "right", "false")):
        tr = ordered_transitions(ds, "hand_xyz", "arm_targets", 0,
                                 where=f"arm = '{arm}' AND tool = {tool} AND strategy = 'rw'", files=files)
        clouds[label] = tr.state_next[: res["setup"]["samples"][label]]
    rows = res["targets"]["tool"]["mlp"]
    t = np.array([r["target"] for r in rows])
    assert set(np.round(t[:, 0], 3)) == {0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4}  # the grid to x = 0.40 m
    d = {k: np.sqrt(((t[:, None, :] - c[None]) ** 2).sum(axis=2)).min(axis=1) for k, c in clouds.items()}
    reach = (t[:, 1] < 0) & (d["left-tool"] < d["right"])
    assert reach.tolist() == res["setup"]["regions"]["tool_reach"]
    for backend in ("mlp", "knn"):
        rows = res["targets"]["tool"][backend]
        choice = np.array([r["choice"] for r in rows])
        share = float(np.mean(choice[reach] == "left-tool")) if reach.any() else None
        fig = res["figures"][backend]["tool"]
        assert fig["n_tool_reach"] == int(reach.sum())
        assert fig["tool_reach_to_left"] == pytest.approx(share)
        assert fig["tool_reach_to_left_baseline"] in (0.0, None)  # the nearest shoulder is the right one there
        assert res["verdicts"][f"tool_reach_switch_{backend}"] == (share is not None and share >= 0.8)
        assert exp.number(exp.report_row(run, "tool-reach targets given to the left arm")[
            ("mlp", "knn").index(backend)]) == pytest.approx(100 * share, abs=0.05)


def test_validate_stage_before_the_test_seeds(run, exp):
    import json

    stages = list(json.loads((run / "stages.json").read_text()))
    v = stages.index("validate")
    assert all(stages.index(s) > v for s in ("models", "models-tool", "select", "select-tool", "record-heldout"))
    res = exp.results(run)
    assert res["validate"]["seeds"] == [1800, 5800, 2800]
    assert set(res["validate"]["chosen"]) == {f"{a}-{b}" for a in ("left", "left-tool", "right")
                                              for b in ("mlp", "knn")}


#: As `test_action_selection.QUICK_STAGE_PARAMS`: computed before the two configs came to share `SelectionConfig`.
QUICK_STAGE_PARAMS = {
    "record-left": "8c082d7eca712824bc5f1877ce09a6a3bf24536dbe27498db09f3d4bab699bc9",
    "record-left-tool": "33e03eead4751fe31aa554d5a7c6d13c6ea6b01eea37a5d4121151bbbf1b196a",
    "record-right": "7fc95f737b11204749e4ce179be3fe05c1c8320a9cf99341bac5728fd86fb5a3",
    "record-validate": "8568ee2b569506d72896a778fbf9822cd40df87ba982600bd907bb3d6c1a549d",
    "validate": "a6b0959266704ac726e48c8f1ae1c1df8f37d423bcfb2f648a896198e5f7404b",
    "select": "b418c859bc581ab7d780e780a762ad3cc2dea407a4d2f0b46b771813e96085c7",
    "select-tool": "b418c859bc581ab7d780e780a762ad3cc2dea407a4d2f0b46b771813e96085c7",
    "record-heldout": "661a35e0f6c4307ebd46eb0b49451a4f0bd8ca615a159271e13d97ff4438ed0b",
}


def test_stage_keys_unchanged_by_the_shared_config(run):
    import json
    from dataclasses import fields

    from sensorimotor.experiments import action_selection, tool_use

    stages = json.loads((run / "stages.json").read_text())
    assert {k: stages[k]["params"] for k in QUICK_STAGE_PARAMS} == QUICK_STAGE_PARAMS

    # the shared fields are one declaration: the same defaults in both configs, tool-use's grid extended forward
    a, t = action_selection.config(quick=True), tool_use.config(quick=True)
    shared = [f.name for f in fields(action_selection.SelectionConfig)]
    assert {k: getattr(a, k) for k in shared if k != "grid_x"} == {k: getattr(t, k) for k in shared if k != "grid_x"}
    assert t.grid_x[:len(a.grid_x)] == a.grid_x and max(t.grid_x) == 0.40
