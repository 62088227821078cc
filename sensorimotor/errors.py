"""The project's exceptions. Library code raises these; only the CLI formats them.

`UsageError` and its subclasses are the user's mistake (bad flag, bad config): the CLI exits 2.
Every other `SensorimotorError` is a failure on valid input (damaged file, failed job): exit 1.
"""

from __future__ import annotations


class SensorimotorError(Exception):
    """Base of every error the project raises on purpose."""

    exit_code = 1


class UsageError(SensorimotorError, ValueError):
    """A value given by the user is invalid (names the value and the valid choices)."""

    exit_code = 2


class ConfigError(UsageError):
    """A configuration (flags, TOML job) is invalid."""


class OutputExistsError(UsageError):
    """An output path exists and `--force` was not given."""


class InputFileError(SensorimotorError):
    """An input file cannot be read: missing, empty, not MCAP, truncated, corrupted, foreign schemas."""


class RecordingError(SensorimotorError):
    """The simulation or the MCAP writer failed while recording."""


class DatasetError(SensorimotorError):
    """A dataset is missing, locked, inconsistent or of another format version."""


class FormatVersionError(DatasetError):
    """A dataset's `format_version` is not the one this version supports."""


class FeatureError(UsageError):
    """An unknown feature set, or one a session cannot provide."""


class ModelError(SensorimotorError):
    """Training or prediction failed (empty selection, NaN in features, ...)."""


class ArtifactError(SensorimotorError):
    """A model artifact is untrusted, tampered, or does not match the dataset."""


class ReplayError(SensorimotorError):
    """A replay cannot be written."""
