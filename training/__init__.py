"""sensorimotor.training: internal models (forward/inverse), pairs, internal simulation, competition, artifacts."""

from sensorimotor.training._estimators import ForwardModel, InverseModel

__all__ = ["ForwardModel", "InverseModel"]
