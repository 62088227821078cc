"""sensorimotor.experiments: the thesis' experiments reproduced end to end (DESIGN §8).

Public API::

    from pathlib import Path
    from sensorimotor.experiments import EXPERIMENTS, RunOptions, run_experiment
    run_experiment(EXPERIMENTS["pointing"], RunOptions(out=Path("out/pointing"), seed=0, quick=True))

Each run records its sessions, converts, trains, evaluates and writes report.md, results.json, PNG figures and
replay.rrd into its folder (see `runner`). The names are loaded on first use, so that importing the package's
CLI module stays cheap.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_LAZY = {"EXPERIMENTS": "registry", "Experiment": "registry", "get_experiment": "registry",
         "RunOptions": "runner", "run_experiment": "runner"}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(f"sensorimotor.experiments.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'sensorimotor.experiments' has no attribute {name!r}")
