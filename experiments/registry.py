"""The experiments, in one explicit registry (no registration by import side effect)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from sensorimotor.errors import UsageError
from sensorimotor.experiments import (action_selection, pointing, recognition_demo, recognition_self, self_other,
                                     strategies, tool_use)


@dataclass(frozen=True)
class Experiment:
    """A registry entry: the experiment's module gives its name, texts, config and run function."""

    module: ModuleType

    @property
    def name(self) -> str:
        return self.module.NAME

    @property
    def title(self) -> str:
        return self.module.TITLE

    @property
    def thesis(self) -> str:
        return self.module.THESIS

    @property
    def target(self) -> str:
        return self.module.TARGET

    @property
    def config(self) -> Callable[..., Any]:
        return self.module.config

    @property
    def run(self) -> Callable[..., Any]:
        return self.module.run


#: name -> experiment, in the order `run all` runs them.
EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (
    Experiment(strategies),
    Experiment(pointing),
    Experiment(action_selection),
    Experiment(tool_use),
    Experiment(self_other),
    Experiment(recognition_self),
    Experiment(recognition_demo),
)}


def get_experiment(name: str) -> Experiment:
    """The experiment called `name`.

    Raises:
        UsageError: unknown name (the message lists the valid names).
    """
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise UsageError(f"unknown experiment {name!r}: valid experiments are {', '.join(EXPERIMENTS)}, all") from None
