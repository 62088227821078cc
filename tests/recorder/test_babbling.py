"""PR, RW and IRW: ranges, steps, periods, inertia and seeding (thesis App. A)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sensorimotor.errors import UsageError
from sensorimotor.recorder.behaviours.babbling import Babbler, BabbleParams, babbling_ranges
from sensorimotor.recorder.world.nao import arm_joints, build_mjcf
from sensorimotor.recorder.world.world import World


@pytest.fixture(scope="module")
def limits():
    w = World(build_mjcf())
    out = {}
    for arm in ("left", "right"):
        idx = [w.index(j) for j in arm_joints(arm)]
        out[arm] = (w.lower[idx], w.upper[idx])
    return out


def run(strategy, arm, limits, seconds=60.0, seed=0, fps=25):
    r = BabbleParams(strategy=strategy).resolved(arm, *limits[arm])
    b = Babbler(r, np.random.default_rng(seed))
    return r, np.array([b.update(i / fps).copy() for i in range(int(seconds * fps))])


def test_ranges_are_mirrored_and_clipped(limits):
    assert babbling_ranges("right")[1] == (-95.0, 0.0)
    assert babbling_ranges("left")[1] == (0.0, 95.0)
    assert babbling_ranges("left")[3] == (-90.0, 0.0)
    for arm in ("left", "right"):
        r = BabbleParams(strategy="pr").resolved(arm, *limits[arm])
        assert r.to_dict()["max_jump_deg"] == pytest.approx(640.5, abs=0.05)
        assert np.all(r.lower >= limits[arm][0]) and np.all(r.upper <= limits[arm][1])


@pytest.mark.parametrize("arm", ["left", "right"])
def test_pr_targets_change_every_second_and_cover_the_range(limits, arm):
    r, t = run("pr", arm, limits)
    changes = np.flatnonzero(np.any(np.diff(t, axis=0) != 0, axis=1)) + 1
    assert np.all(np.diff(changes) == 25)
    assert np.all(t >= r.lower) and np.all(t <= r.upper)
    span = (t.max(axis=0) - t.min(axis=0)) / (r.upper - r.lower)
    assert np.all(span > 0.8)


@pytest.mark.parametrize("strategy", ["rw", "irw"])
def test_walk_steps_are_at_most_ten_degrees_every_tenth_of_a_second(limits, strategy):
    r, t = run(strategy, "left", limits)
    steps = np.diff(t, axis=0)
    assert np.abs(steps).max() <= math.radians(10) + 1e-12
    changes = np.flatnonzero(np.any(steps != 0, axis=1)) + 1
    # 0.1 s at 25 fps falls on frames 2.5 apart: changes alternate between 2 and 3 frames.
    assert set(np.diff(changes)) <= {2, 3}
    assert np.all(t >= r.lower - 1e-12) and np.all(t <= r.upper + 1e-12)


def test_irw_steps_carry_inertia_and_rw_steps_do_not(limits):
    def lag1(strategy):
        _, t = run(strategy, "left", limits, seconds=300)
        s = np.diff(t[::5], axis=0)[:, 0]  # one sample per 0.2 s
        s = s[np.abs(s) > 0]
        return np.corrcoef(s[:-1], s[1:])[0, 1]

    assert lag1("irw") > 0.25
    assert abs(lag1("rw")) < 0.15


def test_same_seed_same_targets_and_different_seed_differs(limits):
    _, a = run("rw", "left", limits, seconds=5, seed=1)
    _, b = run("rw", "left", limits, seconds=5, seed=1)
    _, c = run("rw", "left", limits, seconds=5, seed=2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_unknown_strategy_lists_the_choices(limits):
    with pytest.raises(UsageError, match="unknown strategy 'xx': choose one of pr, rw, irw"):
        BabbleParams(strategy="xx").resolved("left", *limits["left"])
