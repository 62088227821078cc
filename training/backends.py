"""The learners of an internal model, in one registry: each backend's typed hyperparameters, the extra types its
artifacts may contain (skops' trusted list), and the checks of its fitted state on a loaded artifact.

`KnnParams` and `MlpParams` are the one vocabulary of hyperparameters: `JobConfig` (and so `train` and its flags),
`ModelPair.fit` and every experiment config use them (``n_neighbors`` is k everywhere). Adding a backend means a
params class, an entry in `BACKENDS` and the estimator's `fit`/`predict` branch in `_estimators`.

Light on purpose (no scikit-learn import): experiment configs import it at CLI start-up.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from sensorimotor.errors import ConfigError

WEIGHTS = ("uniform", "distance")
MAX_NEIGHBORS = 1 << 20
MAX_HIDDEN = 1 << 16


def _int(value: Any, lo: int, hi: int) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and lo <= value <= hi


def _num(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


@dataclass(frozen=True)
class KnnParams:
    """The thesis' knowledge base: the mean of the k nearest stored transitions.

    Attributes:
        n_neighbors: k (1 to 2^20, and at most the training samples).
        weights: "uniform" mean, or weighted by 1/distance.
        scale_inputs: standardise each input by the training set's mean and SD; False searches the plain
            Euclidean distance of the inputs in their units (the thesis' knowledge base).
    """

    n_neighbors: int = 5
    weights: str = "uniform"
    scale_inputs: bool = True

    backend = "knn"

    def check(self, where: str = "") -> KnnParams:
        if not _int(self.n_neighbors, 1, MAX_NEIGHBORS):
            raise ConfigError(f"{where}n_neighbors (k) must be an integer from 1 to {MAX_NEIGHBORS}, got "
                              f"{self.n_neighbors!r}")
        if self.weights not in WEIGHTS:
            raise ConfigError(f"{where}weights {self.weights!r} is unknown: use one of {', '.join(map(repr, WEIGHTS))}")
        if not isinstance(self.scale_inputs, bool):
            raise ConfigError(f"{where}scale_inputs must be true or false, got {self.scale_inputs!r}")
        return self

    def label(self) -> str:
        return f"{self.n_neighbors}-NN"


@dataclass(frozen=True)
class MlpParams:
    """A one-hidden-layer tanh MLP trained with mini-batch Adam (`sklearn.neural_network.MLPRegressor`).

    Attributes:
        hidden_layer_size: hidden units; None = the thesis topology where it gives one, else twice the inputs.
        max_iter, tol, n_iter_no_change, early_stopping: when training stops (epochs).
        batch_size: mini-batch size (clipped to the sample count).
        learning_rate_init, alpha: Adam's step size and the L2 penalty.
        scale_inputs: standardise the inputs (the outputs always are).
    """

    hidden_layer_size: int | None = None
    max_iter: int = 500
    tol: float = 1e-4
    n_iter_no_change: int = 10
    early_stopping: bool = False
    batch_size: int = 128
    learning_rate_init: float = 3e-3
    alpha: float = 1e-4
    scale_inputs: bool = True

    backend = "mlp"

    def check(self, where: str = "") -> MlpParams:
        if self.hidden_layer_size is not None and not _int(self.hidden_layer_size, 1, MAX_HIDDEN):
            raise ConfigError(f"{where}hidden_layer_size must be an integer from 1 to {MAX_HIDDEN} or None (the "
                              f"default topology), got {self.hidden_layer_size!r}")
        for name in ("max_iter", "n_iter_no_change", "batch_size"):
            if not _int(getattr(self, name), 1, 10**9):
                raise ConfigError(f"{where}{name} must be an integer >= 1, got {getattr(self, name)!r}")
        for name in ("tol", "learning_rate_init", "alpha"):
            v = getattr(self, name)
            if not _num(v) or not v >= 0 or (name == "learning_rate_init" and not v > 0):
                raise ConfigError(f"{where}{name} must be a number {'> 0' if name == 'learning_rate_init' else '>= 0'}"
                                  f", got {v!r}")
        for name in ("early_stopping", "scale_inputs"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{where}{name} must be true or false, got {getattr(self, name)!r}")
        return self

    def label(self) -> str:
        return f"MLP{self.hidden_layer_size or ''}"


Params = KnnParams | MlpParams


@dataclass(frozen=True)
class Backend:
    """A registry entry: the params class, the types its estimators' skops files may hold beyond ours, and the
    check of a loaded estimator's fitted state, `check_fitted(model, n_in, n_out, where)` (raises ArtifactError
    "<where>: <what>")."""

    name: str
    params: type
    trusted_types: tuple[str, ...]
    check_fitted: Callable[[Any, int, int, str], None]


def _check_knn(model: Any, n_in: int, n_out: int, where: str) -> None:
    from sensorimotor.training._artifact_checks import _array, _fail

    base = _array(model, "base_X_", (None, n_in), where)
    _array(model, "base_y_", (len(base), n_out), where)
    k = model.n_neighbors
    if not 1 <= k <= len(base):  # the query would allocate k neighbours per row, and index past the base
        raise _fail(where, f"n_neighbors={k} needs at least as many training samples, got n_samples = {len(base)}")


def _check_mlp(model: Any, n_in: int, n_out: int, where: str) -> None:
    import numpy as np

    from sensorimotor.training._artifact_checks import _array, _fail, _short

    mlp = getattr(model, "mlp_", None)
    if type(mlp).__name__ != "MLPRegressor":
        raise _fail(where, f"mlp_ must be an MLPRegressor, got {type(mlp).__name__}")
    h = getattr(model, "hidden_layer_size_", None)
    if not _int(h, 1, MAX_HIDDEN):
        raise _fail(where, f"hidden_layer_size_ must be an integer from 1 to {MAX_HIDDEN}, got {_short(h)}")
    if mlp.activation != "tanh" or getattr(mlp, "out_activation_", None) != "identity":
        raise _fail(where, f"the MLP must use tanh hidden units and an identity output, got "
                           f"{_short(mlp.activation)} / {_short(getattr(mlp, 'out_activation_', None))}")
    coefs, intercepts = getattr(mlp, "coefs_", None), getattr(mlp, "intercepts_", None)
    if not (isinstance(coefs, list) and isinstance(intercepts, list) and len(coefs) == len(intercepts) == 2):
        raise _fail(where, "the MLP must have one hidden layer (two weight matrices)")
    for i, (want_w, want_b) in enumerate((((n_in, h), (h,)), ((h, n_out), (n_out,)))):
        for arrays, want, name in ((coefs, want_w, "coefs_"), (intercepts, want_b, "intercepts_")):
            a = arrays[i]
            if not isinstance(a, np.ndarray) or a.shape != want or a.dtype.kind != "f" or not np.isfinite(a).all():
                got = a.shape if isinstance(a, np.ndarray) else type(a).__name__
                raise _fail(where, f"mlp_.{name}[{i}] must be a finite float array of shape {want}, got {got}")
    if not isinstance(mlp.n_outputs_, numbers.Integral) or mlp.n_outputs_ != n_out:
        raise _fail(where, f"mlp_.n_outputs_ must be {n_out}, got {_short(mlp.n_outputs_)}")
    scaler = getattr(model, "y_scaler_", None)
    if type(scaler).__name__ != "StandardScaler":
        raise _fail(where, f"y_scaler_ must be a StandardScaler, got {type(scaler).__name__}")
    _array(scaler, "mean_", (n_out,), where)
    _array(scaler, "scale_", (n_out,), where)


#: Types every artifact may hold (our two estimators).
COMMON_TRUSTED = ("sensorimotor.training._estimators.ForwardModel", "sensorimotor.training._estimators.InverseModel")

BACKENDS: dict[str, Backend] = {
    "knn": Backend("knn", KnnParams, (), _check_knn),
    "mlp": Backend("mlp", MlpParams, ("sklearn.neural_network._stochastic_optimizers.AdamOptimizer",), _check_mlp),
}


def trusted_types() -> tuple[str, ...]:
    """Every type our artifacts may hold that skops does not trust by default (skops' trusted list)."""
    out = list(COMMON_TRUSTED)
    for b in BACKENDS.values():
        out += [t for t in b.trusted_types if t not in out]
    return tuple(out)


def get_backend(name: str) -> Backend:
    """The registry entry `name`.

    Raises:
        ConfigError: unknown name (the message lists the valid ones).
    """
    try:
        return BACKENDS[name]
    except (KeyError, TypeError):
        raise ConfigError(f"backend {name!r} is unknown: use one of {', '.join(map(repr, BACKENDS))}") from None


def make_params(backend: str, values: Mapping[str, Any] | Params | None = None, where: str = "") -> Params:
    """Typed, checked params of `backend` from a mapping of its field names (or params, returned checked).

    Raises:
        ConfigError: unknown backend, an unknown key (naming the valid ones), a bad value, or params of
            another backend.
    """
    b = get_backend(backend)
    if isinstance(values, (KnnParams, MlpParams)):
        if not isinstance(values, b.params):
            raise ConfigError(f"{where}{type(values).__name__} given for backend {backend!r}: use {b.params.__name__}")
        return values.check(where)
    names = [f.name for f in fields(b.params)]
    unknown = sorted(set(values or {}) - set(names))
    if unknown:
        raise ConfigError(f"{where}{unknown[0]!r} is not a {backend} parameter: use {', '.join(names)}")
    return b.params(**dict(values or {})).check(where)


def estimator_kwargs(params: Params) -> dict[str, Any]:
    """Keyword arguments of `ForwardModel`/`InverseModel` for `params` (with the backend)."""
    return {"backend": params.backend, **asdict(params)}
