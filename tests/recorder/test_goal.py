"""Goal babbling: the inverse estimate against a brute-force oracle, goals inside the grown box, a real session
whose metadata holds every parameter, determinism from the seed, and the voxel coverage count."""

from __future__ import annotations

import json
import math
from dataclasses import asdict

import numpy as np
import pytest

from sensorimotor.errors import UsageError
from sensorimotor.experiments.goal_babbling import voxels
from sensorimotor.recorder.behaviours.goal import GoalBabbler, GoalParams


def _babbler(params=GoalParams(), n=4, seed=0, capacity=2000):
    lo, hi = -np.ones(n), np.ones(n)
    return GoalBabbler(lo, hi, np.zeros(n), 0.1, 10.0, params, np.random.default_rng(seed), capacity)


def test_inverse_is_the_distance_weighted_mean_of_the_k_nearest():
    rng = np.random.default_rng(1)
    b = _babbler(GoalParams(k=3))
    xs, qs = rng.uniform(-0.2, 0.2, (50, 3)), rng.uniform(-1, 1, (50, 4))
    for x, q in zip(xs, qs):
        b.target = q
        b.observe(x)
    goal = np.array([0.01, -0.02, 0.03])
    d = [math.dist(x, goal) for x in xs]  # the oracle: plain Python, sorted
    near = sorted(range(50), key=d.__getitem__)[:3]
    w = [1 / d[i] for i in near]
    expect = sum(wi * qs[i] for wi, i in zip(w, near)) / sum(w)
    np.testing.assert_allclose(b.inverse(goal), expect, rtol=1e-12)
    b.observe(None), b.observe(np.array([np.nan, 0, 0]))  # no detection: nothing learnt
    assert b.size == 50


def test_random_walk_first_then_goals_inside_the_grown_box():
    p = GoalParams(bootstrap_s=1.0, goal_s=0.5, box_margin_m=0.02)
    b = _babbler(p)
    for frame in range(250):  # 10 s at 25 fps, the hand "seen" where the command puts it
        t = frame / 25
        before = b.target.copy()
        q = b.update(t)
        assert np.all(np.abs(q - before) <= math.radians(10) + 1e-12)  # the step bound holds throughout
        b.observe(q[:3] * 0.1)
        if t < 1.0:
            assert b.goals == 0
        if b.path is not None:
            x = b.x[:b.size]
            assert np.all(b.path[-1] >= x.min(axis=0) - 0.02 - 1e-9) and np.all(b.path[-1] <= x.max(axis=0) + 0.02)
    assert b.goals >= 10


@pytest.mark.parametrize(("field", "value"), [("k", 0), ("goal_s", 0.0), ("noise_deg", -1.0),
                                              ("bootstrap_s", float("nan"))])
def test_bad_parameters_are_refused(field, value):
    with pytest.raises(UsageError, match=f"invalid goal babbling {field}"):
        GoalParams(**{field: value}).check()


def test_voxels_counts_occupied_1cm_cells():
    pts = np.array([[0.001, 0.002, 0.003], [0.009, 0.009, 0.009],  # one cell
                    [0.011, 0.0, 0.0], [-0.001, 0.0, 0.0],  # two more (x = 1 and x = -1)
                    [np.nan, 0, 0]])
    assert voxels(pts) == 3
    assert voxels(pts, size=0.1) == 2 and voxels(np.empty((0, 3))) == 0


def test_goal_session_records_with_every_parameter_and_is_deterministic(tmp_path, monkeypatch):
    from sensorimotor.recorder.log.inspect import inspect_file
    from sensorimotor.recorder.loop.session import BabbleConfig, record_session

    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    cfg = BabbleConfig(arm="left", strategy="goal", duration=8.0, seed=3, goal=GoalParams(bootstrap_s=2.0))
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    s = record_session(cfg, a)
    record_session(cfg, b)
    assert a.read_bytes() == b.read_bytes()
    assert s.detections > 0
    r = inspect_file(a)
    params = r.session["params"] if isinstance(r.session["params"], dict) else json.loads(r.session["params"])
    assert params["goal"] == asdict(GoalParams(bootstrap_s=2.0))
    assert params["babble"]["strategy"] == "goal" and params["babble"]["period_s"] == 0.1
    rw = tmp_path / "rw.mcap"
    record_session(BabbleConfig(arm="left", strategy="rw", duration=8.0, seed=3), rw)
    assert rw.read_bytes() != a.read_bytes()
