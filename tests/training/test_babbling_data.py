"""Oracle tests on real babbling data: the body map learns with more samples and reaches babbled targets."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import spearmanr

from sensorimotor.datasets import open_dataset
from sensorimotor.datasets.convert import ConvertConfig, convert
from sensorimotor.recorder.world.execute import SimExecutor
from sensorimotor.recorder.loop.session import BabbleConfig, record_session
from sensorimotor.training import ModelPair
from sensorimotor.training._evaluate import learning_curve


@pytest.fixture(scope="module")
def body_map_data(tmp_path_factory):
    """Hand position <- 4 arm joints (history 0): 2 min of RW to learn from, 40 s of another seed to test on."""
    tmp = tmp_path_factory.mktemp("babbling")
    train, test = tmp / "train.mcap", tmp / "test.mcap"
    record_session(BabbleConfig(arm="left", strategy="rw", duration=120, seed=3), train)
    record_session(BabbleConfig(arm="left", strategy="rw", duration=40, seed=4), test)
    convert(ConvertConfig(inputs=(train, test), out=tmp / "ds"))
    ds = open_dataset(tmp / "ds")
    fit = ds.transitions(state="hand_xyz", motor="arm_joints", history=0, where="source_file = 'train.mcap'")
    held = ds.transitions(state="hand_xyz", motor="arm_joints", history=0, where="source_file = 'test.mcap'")
    assert len(fit) > 500 and len(held) > 50
    return fit, held


def test_knn_forward_error_drops_as_samples_grow(body_map_data):
    fit, _ = body_map_data
    # held out: a seeded fifth of the session's 2-second blocks (neighbouring frames are near-duplicates, and a
    # random walk's last minutes may lie where its first ones never went)
    blocks = fit.frame // 50
    rng = np.random.default_rng(0)
    test_blocks = rng.choice(np.unique(blocks), size=len(np.unique(blocks)) // 5, replace=False)
    is_test = np.isin(blocks, test_blocks)
    train, test = fit.select(~is_test), fit.select(is_test)
    pair = ModelPair.fit(train, backend="knn", params={"n_neighbors": 5})
    rows = learning_curve(pair, train, test, seed=0, points=6)
    n = [r["n_train"] for r in rows]
    err = [r["forward_mean"] for r in rows]
    assert n == sorted(n) and n[-1] == len(train)
    assert err[-1] < 0.6 * err[0]  # far better with all the samples than with ten
    assert spearmanr(n, err).statistic < -0.8  # and falling almost monotonically


def test_body_map_reaches_babbled_targets_within_a_few_cm(body_map_data):
    fit, held = body_map_data
    pair = ModelPair.fit(fit, backend="knn", params={"n_neighbors": 5})
    sim = pair.simulate(held.state_hist, held.state_next)
    reached = SimExecutor("left").execute(sim.motor, motor_set="arm_joints")
    executed = np.linalg.norm(reached - held.state_next, axis=1)
    assert np.median(executed) < 0.05  # a few cm
    # and the internal simulation predicts that outcome: S* lies near where the robot really got to
    assert np.median(np.linalg.norm(sim.predicted - reached, axis=1)) < 0.05
