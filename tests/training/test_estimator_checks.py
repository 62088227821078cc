"""scikit-learn's estimator checks on both models and both backends."""

import pytest
from sklearn.utils.estimator_checks import parametrize_with_checks

from sensorimotor.training import ForwardModel, InverseModel

ESTIMATORS = [
    ForwardModel(),
    InverseModel(weights="distance"),
    ForwardModel(backend="mlp", max_iter=300, random_state=0),
    InverseModel(backend="mlp", max_iter=300, random_state=0),
]


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@parametrize_with_checks(ESTIMATORS)
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)
