"""Shared fixtures: short real recordings, made once per test session."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def record(tmp_path_factory):
    """Factory: record a babbling session (simulated seconds) once per distinct config and return its path."""
    from sensorimotor.recorder.session import BabbleConfig, record_session

    cache: dict[tuple, Path] = {}

    def make(arm: str = "left", strategy: str = "rw", duration: float = 4.0, seed: int = 0,
             tool: bool = False) -> Path:
        key = (arm, strategy, duration, seed, tool)
        if key not in cache:
            path = tmp_path_factory.mktemp("rec") / f"{arm}-{strategy}-{seed}{'-tool' if tool else ''}.mcap"
            record_session(BabbleConfig(arm=arm, strategy=strategy, duration=duration, seed=seed, tool=tool), path)
            cache[key] = path
        return cache[key]

    return make
