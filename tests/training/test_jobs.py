"""TOML job files, splits and job checks."""

from __future__ import annotations

import numpy as np
import pytest

from sensorimotor.errors import ConfigError, FeatureError, ModelError
from sensorimotor.training.jobs import JobConfig, parse_jobs, run_job, split_transitions

BASE = 'dataset = "ds"\nstate = "hand_xyz"\nmotor = "arm_targets"\n'


def test_grid_is_a_cartesian_product_and_jobs_are_added():
    jobs = parse_jobs(BASE + '[grid]\nk = [5, 11, 55]\nweights = ["uniform", "distance"]\n'
                      '[[job]]\nname = "mlp"\nbackend = "mlp"\nhidden = 19\n')
    assert len(jobs) == 7
    assert [(j.k, j.weights) for j in jobs[:6]] == [(5, "uniform"), (5, "distance"), (11, "uniform"),
                                                     (11, "distance"), (55, "uniform"), (55, "distance")]
    assert jobs[6].backend == "mlp" and jobs[6].hidden == 19 and jobs[6].state == "hand_xyz"
    assert len({j.name for j in jobs}) == 7


def test_jobs_only_file_uses_top_level_as_defaults(tmp_path):
    jobs = parse_jobs(BASE + 'history = 2\n[[job]]\nname = "a"\n[[job]]\nname = "b"\nhistory = 4\n',
                      base_dir=tmp_path)
    assert [(j.name, j.history) for j in jobs] == [("a", 2), ("b", 4)]
    assert jobs[0].dataset == str(tmp_path / "ds")


@pytest.mark.parametrize("text, exc, match", [
    (BASE + "neighbours = 5\n", ConfigError, "unknown key 'neighbours': valid keys are dataset, state"),
    (BASE + '[[job]]\nbackend = "mlp"\nlr = 1\n', ConfigError, "job 1: unknown key 'lr'"),
    (BASE + 'k = "five"\n', ConfigError, "k must be int, got 'five'"),
    (BASE + 'split = "random"\n', ConfigError, "split 'random' is unknown: use one of 'session', 'time'"),
    ('dataset = "ds"\nstate = "hand"\nmotor = "arm_targets"\n', FeatureError,
     "unknown state feature set 'hand': valid sets are hand_xyz"),
    ('dataset = "ds"\nmotor = "arm_targets"\n', ConfigError, "state is required"),
    (BASE + "[grid]\nk = 5\n", ConfigError, "grid.k must be a non-empty list"),
    (BASE + "[[job]]\nk = 5\n[[job]]\nk = 5\n", ConfigError, "several jobs are named"),
    (BASE + "k = [\n", ConfigError, "is not valid TOML"),
])
def test_bad_job_files(text, exc, match):
    with pytest.raises(exc, match=match):
        parse_jobs(text)


def test_session_split_is_seeded_and_disjoint(make_transitions):
    tr = make_transitions(400, sessions=10)
    a = split_transitions(tr, "session", 0.2, seed=3)
    b = split_transitions(tr, "session", 0.2, seed=3)
    assert a.test_sessions == b.test_sessions and len(a.test_sessions) == 2
    assert not set(a.train.session) & set(a.test.session)
    assert len(a.train) + len(a.test) == 400


def test_time_split_holds_out_the_end_of_each_session(make_transitions):
    tr = make_transitions(400, sessions=1)
    s = split_transitions(tr, "time", 0.25, seed=0)
    assert len(s.test) == 100 and s.test.frame.min() > s.train.frame.max()
    with pytest.raises(ConfigError, match='single session .* set split = "time"'):
        split_transitions(tr, "session", 0.25, seed=0)


class FakeDataset:
    """What run_job uses of a Dataset."""

    fingerprint = "fake0123456789ab"

    def __init__(self, tr, frames=None):
        self.tr, self.frames = tr, frames or {}

    def transitions(self, state, motor, history, *, where=None, object=None):
        return self.tr

    def select(self, where):
        return self.frames


def test_nan_in_features_is_a_model_error(tmp_path, make_transitions):
    tr = make_transitions(100)
    tr.motor_prev[7, 1] = np.nan
    cfg = JobConfig(dataset="ds", state="hand_xyz", motor="hand_displacement")
    with pytest.raises(ModelError, match=r"1 of 100 transitions have NaN or inf in the motor \('hand_displ"):
        run_job(cfg, tmp_path / "m", dataset=FakeDataset(tr))


def test_run_job_on_fake_dataset_writes_artifact_with_provenance(tmp_path, make_transitions):
    from sensorimotor.training import load_pair

    cfg = JobConfig(dataset="ds", state="hand_xyz", motor="hand_displacement", k=3, seed=1)
    res = run_job(cfg, tmp_path / "m", dataset=FakeDataset(make_transitions(500, sessions=5)))
    pair = load_pair(res.path)
    assert pair.info["dataset"] == "fake0123456789ab" and len(pair.info["test_sessions"]) == 1
    assert res.metrics["n_train"] + res.metrics["n_test"] == 500 and res.metrics["unit"] == "mm"
    assert res.metrics["forward"]["mean"] > 0


def test_real_dataset_job(tmp_path, small_dataset):
    cfg = JobConfig(dataset=str(small_dataset), state="hand_xyz", motor="arm_targets", where="arm = 'left'",
                    k=3, test_fraction=0.34)
    res = run_job(cfg, tmp_path / "m")
    assert res.metrics["n_test"] > 0 and len(res.metrics) > 0
    # Forward errors of a 3-NN on a few seconds of babbling: centimetres, not metres.
    assert 0 < res.metrics["forward"]["median"] < 100


def test_same_seed_same_artifact_predictions(tmp_path, make_transitions):
    from sensorimotor.training import load_pair

    tr = make_transitions(400, sessions=5)
    cfg = JobConfig(dataset="ds", state="hand_xyz", motor="hand_displacement", backend="mlp", max_iter=20, seed=4)
    a = load_pair(run_job(cfg, tmp_path / "a", dataset=FakeDataset(tr)).path)
    b = load_pair(run_job(cfg, tmp_path / "b", dataset=FakeDataset(tr)).path)
    assert a.info["test_sessions"] == b.info["test_sessions"]
    np.testing.assert_array_equal(a.simulate_transitions(tr).predicted, b.simulate_transitions(tr).predicted)


def test_the_choices_written_out_in_jobs_equal_the_estimators_own():
    """jobs.py names them without importing scikit-learn (a usage error answers before it loads)."""
    from sensorimotor.training import _estimators, _knn, _pair, jobs

    assert (jobs.BACKENDS, jobs.WEIGHTS, jobs.ERRORS) == (_estimators.BACKENDS, _knn.WEIGHTS, _pair.ERRORS)
