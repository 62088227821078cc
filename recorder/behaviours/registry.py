"""The session kinds the recorder knows: kind -> the behaviour built from that kind's config.

One explicit dict (no registration by import side effect). Adding a kind is one module with its config and
behaviour, one entry here, and its `record` command.
"""

from __future__ import annotations

from collections.abc import Callable
from types import MappingProxyType
from typing import Any

from sensorimotor.recorder.behaviours.attention import AttentionBehaviour
from sensorimotor.recorder.behaviours.babbling import BabblingBehaviour
from sensorimotor.recorder.behaviours.behaviour import Behaviour
from sensorimotor.recorder.behaviours.demonstration import DemonstrationBehaviour
from sensorimotor.recorder.behaviours.exploration import ExplorationBehaviour
from sensorimotor.recorder.behaviours.teaching import TeachingBehaviour
from sensorimotor.recorder.behaviours.trajectory import TrajectoryBehaviour

BEHAVIOURS: MappingProxyType[str, Callable[[Any], Behaviour]] = MappingProxyType({
    "babble": BabblingBehaviour,
    "teach": TeachingBehaviour,
    "trajectory": TrajectoryBehaviour,
    "demo": DemonstrationBehaviour,
    "explore": ExplorationBehaviour,
    "attend": AttentionBehaviour,
})
