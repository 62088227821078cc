"""ForwardModel / InverseModel against oracles: brute-force k-NN, LinearRegression, exact recall."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.linear_model import LinearRegression
from sklearn.neighbors import KNeighborsRegressor
from sklearn.preprocessing import StandardScaler

from sensorimotor.errors import ConfigError
from sensorimotor.training import ForwardModel, InverseModel


@pytest.mark.parametrize("k", [1, 5, 11])
@pytest.mark.parametrize("weights", ["uniform", "distance"])
@pytest.mark.parametrize("outputs", [1, 3])
def test_knn_matches_bruteforce_kneighbors(k, weights, outputs):
    rng = np.random.default_rng(k)
    X = rng.normal(size=(2000, 5)) * [1, 10, 0.1, 3, 1]  # continuous: no distance ties
    y = rng.normal(size=(2000, outputs)).squeeze()
    Q = rng.normal(size=(300, 5)) * [1, 10, 0.1, 3, 1]
    ours = ForwardModel(n_neighbors=k, weights=weights).fit(X, y).predict(Q)
    scaler = StandardScaler().fit(X)
    brute = KNeighborsRegressor(n_neighbors=k, weights=weights, algorithm="brute").fit(scaler.transform(X), y)
    assert ours.shape == y[:300].shape
    np.testing.assert_allclose(ours, brute.predict(scaler.transform(Q)), rtol=1e-9, atol=1e-12)


def test_knn_without_input_scaling_is_plain_euclidean_kneighbors():
    rng = np.random.default_rng(7)
    X = rng.normal(size=(1500, 3)) * [1, 10, 0.1]  # anisotropic: scaling would change the neighbours
    y = rng.normal(size=(1500, 4))
    Q = rng.normal(size=(200, 3)) * [1, 10, 0.1]
    ours = InverseModel(n_neighbors=5, scale_inputs=False).fit(X, y).predict(Q)
    brute = KNeighborsRegressor(n_neighbors=5, algorithm="brute").fit(X, y).predict(Q)
    np.testing.assert_allclose(ours, brute, rtol=1e-9, atol=1e-12)
    scaled = InverseModel(n_neighbors=5).fit(X, y).predict(Q)
    assert not np.allclose(scaled, brute)


def test_knn_distance_weights_recall_training_points_exactly():
    rng = np.random.default_rng(1)
    X = rng.uniform(size=(500, 4))
    y = np.sin(X @ [1.0, 2.0, 3.0, 4.0])
    pred = InverseModel(n_neighbors=7, weights="distance").fit(X, y).predict(X[:50])
    np.testing.assert_array_equal(pred, y[:50])


def test_knn_error_bounded_on_smooth_linear_system():
    rng = np.random.default_rng(2)
    A = np.array([[1.0, -0.5, 0.2], [0.3, 0.8, -1.0], [0.0, 0.4, 0.6]])
    X = rng.uniform(-1, 1, size=(20000, 3))
    Q = rng.uniform(-0.8, 0.8, size=(500, 3))
    pred = ForwardModel(n_neighbors=5).fit(X, X @ A).predict(Q)
    # 20,000 points in a 2-unit cube: neighbours lie within ~0.1, the map's gain is < 2.
    assert np.abs(pred - Q @ A).max() < 0.15


def test_mlp_matches_linear_regression_on_linear_system():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 3))
    X = rng.uniform(-1, 1, size=(3000, 4))
    y = X @ A + [0.5, -1.0, 2.0]
    Q = rng.uniform(-1, 1, size=(500, 4))
    mlp = ForwardModel(backend="mlp", max_iter=300, tol=1e-7, random_state=0).fit(X, y)
    lin = LinearRegression().fit(X, y).predict(Q)
    assert mlp.hidden_layer_size_ == 8  # twice the input width
    rel = np.abs(mlp.predict(Q) - lin) / y.std()
    # tanh units bend a little near the edges of the training cube: bound the mean tightly, the max loosely.
    assert rel.mean() < 0.01 and rel.max() < 0.1, (rel.mean(), rel.max())


def test_mlp_is_deterministic_given_random_state():
    rng = np.random.default_rng(4)
    X, y = rng.normal(size=(300, 3)), rng.normal(size=(300, 2))
    a = InverseModel(backend="mlp", max_iter=30, random_state=7).fit(X, y).predict(X)
    b = InverseModel(backend="mlp", max_iter=30, random_state=7).fit(X, y).predict(X)
    np.testing.assert_array_equal(a, b)


def test_hyperparameters_are_stored_unchanged_and_hidden_size_honoured():
    m = ForwardModel(backend="mlp", hidden_layer_size=19, max_iter=5, random_state=0)
    assert m.get_params()["hidden_layer_size"] == 19
    m.fit(np.random.default_rng(0).normal(size=(50, 11)), np.zeros((50, 7)))
    assert m.mlp_.hidden_layer_sizes == (19,) and m.mlp_.activation == "tanh"


@pytest.mark.parametrize("params, match", [
    ({"backend": "svm"}, "backend 'svm' of ForwardModel is unknown: use one of 'knn', 'mlp'"),
    ({"weights": "gauss"}, "weights 'gauss' of ForwardModel is unknown: use one of 'uniform', 'distance'"),
    ({"n_neighbors": 0}, "n_neighbors"),
])
def test_bad_hyperparameters_raise_config_error(params, match):
    with pytest.raises(ConfigError, match=match):
        ForwardModel(**params).fit(np.zeros((10, 2)), np.zeros(10))


def test_knn_pickle_free_state_drops_the_tree():
    m = ForwardModel().fit(np.random.default_rng(0).normal(size=(20, 2)), np.zeros(20))
    assert "_tree" not in m.__getstate__()
