"""Inverse-forward model pairs and internal simulation (thesis 4.2, Fig. 4.4).

Internal simulation of one transition: the inverse model turns (S(t-k..t-1), S(t)) into a motor command M*;
its efference copy goes to the forward model, which predicts the outcome S* from (S(t-k..t-1), M*); the error
compares S* with the desired or observed S(t). All of it is vectorised over frames.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from sklearn.base import clone

from sensorimotor.errors import ConfigError, ModelError
from sensorimotor.training._estimators import BACKENDS, ForwardModel, InverseModel

if TYPE_CHECKING:  # duck-typed at run time: anything with the Transitions attributes will do
    from sensorimotor.datasets.transitions import Transitions

ERRORS = ("euclidean", "mahalanobis")

# Hidden-layer sizes the thesis gives, keyed by (state, motor, history, role); everything else gets twice the
# input width. Self-other with kinesthetic teaching (4.3.4, configs A/B/C) and demonstrations (4.3.5).
THESIS_HIDDEN = {
    ("hand_xyz+arm_joints", "joint_velocity", 1, "forward"): 19,
    ("hand_xyz+arm_joints", "joint_velocity", 1, "inverse"): 19,
    ("hand_xyz+arm_joints", "joint_velocity", 2, "forward"): 26,
    ("hand_xyz+arm_joints", "joint_velocity", 2, "inverse"): 26,
    ("hand_xyz+arm_joints", "joint_velocity", 4, "forward"): 40,
    ("hand_xyz+arm_joints", "joint_velocity", 4, "inverse"): 40,
    ("hand_object", "hand_velocity", 1, "forward"): 12,
    ("hand_object", "hand_velocity", 1, "inverse"): 16,
}


def default_hidden(state: str, motor: str, history: int, role: str, n_inputs: int) -> int:
    """The MLP hidden-layer size for a model: the thesis' where it gives one, else 2 * `n_inputs`."""
    return THESIS_HIDDEN.get((state, motor, history, role), 2 * n_inputs)


@dataclass(frozen=True)
class PairSpec:
    """What a pair models: feature sets, history depth, object and per-dimension names.

    Attributes:
        state: state feature set (e.g. ``"hand_xyz"``); ds = `state_dim` dims.
        motor: motor feature set (e.g. ``"arm_targets"``); dm = `motor_dim` dims.
        history: k, past states fed to both models (0 = a body map).
        object: marker id of the object for the object sets, else None.
        state_names / motor_names: per-dimension names.
    """

    state: str
    motor: str
    history: int
    state_dim: int
    motor_dim: int
    object: str | None = None
    state_names: tuple[str, ...] = ()
    motor_names: tuple[str, ...] = ()

    @classmethod
    def from_transitions(cls, tr: Transitions) -> PairSpec:
        return cls(tr.state, tr.motor, int(tr.history), int(tr.state_next.shape[1]), int(tr.motor_prev.shape[1]),
                   tr.object, tuple(tr.state_names), tuple(tr.motor_names))

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["state_names"], d["motor_names"] = list(self.state_names), list(self.motor_names)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PairSpec:
        return cls(str(d["state"]), str(d["motor"]), int(d["history"]), int(d["state_dim"]), int(d["motor_dim"]),
                   d.get("object"), tuple(d.get("state_names", ())), tuple(d.get("motor_names", ())))


@dataclass(frozen=True)
class SimulationResult:
    """One internal simulation per frame.

    Attributes:
        motor: (n, dm) M*, the inverse model's command (the efference copy).
        predicted: (n, ds) S*, the forward model's predicted outcome of M*.
        error: (n,) distance between S* and the desired/observed S(t) (state units, or unitless Mahalanobis).
    """

    motor: np.ndarray
    predicted: np.ndarray
    error: np.ndarray


def state_covariance(states: np.ndarray) -> np.ndarray:
    """(ds, ds) covariance of (n, ds) states, for the Mahalanobis error."""
    states = np.asarray(states, dtype=np.float64)
    if len(states) < 2:
        raise ModelError(f"the Mahalanobis error needs at least 2 training states, got {len(states)}")
    return np.atleast_2d(np.cov(states, rowvar=False))


def residual_covariance(pair: ModelPair, transitions: Transitions) -> np.ndarray:
    """(ds, ds) covariance of `pair`'s simulation residuals S* - S(t) on `transitions` (normally its training set).

    With it as the pair's covariance, the Mahalanobis error measures a frame's simulation error in units of the
    pair's own typical error on what it learnt, per state dimension and correlation (thesis 4.3.5), rather than
    in units of the spread of the states themselves (`state_covariance`).
    """
    res = pair.simulate(transitions.state_hist, transitions.state_next)
    return state_covariance(res.predicted - np.asarray(transitions.state_next, dtype=np.float64))


@dataclass
class ModelPair:
    """A forward and an inverse model of the same spec, with the error used in simulation.

    Attributes:
        forward: fitted `ForwardModel` (or any regressor), X (n, k*ds+dm) -> (n, ds).
        inverse: fitted `InverseModel`, X (n, k*ds+ds) -> (n, dm).
        spec: what the pair models.
        error: ``"euclidean"`` or ``"mahalanobis"``.
        covariance: (ds, ds) covariance of the training states S(t); needed for Mahalanobis.
        name: label used in competitions (default: ``"<state>|<motor>|k<history>"``).
        info: provenance written to the artifact (dataset fingerprint, sessions, metrics, split, ...).
    """

    forward: Any
    inverse: Any
    spec: PairSpec
    error: str = "euclidean"
    covariance: np.ndarray | None = None
    name: str = ""
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.error not in ERRORS:
            raise ConfigError(f"error kind {self.error!r} is unknown: use one of {', '.join(map(repr, ERRORS))}")
        if self.covariance is not None:
            self.covariance = np.atleast_2d(np.asarray(self.covariance, dtype=np.float64))
            ds = self.spec.state_dim
            if self.covariance.shape != (ds, ds):
                raise ModelError(f"covariance has shape {self.covariance.shape}, the state {self.spec.state!r} "
                                 f"needs ({ds}, {ds})")
        if self.error == "mahalanobis" and self.covariance is None:
            raise ConfigError("the Mahalanobis error needs the covariance of the training states: pass "
                              "covariance= or build the pair with ModelPair.fit")
        if not self.name:
            self.name = f"{self.spec.state}|{self.spec.motor}|k{self.spec.history}"
        # Pseudo-inverse: a state set with a constant or collinear dimension must not make the error infinite.
        self._precision = None if self.covariance is None else np.linalg.pinv(self.covariance, hermitian=True)

    @classmethod
    def fit(cls, transitions: Transitions, *, backend: str | None = None, params: Any = None,
            error: str = "euclidean", name: str = "", random_state: int | None = None,
            forward: Any = None, inverse: Any = None) -> ModelPair:
        """Fit both models on `transitions` and estimate the state covariance.

        Args:
            transitions: the training transitions (n ≥ 1 rows).
            backend: ``"knn"`` or ``"mlp"`` (default: the backend of typed `params`, else ``"knn"``; ignored
                when `forward`/`inverse` estimators are given).
            params: the backend's hyperparameters shared by both models: `KnnParams`/`MlpParams`
                (`training.backends`, checked), or a mapping of estimator keywords (e.g. ``{"n_neighbors": 11}``);
                an MLP without ``hidden_layer_size`` gets the thesis topology or twice the input width.
            error: ``"euclidean"`` or ``"mahalanobis"``.
            name: label of the pair.
            random_state: seed of the MLPs (unless `params` sets one).
            forward / inverse: unfitted estimators to clone instead of building them from `backend`.
        """
        from sensorimotor.training.backends import KnnParams, MlpParams, estimator_kwargs, make_params

        backend = backend or getattr(params, "backend", None) or "knn"
        if backend not in BACKENDS:
            raise ConfigError(f"backend {backend!r} is unknown: use one of {', '.join(map(repr, BACKENDS))}")
        if isinstance(params, (KnnParams, MlpParams)):
            kwargs = estimator_kwargs(make_params(backend, params))
        else:  # a mapping of estimator keywords, checked by the estimator's fit
            kwargs = {**(params or {}), "backend": backend}
        if len(transitions) == 0:
            raise ModelError(f"no transitions to train on ({transitions.state} -> {transitions.motor}, "
                             f"history {transitions.history}): the selection is empty")
        spec = PairSpec.from_transitions(transitions)
        Xf, yf = transitions.forward_xy()
        Xi, yi = transitions.inverse_xy()
        models = []
        for role, template, X in (("forward", forward, Xf), ("inverse", inverse, Xi)):
            if template is not None:
                models.append(clone(template))
                continue
            p = {"random_state": random_state, **kwargs}
            if backend == "mlp" and p.get("hidden_layer_size") is None:
                p["hidden_layer_size"] = default_hidden(spec.state, spec.motor, spec.history, role, X.shape[1])
            models.append((ForwardModel if role == "forward" else InverseModel)(**p))
        fwd, inv = models
        fwd.fit(Xf, yf)
        inv.fit(Xi, yi)
        return cls(fwd, inv, spec, error=error, covariance=state_covariance(transitions.state_next)
                   if len(transitions) > 1 else None, name=name)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(n,) row-wise distance between (n, ds) state arrays, with the pair's error kind."""
        d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
        if self.error == "euclidean":
            return np.sqrt(np.einsum("ni,ni->n", d, d))
        return np.sqrt(np.maximum(np.einsum("ni,ij,nj->n", d, self._precision, d), 0.0))

    def _check(self, S_hist: np.ndarray, S_next: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k, ds = self.spec.history, self.spec.state_dim
        S_next = np.asarray(S_next, dtype=np.float64)
        S_hist = np.asarray(S_hist, dtype=np.float64)
        if S_next.ndim != 2 or S_next.shape[1] != ds:
            raise ModelError(f"S_next has shape {S_next.shape}, pair {self.name!r} needs (n, {ds})")
        n = len(S_next)
        if S_hist.ndim == 3 and S_hist.shape[1:] == (k, ds) and len(S_hist) == n:
            return S_hist.reshape(n, k * ds), S_next
        if S_hist.ndim == 2 and S_hist.shape == (n, k * ds):
            return S_hist, S_next
        raise ModelError(f"S_hist has shape {S_hist.shape}, pair {self.name!r} (history {k}, state dim {ds}) "
                         f"needs ({n}, {k}, {ds}) or ({n}, {k * ds})")

    def simulate(self, S_hist: np.ndarray, S_next: np.ndarray) -> SimulationResult:
        """Internal simulation, vectorised over frames.

        Args:
            S_hist: (n, k, ds) or (n, k*ds) past states S(t-k..t-1), oldest first.
            S_next: (n, ds) desired or observed states S(t).

        Returns:
            M* = inverse(S_hist, S_next), S* = forward(S_hist, M*), error = distance(S*, S_next).
        """
        hist, nxt = self._check(S_hist, S_next)
        motor = np.asarray(self.inverse.predict(np.hstack([hist, nxt]))).reshape(len(nxt), -1)
        predicted = np.asarray(self.forward.predict(np.hstack([hist, motor]))).reshape(len(nxt), -1)
        return SimulationResult(motor, predicted, self.distance(predicted, nxt))

    def simulate_transitions(self, tr: Transitions) -> SimulationResult:
        """`simulate` on the (S(t-k..t-1), S(t)) of `tr`."""
        return self.simulate(tr.state_hist, tr.state_next)

    def predict_forward(self, S_hist: np.ndarray, motor: np.ndarray) -> np.ndarray:
        """(n, ds) forward prediction S* from (n, k, ds) past states and (n, dm) motor commands."""
        hist, _ = self._check(S_hist, np.zeros((len(motor), self.spec.state_dim)))
        return np.asarray(self.forward.predict(np.hstack([hist, motor]))).reshape(len(motor), -1)
