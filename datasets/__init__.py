"""sensorimotor.datasets: session logs (MCAP) -> Parquet datasets, feature sets, transitions, LeRobot export.

Public API::

    from sensorimotor.datasets import open_dataset, convert, ConvertConfig
    ds = open_dataset("ds")
    tr = ds.transitions(state="hand_xyz", motor="arm_joints", history=1, where="arm = 'left'")

The names are imported on first use (PyArrow and DuckDB are slow to import; the CLI must not wait).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sensorimotor._lazy import lazy_package

_EXPORTS = {
    **dict.fromkeys(("ConvertConfig", "ConvertReport", "FileOutcome", "convert"), "sensorimotor.datasets.convert"),
    **dict.fromkeys(("Dataset", "open_dataset"), "sensorimotor.datasets.dataset"),
    **dict.fromkeys(("FEATURE_SETS", "FeatureSet", "get_feature_set"), "sensorimotor.datasets.features"),
    "FORMAT_VERSION": "sensorimotor.datasets.format",
    "export_lerobot": "sensorimotor.datasets.lerobot",
    "upgrade_dataset": "sensorimotor.datasets.legacy",
    **dict.fromkeys(("merge_datasets", "remove_sessions"), "sensorimotor.datasets.surgery"),
    "Transitions": "sensorimotor.datasets.transitions",
    "validate_dataset": "sensorimotor.datasets.validate",
}

if TYPE_CHECKING:
    from sensorimotor.datasets.convert import ConvertConfig, ConvertReport, FileOutcome, convert
    from sensorimotor.datasets.dataset import Dataset, open_dataset
    from sensorimotor.datasets.features import FEATURE_SETS, FeatureSet, get_feature_set
    from sensorimotor.datasets.format import FORMAT_VERSION
    from sensorimotor.datasets.legacy import upgrade_dataset
    from sensorimotor.datasets.lerobot import export_lerobot
    from sensorimotor.datasets.surgery import merge_datasets, remove_sessions
    from sensorimotor.datasets.transitions import Transitions
    from sensorimotor.datasets.validate import validate_dataset

lazy_package(__name__)

__all__ = [
    "FEATURE_SETS", "FORMAT_VERSION", "ConvertConfig", "ConvertReport", "Dataset", "FeatureSet", "FileOutcome",
    "Transitions", "convert", "export_lerobot", "get_feature_set", "merge_datasets", "open_dataset",
    "remove_sessions", "upgrade_dataset", "validate_dataset",
]
