"""The backend registry: typed params checked in one line, the trusted types, the fitted-state checks, and the
same estimators from typed params as from the keywords they stand for."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from sensorimotor.errors import ArtifactError, ConfigError
from sensorimotor.training.backends import (BACKENDS, KnnParams, MlpParams, estimator_kwargs, get_backend,
                                            make_params, trusted_types)


def test_make_params_types_and_checks_in_one_line():
    assert make_params("knn", {"n_neighbors": 11}) == KnnParams(11)
    assert make_params("mlp", {"hidden_layer_size": 12, "max_iter": 50}) == MlpParams(12, max_iter=50)
    with pytest.raises(ConfigError, match=r"^'k' is not a knn parameter: use n_neighbors, weights, scale_inputs$"):
        make_params("knn", {"k": 5})
    with pytest.raises(ConfigError, match=r"^backend 'svm' is unknown: use one of 'knn', 'mlp'$"):
        get_backend("svm")
    with pytest.raises(ConfigError, match=r"^job 'x': n_neighbors \(k\) must be an integer from 1"):
        make_params("knn", {"n_neighbors": 0}, "job 'x': ")
    with pytest.raises(ConfigError, match="hidden_layer_size must be an integer from 1 to 65536 or None"):
        MlpParams(hidden_layer_size=10**9).check()
    with pytest.raises(ConfigError, match="learning_rate_init must be a number > 0, got 0"):
        MlpParams(learning_rate_init=0).check()
    with pytest.raises(ConfigError, match="weights 'median' is unknown"):
        KnnParams(weights="median").check()
    with pytest.raises(ConfigError, match="MlpParams given for backend 'knn': use KnnParams"):
        make_params("knn", MlpParams())


def test_trusted_types_are_the_estimators_and_each_backends_own():
    assert trusted_types() == ("sensorimotor.training._estimators.ForwardModel",
                               "sensorimotor.training._estimators.InverseModel",
                               "sklearn.neural_network._stochastic_optimizers.AdamOptimizer")
    from sensorimotor.training import TRUSTED_TYPES

    assert TRUSTED_TYPES == trusted_types()
    from sensorimotor.training._estimators import BACKENDS as ESTIMATOR_BACKENDS

    assert ESTIMATOR_BACKENDS == tuple(BACKENDS) == ("knn", "mlp")


@pytest.mark.parametrize("params", [KnnParams(3, scale_inputs=False), MlpParams(6, max_iter=30, tol=1e-3)])
def test_typed_params_fit_the_same_pair_as_their_keywords(params, make_transitions):
    from sensorimotor.training import ModelPair

    tr = make_transitions(200, ds=3, dm=2)
    typed = ModelPair.fit(tr, params=params, random_state=0)
    kw = {k: v for k, v in estimator_kwargs(params).items() if k != "backend"}
    plain = ModelPair.fit(tr, backend=params.backend, params=kw, random_state=0)
    assert typed.forward.backend == params.backend
    np.testing.assert_array_equal(typed.simulate_transitions(tr).error, plain.simulate_transitions(tr).error)
    # the registry's fitted-state check passes a fitted model and names what is wrong with a tampered one
    b = get_backend(params.backend)
    b.check_fitted(typed.forward, 5, 3, "model file 'f'")
    if params.backend == "knn":
        bad = replace(params, n_neighbors=10**6)
        typed.forward.n_neighbors = bad.n_neighbors
        with pytest.raises(ArtifactError, match=r"^model file 'f': n_neighbors=1000000 needs at least"):
            b.check_fitted(typed.forward, 5, 3, "model file 'f'")
    else:
        with pytest.raises(ArtifactError, match=r"^model file 'f': mlp_.coefs_\[0\] must be a finite float array"):
            b.check_fitted(typed.forward, 6, 3, "model file 'f'")


def test_job_config_uses_the_registry():
    from sensorimotor.training import JobConfig

    job = JobConfig(dataset="ds", state="hand_xyz", motor="arm_targets", backend="mlp", hidden=7, max_iter=9)
    assert job.backend_params() == MlpParams(7, max_iter=9, tol=1e-4, batch_size=128, learning_rate_init=3e-3,
                                             alpha=1e-4)
    assert JobConfig(dataset="ds", state="hand_xyz", motor="arm_targets", k=11).backend_params() == KnnParams(11)
    with pytest.raises(ConfigError, match="batch_size must be an integer >= 1, got 0"):
        JobConfig(dataset="ds", state="hand_xyz", motor="arm_targets", backend="mlp", batch_size=0).validate()
