"""`ForwardModel` and `InverseModel`: scikit-learn regressors with a k-NN or an MLP backend.

Both are the same learner on different windows of the transitions (DESIGN §6):

- forward: X = [S(t-k..t-1), M(t-1)] -> y = S(t)
- inverse: X = [S(t-k..t-1), S(t)]   -> y = M(t-1)

The windowing lives in `Transitions.forward_xy()` / `inverse_xy()`, not in `fit`.
"""

from __future__ import annotations

import numbers
import warnings
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.neural_network import MLPRegressor
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted, validate_data

from sensorimotor.errors import ConfigError
from sensorimotor.training._knn import WEIGHTS, build_index, knn_predict
from sensorimotor.training._mlp_batches import numpy_batches
from sensorimotor.training.backends import BACKENDS as _REGISTRY

BACKENDS = tuple(_REGISTRY)
MAX_JOBS = 1024  # threads of a k-NN query


#: What scikit-learn's MLP warns when it catches a KeyboardInterrupt in `fit` (it then returns a half-trained model).
_INTERRUPTED = "Training interrupted by user"


def _fit_interruptible(mlp: MLPRegressor, X: np.ndarray, y: np.ndarray) -> None:
    """`mlp.fit(X, y)`, but a Ctrl-C during it raises KeyboardInterrupt instead of returning a half-trained model.

    scikit-learn catches the KeyboardInterrupt in its Adam loop and only warns, so a run would go on with an
    unfinished network; the warning is turned into an error here (the filter is restored afterwards, other
    warnings behave as before).
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=_INTERRUPTED, category=UserWarning)
        try:
            mlp.fit(X, y)
        except UserWarning as exc:
            if _INTERRUPTED not in str(exc):
                raise
            raise KeyboardInterrupt from None


class _InternalModel(RegressorMixin, BaseEstimator):
    """Shared implementation of the forward and inverse models (see their docstrings)."""

    _role = "internal"

    def __init__(self, *, backend="knn", n_neighbors=5, weights="uniform", n_jobs=-1, hidden_layer_size=None,
                 max_iter=500, tol=1e-4, early_stopping=False, batch_size=128, learning_rate_init=3e-3,
                 alpha=1e-4, n_iter_no_change=10, random_state=None, scale_inputs=True):
        self.backend = backend
        self.n_neighbors = n_neighbors
        self.weights = weights
        self.n_jobs = n_jobs
        self.hidden_layer_size = hidden_layer_size
        self.max_iter = max_iter
        self.tol = tol
        self.early_stopping = early_stopping
        self.batch_size = batch_size
        self.learning_rate_init = learning_rate_init
        self.alpha = alpha
        self.n_iter_no_change = n_iter_no_change
        self.random_state = random_state
        self.scale_inputs = scale_inputs

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    def _check_params(self) -> None:
        name = type(self).__name__
        if self.backend not in BACKENDS:
            raise ConfigError(f"backend {self.backend!r} of {name} is unknown: use one of "
                              f"{', '.join(map(repr, BACKENDS))}")
        if self.n_jobs is not None and (not isinstance(self.n_jobs, numbers.Integral) or isinstance(self.n_jobs, bool)
                                        or not (self.n_jobs == -1 or 1 <= self.n_jobs <= MAX_JOBS)):
            raise ConfigError(f"n_jobs of {name} must be -1, None or an integer from 1 to {MAX_JOBS}, got "
                              f"{self.n_jobs!r}")
        if self.backend == "knn":
            if not isinstance(self.n_neighbors, numbers.Integral) or self.n_neighbors < 1:
                raise ConfigError(f"n_neighbors (k) of {name} must be an integer >= 1, got {self.n_neighbors!r}")
            if self.weights not in WEIGHTS:
                raise ConfigError(f"weights {self.weights!r} of {name} is unknown: use one of "
                                  f"{', '.join(map(repr, WEIGHTS))}")
        elif self.hidden_layer_size is not None and (
                not isinstance(self.hidden_layer_size, numbers.Integral) or self.hidden_layer_size < 1):
            raise ConfigError(f"hidden_layer_size of {name} must be an integer >= 1 or None (twice the input "
                              f"width), got {self.hidden_layer_size!r}")

    def fit(self, X, y):
        """Fit the model.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Inputs, in the feature sets' SI units.
        y : array-like of shape (n_samples,) or (n_samples, n_outputs)
            Targets.

        Returns
        -------
        self : object
            The fitted model.
        """
        self._check_params()
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, dtype=np.float64)
        self._y_1d = y.ndim == 1
        y2 = y.reshape(len(y), -1).astype(np.float64)
        self.n_outputs_ = y2.shape[1]
        # Without scaling, k-NN uses the plain Euclidean distance of the inputs (the thesis' knowledge base, whose
        # inputs share one unit); with it, each input dimension counts by its spread.
        self.x_scaler_ = StandardScaler(with_mean=bool(self.scale_inputs), with_std=bool(self.scale_inputs)).fit(X)
        Xs = self.x_scaler_.transform(X)
        if self.backend == "knn":
            if len(Xs) < self.n_neighbors:
                raise ValueError(f"n_neighbors={self.n_neighbors} needs at least as many training samples, got "
                                 f"n_samples = {len(Xs)}")
            self.base_X_ = Xs
            self.base_y_ = y2
            self._tree = build_index(Xs)
            self.n_iter_ = 1  # one pass: the base is stored (sklearn's contract for estimators with max_iter)
        else:
            self.y_scaler_ = StandardScaler().fit(y2)
            self.hidden_layer_size_ = int(self.hidden_layer_size or 2 * X.shape[1])
            self.mlp_ = MLPRegressor(
                hidden_layer_sizes=(self.hidden_layer_size_,), activation="tanh", solver="adam",
                batch_size=int(min(self.batch_size, len(Xs))), learning_rate_init=self.learning_rate_init,
                alpha=self.alpha, max_iter=self.max_iter, tol=self.tol, early_stopping=self.early_stopping,
                n_iter_no_change=self.n_iter_no_change, random_state=self.random_state,
            )
            ys = self.y_scaler_.transform(y2)
            with numpy_batches():  # same weights, about half the time per epoch (_mlp_batches)
                _fit_interruptible(self.mlp_, Xs, ys[:, 0] if ys.shape[1] == 1 else ys)
            self.n_iter_ = self.mlp_.n_iter_
        return self

    def predict(self, X):
        """Predict the targets.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Inputs, laid out as in `fit`.

        Returns
        -------
        y : ndarray of shape (n_samples,) or (n_samples, n_outputs)
            float64, the shape of the `y` given to `fit`.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        out = self._predict_validated(X)
        return out[:, 0] if self._y_1d else out

    def _predict_validated(self, X: np.ndarray) -> np.ndarray:
        """(n, n_outputs) predictions for a validated float64 `X` (skips sklearn's checks: hot path)."""
        Xs = self.x_scaler_.transform(X)
        if self.backend == "knn":
            return knn_predict(self._index(), self.base_y_, Xs, self.n_neighbors, self.weights,
                               -1 if self.n_jobs is None else self.n_jobs)
        pred = self.mlp_.predict(Xs).reshape(len(Xs), -1)
        return self.y_scaler_.inverse_transform(pred)

    def _index(self):
        tree = self.__dict__.get("_tree")
        if tree is None:  # loaded from an artifact: the tree is rebuilt, never stored
            tree = self._tree = build_index(self.base_X_)
        return tree

    def __getstate__(self) -> dict[str, Any]:
        # The kd-tree is derived data: keep artifacts small and free of scipy internals.
        state = super().__getstate__()
        state.pop("_tree", None)
        return state


class ForwardModel(_InternalModel):
    """Forward model (predictor): X = [S(t-k..t-1), M(t-1)] -> S(t).

    Inputs are standardised (unless `scale_inputs=False`); the MLP backend standardises the outputs too.

    Parameters
    ----------
    backend : {"knn", "mlp"}, default="knn"
        The thesis' knowledge base + k-NN mean, or a one-hidden-layer tanh MLP trained with mini-batch Adam.
    n_neighbors : int, default=5
        k of the k-NN backend.
    weights : {"uniform", "distance"}, default="uniform"
        k-NN mean, or weighted by 1/distance.
    n_jobs : int or None, default=-1
        Threads for k-NN queries (-1 or None: all cores).
    hidden_layer_size : int or None, default=None
        MLP hidden units; None = twice the input width.
    max_iter, tol, early_stopping, batch_size, learning_rate_init, alpha, n_iter_no_change
        Passed to `sklearn.neural_network.MLPRegressor` (`batch_size` is clipped to the sample count).
    random_state : int, RandomState or None, default=None
        Seeds the MLP's initial weights, batches and validation split.
    scale_inputs : bool, default=True
        Standardise the inputs (each dimension counts by its spread); False keeps their units, so k-NN searches
        by the plain Euclidean distance, as the thesis' knowledge base does.

    Attributes
    ----------
    n_features_in_ : int
        k*ds + dm.
    n_outputs_ : int
        ds.
    n_iter_ : int
        MLP epochs run (1 for k-NN: the base is stored once).
    x_scaler_ : StandardScaler
        Input scaling.
    base_X_, base_y_ : ndarray of shape (n_samples, n_features_in_) and (n_samples, n_outputs_)
        The k-NN knowledge base (scaled inputs, raw targets); knn backend only.
    y_scaler_, mlp_, hidden_layer_size_ : StandardScaler, MLPRegressor, int
        MLP backend only.

    Examples
    --------
    >>> import numpy as np
    >>> from sensorimotor.training import ForwardModel
    >>> X = np.random.default_rng(0).normal(size=(100, 4))
    >>> ForwardModel(n_neighbors=3).fit(X, X[:, :3] + X[:, 3:]).predict(X[:2]).shape
    (2, 3)
    """

    _role = "forward"


class InverseModel(_InternalModel):
    """Inverse model (controller): X = [S(t-k..t-1), S(t)] -> M(t-1).

    Same parameters and attributes as `ForwardModel`; `n_features_in_` is k*ds + ds and `n_outputs_` is dm.

    Examples
    --------
    >>> import numpy as np
    >>> from sensorimotor.training import InverseModel
    >>> X = np.random.default_rng(0).normal(size=(100, 6))
    >>> InverseModel(backend="mlp", max_iter=20, random_state=0).fit(X, X[:, :2]).predict(X[:2]).shape
    (2, 2)
    """

    _role = "inverse"
