"""compete(): winners and probabilities on toys where the right candidate is known."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.linear_model import LinearRegression

from sensorimotor.errors import ConfigError
from sensorimotor.training import ModelPair, PairSpec, compete
from sensorimotor.training._compete import moving_average, probabilities_from_errors


def shifted_pair(shift, name):
    """A pair for the system S(t) = S(t-1) + M + shift (exact linear fits)."""
    rng = np.random.default_rng(0)
    prev, m = rng.normal(size=(40, 2)), rng.normal(size=(40, 2))
    nxt = prev + m + shift
    fwd = LinearRegression().fit(np.hstack([prev, m]), nxt)
    # Inverse of a *different* (unshifted) body: M = S(t) - S(t-1); its forward then misses by `shift`.
    inv = LinearRegression().fit(np.hstack([prev, nxt]), nxt - prev)
    return ModelPair(fwd, inv, PairSpec("hand_xyz", "hand_displacement", 1, 2, 2), name=name)


def test_right_pair_wins_and_probabilities_are_normalised_inverse_errors():
    good, bad = shifted_pair([0.0, 0.0], "self"), shifted_pair([3.0, 4.0], "other")
    rng = np.random.default_rng(1)
    hist, nxt = rng.normal(size=(30, 1, 2)), rng.normal(size=(30, 2))
    bad_err = bad.simulate(hist, nxt).error
    np.testing.assert_allclose(bad_err, 5.0, atol=1e-9)
    # Make the good pair imperfect by a known amount: ask it about a target 1 unit off what it can reach.
    c = compete([good, bad], (hist, nxt))
    assert c.names == ("self", "other") and c.errors.shape == (30, 2)
    np.testing.assert_array_equal(c.winner, 0)
    np.testing.assert_allclose(c.probabilities.sum(axis=1), 1.0)
    np.testing.assert_allclose(c.probabilities[:, 0], 1.0, atol=1e-9)  # zero error takes everything
    assert c.shares() == {"self": 1.0, "other": 0.0}


def test_probabilities_values_and_scale_invariance():
    errors = np.array([[1.0, 3.0], [2.0, 2.0], [4.0, 1.0], [0.0, 0.0]])
    p = probabilities_from_errors(errors)
    np.testing.assert_allclose(p, [[0.75, 0.25], [0.5, 0.5], [0.2, 0.8], [0.5, 0.5]])
    np.testing.assert_allclose(probabilities_from_errors(errors * 1000.0), p)
    soft = probabilities_from_errors(errors[:1], "softmax", temperature=1.0)
    np.testing.assert_allclose(soft, [[1 / (1 + np.exp(-2)), np.exp(-2) / (1 + np.exp(-2))]])
    with pytest.raises(ConfigError, match="temperature"):
        probabilities_from_errors(errors, "softmax")


def test_moving_average_is_causal_and_restarts_per_group():
    e = np.array([[1.0], [3.0], [5.0], [7.0], [10.0], [20.0]])
    np.testing.assert_allclose(moving_average(e, 2)[:, 0], [1, 2, 4, 6, 8.5, 15])
    groups = np.array(["a", "a", "a", "b", "b", "b"])
    np.testing.assert_allclose(moving_average(e, 3, groups)[:, 0], [1, 2, 3, 7, 8.5, 37 / 3])


def still_pair(offset, name):
    """A pair whose forward model ignores the command: S* = S(t-1) + offset, so error = |S(t) - S(t-1) - offset|."""
    rng = np.random.default_rng(0)
    prev, m = rng.normal(size=(40, 2)), rng.normal(size=(40, 2))
    fwd = LinearRegression().fit(np.hstack([prev, m]), prev + offset)
    inv = LinearRegression().fit(np.hstack([prev, prev + m]), m)
    return ModelPair(fwd, inv, PairSpec("hand_xyz", "hand_displacement", 1, 2, 2), name=name)


def test_smoothing_removes_single_frame_flips():
    a, b = still_pair([0.0, 0.0], "a"), still_pair([2.0, 0.0], "b")
    x = np.array([0.5] * 5 + [1.8] + [0.5] * 4)
    obs = (np.zeros((10, 1, 2)), np.column_stack([x, np.zeros(10)]))
    raw = compete([a, b], obs)
    np.testing.assert_allclose(raw.errors[:, 0], x, atol=1e-9)
    np.testing.assert_allclose(raw.errors[:, 1], np.abs(2.0 - x), atol=1e-9)
    assert raw.winner.tolist() == [0] * 5 + [1] + [0] * 4
    smooth = compete([a, b], obs, smoothing=3)
    np.testing.assert_allclose(smooth.errors[5], [2.8 / 3, 3.2 / 3], atol=1e-9)
    np.testing.assert_array_equal(smooth.winner, 0)


def test_one_pair_per_candidate_object(make_transitions):
    # k-NN pair trained on commands in [-0.5, 0.5]: an object 3 units away is out of its reach.
    pair = ModelPair.fit(make_transitions(2000, ds=3, dm=3), params={"n_neighbors": 1}, name="approach")
    rng = np.random.default_rng(2)
    hist = rng.uniform(-0.8, 0.8, size=(25, 1, 3))
    near = hist[:, -1] + rng.uniform(-0.1, 0.1, size=(25, 3))
    far = hist[:, -1] + 3.0
    c = compete(pair, [(hist, near), (hist, far)], names=["approach obj1", "approach obj2"])
    assert c.errors.shape == (25, 2) and c.names == ("approach obj1", "approach obj2")
    np.testing.assert_array_equal(c.winner, 0)
    assert (c.probabilities[:, 0] > 0.75).all()
    with pytest.raises(ConfigError, match="as many pairs as observations"):
        compete([pair, pair, pair], [(hist, near), (hist, far)])


def test_smoothing_window_must_be_positive():
    pair = shifted_pair([0.0, 0.0], "a")
    with pytest.raises(ConfigError, match="smoothing window"):
        compete(pair, (np.zeros((3, 1, 2)), np.zeros((3, 2))), smoothing=0)
