"""sensorimotor.experiments: the thesis' experiments reproduced end to end (DESIGN §8).

Public API::

    from pathlib import Path
    from sensorimotor.experiments import EXPERIMENTS, RunOptions, run_experiment
    run_experiment(EXPERIMENTS["pointing"], RunOptions(out=Path("out/pointing"), seed=0, quick=True))

Each run records its sessions, converts, trains, evaluates and writes report.md, results.json, PNG figures and
replay/replay.rrd into its folder (see `runner`). The names are imported on first use, so that importing the package's
CLI module stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sensorimotor._lazy import lazy_package

_EXPORTS = {**dict.fromkeys(("EXPERIMENTS", "Experiment", "get_experiment"), "sensorimotor.experiments.registry"),
            **dict.fromkeys(("RunOptions", "run_experiment"), "sensorimotor.experiments.runner")}

if TYPE_CHECKING:
    from sensorimotor.experiments.registry import EXPERIMENTS, Experiment, get_experiment
    from sensorimotor.experiments.runner import RunOptions, run_experiment

lazy_package(__name__)

__all__ = ["EXPERIMENTS", "Experiment", "RunOptions", "get_experiment", "run_experiment"]
