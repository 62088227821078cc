"""Small generated transitions for the training tests."""

from __future__ import annotations

import numpy as np
import pytest

from sensorimotor.datasets.transitions import Transitions


def linear_transitions(n: int = 400, *, history: int = 1, ds: int = 3, dm: int = 3, seed: int = 0,
                       sessions: int = 4, noise: float = 0.0, state: str = "hand_xyz",
                       motor: str = "hand_displacement") -> Transitions:
    """S(t) = S(t-1) + M(t-1) @ B (B invertible when ds == dm), uniform random S and M, `sessions` sessions."""
    rng = np.random.default_rng(seed)
    B = np.eye(dm, ds) + 0.2 * rng.normal(size=(dm, ds))
    hist = rng.uniform(-1, 1, size=(n, history, ds))
    motor_prev = rng.uniform(-0.5, 0.5, size=(n, dm))
    last = hist[:, -1] if history else np.zeros((n, ds))
    nxt = last + motor_prev @ B + noise * rng.normal(size=(n, ds))
    session = np.array([f"babble-{i % sessions:012x}" for i in range(n)])
    return Transitions(state, motor, history, None, hist, motor_prev, nxt, session,
                       np.arange(n, dtype=np.int64), tuple(f"s{i}" for i in range(ds)),
                       tuple(f"m{i}" for i in range(dm)))


@pytest.fixture
def make_transitions():
    return linear_transitions


def pytest_collection_modifyitems(config, items):
    # Short MLP fits in tests stop before convergence on purpose.
    for item in items:
        if "tests/training" in str(item.fspath):
            item.add_marker(pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning"))


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory):
    """A real dataset: three 6 s RW babbling sessions of the left arm and one of the right (do not modify)."""
    from sensorimotor.datasets import ConvertConfig, convert
    from sensorimotor.recorder.loop.session import BabbleConfig, record_session

    folder = tmp_path_factory.mktemp("training-recordings")
    paths = []
    for seed, arm in enumerate(("left", "left", "left", "right")):
        path = folder / f"{arm}-{seed}.mcap"
        record_session(BabbleConfig(arm=arm, strategy="rw", duration=6.0, seed=seed), path)
        paths.append(path)
    root = tmp_path_factory.mktemp("training-ds") / "ds"
    convert(ConvertConfig(tuple(paths), root))
    return root
