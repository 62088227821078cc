"""sensorimotor.training: internal models (forward/inverse), pairs, internal simulation, competition, artifacts,
training jobs.

Public API::

    from sensorimotor.training import ModelPair, compete, save_pair, load_pair
    pair = ModelPair.fit(ds.transitions(state="hand_xyz", motor="arm_targets", history=1), backend="knn")
    result = pair.simulate(S_hist, S_next)      # M*, S*, error per frame

The names are imported on first use (scikit-learn and skops take seconds to import; the CLI must not wait).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sensorimotor._lazy import lazy_package

_EXPORTS = {
    **dict.fromkeys(("TRUSTED_TYPES", "load_pair", "read_metadata", "save_pair"), "sensorimotor.training._artifacts"),
    **dict.fromkeys(("Competition", "compete"), "sensorimotor.training._compete"),
    **dict.fromkeys(("ForwardModel", "InverseModel"), "sensorimotor.training._estimators"),
    **dict.fromkeys(("Executor", "evaluate_pair", "learning_curve", "write_learning_curve"),
                    "sensorimotor.training._evaluate"),
    **dict.fromkeys(("ModelPair", "PairSpec", "SimulationResult", "residual_covariance",
                     "state_covariance"), "sensorimotor.training._pair"),
    **dict.fromkeys(("JobConfig", "JobResult", "load_jobs", "parse_jobs", "run_job", "run_jobs"),
                    "sensorimotor.training.jobs"),
    "evaluate_artifact": "sensorimotor.training.evaluation",
    **dict.fromkeys(("KnnParams", "MlpParams"), "sensorimotor.training.backends"),
}

if TYPE_CHECKING:
    from sensorimotor.training._artifacts import TRUSTED_TYPES, load_pair, read_metadata, save_pair
    from sensorimotor.training._compete import Competition, compete
    from sensorimotor.training._estimators import ForwardModel, InverseModel
    from sensorimotor.training._evaluate import Executor, evaluate_pair, learning_curve, write_learning_curve
    from sensorimotor.training._pair import (ModelPair, PairSpec, SimulationResult, residual_covariance,
                                               state_covariance)
    from sensorimotor.training.backends import KnnParams, MlpParams
    from sensorimotor.training.evaluation import evaluate_artifact
    from sensorimotor.training.jobs import JobConfig, JobResult, load_jobs, parse_jobs, run_job, run_jobs

lazy_package(__name__)

# Left out on purpose: the k-NN helpers in `_knn` and the thesis topology table in `_pair` (implementation).
__all__ = [
    "TRUSTED_TYPES",
    "Competition",
    "Executor",
    "ForwardModel",
    "InverseModel",
    "JobConfig",
    "JobResult",
    "KnnParams",
    "MlpParams",
    "ModelPair",
    "PairSpec",
    "SimulationResult",
    "compete",
    "evaluate_artifact",
    "evaluate_pair",
    "learning_curve",
    "load_jobs",
    "load_pair",
    "parse_jobs",
    "read_metadata",
    "residual_covariance",
    "run_job",
    "run_jobs",
    "save_pair",
    "state_covariance",
    "write_learning_curve",
]
