"""residual_covariance: the Mahalanobis error in units of a pair's own simulation residuals, against scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import mahalanobis
from sklearn.linear_model import LinearRegression

from sensorimotor.errors import ModelError
from sensorimotor.training import ModelPair, PairSpec, residual_covariance


class _Tr:
    """The Transitions attributes residual_covariance reads."""

    def __init__(self, hist, nxt):
        self.state_hist, self.state_next = hist, nxt


def noisy_forward_pair():
    """Inverse M = S(t) - S(t-1) exactly; forward S(t-1) + M + a fixed per-sample offset learnt as a linear
    function of S(t-1) (so the residuals are known: offset(S(t-1)) = S(t-1) @ A)."""
    A = np.array([[0.2, -0.1], [0.05, 0.3]])
    rng = np.random.default_rng(0)
    prev, m = rng.normal(size=(200, 2)), rng.normal(size=(200, 2))
    fwd = LinearRegression().fit(np.hstack([prev, m]), prev + m + prev @ A)
    inv = LinearRegression().fit(np.hstack([prev, prev + m]), m)
    return ModelPair(fwd, inv, PairSpec("hand_xyz", "hand_displacement", 1, 2, 2)), A


def test_residual_covariance_is_the_covariance_of_s_star_minus_s():
    pair, A = noisy_forward_pair()
    rng = np.random.default_rng(1)
    hist, nxt = rng.normal(size=(300, 1, 2)), rng.normal(size=(300, 2))
    cov = residual_covariance(pair, _Tr(hist, nxt))
    # oracle: the residual of each transition is S(t-1) @ A (the forward model's learnt offset)
    np.testing.assert_allclose(cov, np.cov(hist[:, 0] @ A, rowvar=False), rtol=1e-8, atol=1e-12)


def test_mahalanobis_with_the_residual_covariance_matches_scipy():
    pair, _ = noisy_forward_pair()
    rng = np.random.default_rng(2)
    hist, nxt = rng.normal(size=(300, 1, 2)), rng.normal(size=(300, 2))
    cov = residual_covariance(pair, _Tr(hist, nxt))
    maha = ModelPair(pair.forward, pair.inverse, pair.spec, error="mahalanobis", covariance=cov)
    th, tn = rng.normal(size=(25, 1, 2)), rng.normal(size=(25, 2))
    res = maha.simulate(th, tn)
    VI = np.linalg.inv(cov)
    np.testing.assert_allclose(res.error, [mahalanobis(p, t, VI) for p, t in zip(res.predicted, tn)], rtol=1e-9)


def test_residual_covariance_needs_two_transitions():
    pair, _ = noisy_forward_pair()
    with pytest.raises(ModelError, match="at least 2 training states, got 1"):
        residual_covariance(pair, _Tr(np.zeros((1, 1, 2)), np.zeros((1, 2))))
