"""sensorimotor.training: internal models (forward/inverse), pairs, internal simulation, competition, artifacts."""

from sensorimotor.training._artifacts import load_pair, read_metadata, save_pair
from sensorimotor.training._compete import Competition, compete
from sensorimotor.training._estimators import ForwardModel, InverseModel
from sensorimotor.training._pair import ModelPair, PairSpec, SimulationResult, state_covariance

__all__ = [
    "Competition",
    "ForwardModel",
    "InverseModel",
    "ModelPair",
    "PairSpec",
    "SimulationResult",
    "compete",
    "load_pair",
    "read_metadata",
    "save_pair",
    "state_covariance",
]
