"""Inverse -> forward -> executed on the simulated robot: targets inside the babbled workspace are reached."""

from __future__ import annotations

import numpy as np

from sensorimotor.datasets import open_dataset
from sensorimotor.datasets.convert import ConvertConfig, convert
from sensorimotor.recorder.execute import SimExecutor
from sensorimotor.recorder.session import BabbleConfig, record_session
from sensorimotor.training import ModelPair


def test_body_map_reaches_babbled_targets_within_a_few_cm(tmp_path):
    train, test = tmp_path / "train.mcap", tmp_path / "test.mcap"
    record_session(BabbleConfig(arm="left", strategy="rw", duration=120, seed=3), train)
    record_session(BabbleConfig(arm="left", strategy="rw", duration=40, seed=4), test)
    convert(ConvertConfig(inputs=(train, test), out=tmp_path / "ds"))
    ds = open_dataset(tmp_path / "ds")
    fit = ds.transitions(state="hand_xyz", motor="arm_joints", history=0, where="source_file = 'train.mcap'")
    held = ds.transitions(state="hand_xyz", motor="arm_joints", history=0, where="source_file = 'test.mcap'")
    assert len(fit) > 500 and len(held) > 50
    pair = ModelPair.fit(fit, backend="knn", params={"n_neighbors": 5})
    sim = pair.simulate(held.state_hist, held.state_next)
    reached = SimExecutor("left").execute(sim.motor, motor_set="arm_joints")
    executed = np.linalg.norm(reached - held.state_next, axis=1)
    assert np.median(executed) < 0.05  # a few cm
    # and the internal simulation predicts that outcome: S* lies near where the robot really got to
    assert np.median(np.linalg.norm(sim.predicted - reached, axis=1)) < 0.05
