"""Fixtures: two real short recordings (left and right arm) and a dataset converted from them."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the logfactory helper beside this file

from sensorimotor.datasets import ConvertConfig, convert  # noqa: E402
from sensorimotor.recorder.loop.session import BabbleConfig, record_session  # noqa: E402


@pytest.fixture(scope="session")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """arm -> a 3 s RW babbling recording of that arm."""
    folder = tmp_path_factory.mktemp("recordings")
    out = {}
    for seed, arm in enumerate(("left", "right")):
        path = folder / f"{arm}.mcap"
        record_session(BabbleConfig(arm=arm, strategy="rw", duration=3.0, seed=seed), path)
        out[arm] = path
    return out


@pytest.fixture(scope="session")
def dataset_path(recordings: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A dataset of both recordings (do not modify: copy it first)."""
    root = tmp_path_factory.mktemp("ds") / "ds"
    report = convert(ConvertConfig(tuple(recordings.values()), root))
    assert len(report.added) == 2
    return root
