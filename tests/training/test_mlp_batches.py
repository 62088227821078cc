"""`training._mlp_batches.numpy_batches`: the MLP's minibatches taken as plain numpy rows give bit-identical
weights to scikit-learn's own `_safe_indexing`, the fast path is the one the fit takes, other inputs go to
scikit-learn's function, and the module is restored afterwards."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from sklearn.neural_network import MLPRegressor
from sklearn.neural_network import _multilayer_perceptron as mlp

from sensorimotor.training import ForwardModel
from sensorimotor.training._mlp_batches import numpy_batches


def _data(n: int = 700, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 5))
    y = np.column_stack([np.sin(X[:, 0]) + 0.1 * X[:, 1], X[:, 2] * X[:, 3]])
    return X, y


def _fit(X: np.ndarray, y: np.ndarray) -> MLPRegressor:
    m = MLPRegressor(hidden_layer_sizes=(7,), activation="tanh", solver="adam", batch_size=64, max_iter=6,
                     tol=0.0, n_iter_no_change=100, random_state=11)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return m.fit(X, y)


def _weights(m: MLPRegressor) -> list[np.ndarray]:
    return [*m.coefs_, *m.intercepts_]


def test_same_weights_as_sklearns_indexing() -> None:
    X, y = _data()
    plain = _fit(X, y)
    with numpy_batches():
        fast = _fit(X, y)
    assert plain.n_iter_ == fast.n_iter_ == 6
    assert plain.loss_curve_ == fast.loss_curve_
    for a, b in zip(_weights(plain), _weights(fast), strict=True):
        assert np.array_equal(a, b)  # bit for bit, not approximately
    # and the weights moved: a fit that did nothing would also be "identical"
    assert not np.allclose(plain.coefs_[0], _fit(X, y[::-1]).coefs_[0])


def test_the_fit_takes_the_numpy_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """Inside, scikit-learn's function is never called for the batches; outside it is called once per batch."""
    calls = []
    original = mlp._safe_indexing

    def spy(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    dots = []
    original_dot = mlp.safe_sparse_dot

    def dot_spy(*args, **kwargs):
        dots.append(1)
        return original_dot(*args, **kwargs)

    monkeypatch.setattr(mlp, "_safe_indexing", spy)
    monkeypatch.setattr(mlp, "safe_sparse_dot", dot_spy)
    X, y = _data(640)
    _fit(X, y)
    assert len(calls) == 6 * 10  # 6 epochs of 640 / 64 batches
    assert len(dots) >= 6 * 10 * 4  # per batch: 2 layers forward, 1 delta back, 2 weight gradients
    calls.clear()
    dots.clear()
    with numpy_batches():
        assert mlp._safe_indexing is not spy
        _fit(X, y)
    assert calls == [] and dots == []
    assert mlp._safe_indexing is spy and mlp.safe_sparse_dot is dot_spy  # restored


def test_our_estimator_uses_it_and_restores(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    original = mlp._safe_indexing
    monkeypatch.setattr(mlp, "_safe_indexing", lambda *a, **k: calls.append(1) or original(*a, **k))
    spy = mlp._safe_indexing
    X, y = _data(300)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ForwardModel(backend="mlp", hidden_layer_size=4, max_iter=3, random_state=0).fit(X, y)
    assert calls == [] and mlp._safe_indexing is spy


def test_other_inputs_go_to_sklearn() -> None:
    from scipy import sparse

    X, _ = _data(20)
    idx = np.array([4, 1, 1, 9])
    with numpy_batches():
        take = mlp._safe_indexing
        assert np.array_equal(take(X, idx), X[idx])
        assert take(X, idx).flags.c_contiguous
        got = take(sparse.csr_matrix(X), idx)  # sparse: scikit-learn's own function
        assert sparse.issparse(got) and np.array_equal(got.toarray(), X[idx])
        assert take([10, 11, 12], np.array([2, 0])) == [12, 10]  # a list: scikit-learn's own function
        cols = np.array([4, 0])
        assert np.array_equal(take(X, cols, axis=1), X[:, cols])  # columns: passed on with the keyword


def test_dense_products_are_matmul_others_go_to_sklearn() -> None:
    from scipy import sparse

    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(9, 4)), rng.normal(size=(4, 3))
    with numpy_batches():
        dot = mlp.safe_sparse_dot
        assert dot is not dot.__wrapped__
        assert np.array_equal(dot(a, b), a @ b)
        got = dot(sparse.csr_matrix(a), b)  # sparse: scikit-learn's own function
        assert np.allclose(got, a @ b)
        assert np.allclose(dot(a[None], b), np.tensordot(a[None], b, axes=[-1, -2]))  # 3-D: its own branch
        s = sparse.csr_matrix(a)
        dense = dot(s, sparse.csr_matrix(b), dense_output=True)  # keyword: passed on
        assert isinstance(dense, np.ndarray) and np.allclose(dense, a @ b)


def test_reentrant() -> None:
    original = (mlp._safe_indexing, mlp.safe_sparse_dot)
    with numpy_batches():
        inner = (mlp._safe_indexing, mlp.safe_sparse_dot)
        assert inner[0] is not original[0] and inner[1] is not original[1]
        with numpy_batches():
            assert (mlp._safe_indexing, mlp.safe_sparse_dot) == inner
        assert (mlp._safe_indexing, mlp.safe_sparse_dot) == inner  # the outer user is still inside
    assert (mlp._safe_indexing, mlp.safe_sparse_dot) == original
