"""ModelPair: internal simulation on hand-computable toys; Mahalanobis against scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import mahalanobis
from sklearn.linear_model import LinearRegression

from sensorimotor.errors import ConfigError, ModelError
from sensorimotor.training import ModelPair, PairSpec, state_covariance


def exact_pair(bias=(0.0, 0.0), error="euclidean", covariance=None):
    """Forward S(t) = S(t-1) + M + bias, inverse M = S(t) - S(t-1): linear, fitted exactly."""
    rng = np.random.default_rng(0)
    prev, m = rng.normal(size=(50, 2)), rng.normal(size=(50, 2))
    fwd = LinearRegression().fit(np.hstack([prev, m]), prev + m + bias)
    inv = LinearRegression().fit(np.hstack([prev, prev + m]), m)
    return ModelPair(fwd, inv, PairSpec("hand_xyz", "hand_displacement", 1, 2, 2), error=error,
                     covariance=covariance)


def test_simulate_exact_pair_reproduces_target():
    res = exact_pair().simulate(np.array([[[1.0, 2.0]]]), np.array([[4.0, 6.0]]))
    np.testing.assert_allclose(res.motor, [[3.0, 4.0]], atol=1e-12)
    np.testing.assert_allclose(res.predicted, [[4.0, 6.0]], atol=1e-12)
    np.testing.assert_allclose(res.error, [0.0], atol=1e-12)


def test_simulate_biased_forward_gives_bias_as_error_and_accepts_flat_history():
    pair = exact_pair(bias=(3.0, 4.0))
    hist = np.array([[0.0, 0.0], [1.0, 1.0]])
    nxt = np.array([[1.0, 0.0], [1.0, 1.0]])
    flat = pair.simulate(hist, nxt)
    cube = pair.simulate(hist[:, None, :], nxt)
    assert flat.motor.shape == (2, 2) and flat.predicted.shape == (2, 2) and flat.error.shape == (2,)
    np.testing.assert_allclose(flat.predicted, nxt + [3.0, 4.0], atol=1e-10)
    np.testing.assert_allclose(flat.error, [5.0, 5.0], atol=1e-10)
    np.testing.assert_array_equal(flat.error, cube.error)


def test_mahalanobis_error_matches_scipy():
    cov = np.array([[2.0, 0.3], [0.3, 0.5]])
    pair = exact_pair(bias=(0.7, -0.2), error="mahalanobis", covariance=cov)
    rng = np.random.default_rng(1)
    hist, nxt = rng.normal(size=(20, 1, 2)), rng.normal(size=(20, 2))
    res = pair.simulate(hist, nxt)
    VI = np.linalg.inv(cov)
    expected = [mahalanobis(p, t, VI) for p, t in zip(res.predicted, nxt)]
    np.testing.assert_allclose(res.error, expected, rtol=1e-10)
    np.testing.assert_allclose(res.error, mahalanobis([0.7, -0.2], [0, 0], VI), rtol=1e-9)


def test_mahalanobis_singular_covariance_uses_pseudo_inverse():
    cov = np.array([[1.0, 0.0], [0.0, 0.0]])  # second dimension constant in training
    pair = exact_pair(bias=(2.0, 5.0), error="mahalanobis", covariance=cov)
    res = pair.simulate(np.zeros((1, 1, 2)), np.zeros((1, 2)))
    np.testing.assert_allclose(res.error, [2.0], atol=1e-9)


def test_mahalanobis_without_covariance_is_refused():
    with pytest.raises(ConfigError, match="covariance"):
        exact_pair(error="mahalanobis")


@pytest.mark.parametrize("hist, nxt", [(np.zeros((3, 2, 2)), np.zeros((3, 2))),
                                       (np.zeros((3, 1, 2)), np.zeros((3, 3))),
                                       (np.zeros((4, 2)), np.zeros((3, 2)))])
def test_simulate_wrong_shapes_raise_model_error(hist, nxt):
    with pytest.raises(ModelError, match="shape"):
        exact_pair().simulate(hist, nxt)


@pytest.mark.parametrize("backend", ["knn", "mlp"])
def test_fit_from_transitions(make_transitions, backend):
    tr = make_transitions(1500, history=1, noise=0.0)
    pair = ModelPair.fit(tr, backend=backend, params={"max_iter": 200}, error="mahalanobis", random_state=0)
    np.testing.assert_allclose(pair.covariance, np.cov(tr.state_next, rowvar=False))
    np.testing.assert_allclose(pair.covariance, state_covariance(tr.state_next))
    assert pair.spec == PairSpec("hand_xyz", "hand_displacement", 1, 3, 3, None, ("s0", "s1", "s2"),
                                 ("m0", "m1", "m2"))
    res = pair.simulate_transitions(tr.select(np.arange(200)))
    assert res.motor.shape == (200, 3) and res.predicted.shape == (200, 3)
    # The simulated outcome lands near the observed one (states span ~2 units per axis).
    assert np.median(np.linalg.norm(res.predicted - tr.state_next[:200], axis=1)) < 0.3
    if backend == "mlp":
        assert pair.forward.hidden_layer_size_ == 12 and pair.inverse.hidden_layer_size_ == 12


def test_fit_uses_thesis_topology(make_transitions):
    tr = make_transitions(200, history=1, ds=4, dm=3, state="hand_object", motor="hand_velocity")
    pair = ModelPair.fit(tr, backend="mlp", params={"max_iter": 5}, random_state=0)
    assert (pair.forward.hidden_layer_size_, pair.inverse.hidden_layer_size_) == (12, 16)


def test_body_map_history_zero(make_transitions):
    tr = make_transitions(600, history=0)
    pair = ModelPair.fit(tr, backend="knn", params={"n_neighbors": 3})
    res = pair.simulate(tr.state_hist, tr.state_next)
    assert tr.state_hist.shape == (600, 0, 3) and res.error.shape == (600,)
    assert pair.forward.n_features_in_ == 3 and pair.inverse.n_features_in_ == 3


def test_fit_empty_selection_is_model_error(make_transitions):
    tr = make_transitions(10).select(np.zeros(10, bool))
    with pytest.raises(ModelError, match="selection is empty"):
        ModelPair.fit(tr)
