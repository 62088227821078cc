"""Artifacts: round trip, tampering, untrusted types, dataset checks."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import skops.io as sio

import sensorimotor
from sensorimotor.errors import ArtifactError, OutputExistsError
from sensorimotor.training import ForwardModel, ModelPair, load_pair, read_metadata, save_pair
from sensorimotor.training._artifacts import _sha256


class Sneaky(ForwardModel):
    """A subclass nobody trusted."""



def _fit(make_transitions, backend):
    tr = make_transitions(600, history=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pair = ModelPair.fit(tr, backend=backend, params={"max_iter": 20, "n_neighbors": 3},
                             error="mahalanobis", random_state=0, name="left")
    pair.info.update(dataset="fp-123", sessions=["babble-000000000000"], metrics={"forward_mean": 0.01})
    return tr, pair


@pytest.mark.parametrize("backend", ["knn", "mlp"])
def test_round_trip_predicts_identically(tmp_path, make_transitions, backend):
    tr, pair = _fit(make_transitions, backend)
    out = save_pair(pair, tmp_path / "model")
    assert sorted(p.name for p in out.iterdir()) == ["forward.skops", "inverse.skops", "pair.json"]
    meta = read_metadata(out)
    assert meta["spec"]["state"] == "hand_xyz" and meta["spec"]["history"] == 2
    assert meta["backend"] == backend and meta["error"] == "mahalanobis"
    assert meta["dataset"] == "fp-123" and meta["sessions"] == ["babble-000000000000"]
    assert meta["package_version"] == sensorimotor.__version__
    assert meta["files"]["forward.skops"]["sha256"] == _sha256(out / "forward.skops")
    assert meta["hyperparameters"]["forward"]["n_neighbors"] == 3
    loaded = load_pair(out)
    a, b = pair.simulate_transitions(tr), loaded.simulate_transitions(tr)
    np.testing.assert_array_equal(a.motor, b.motor)
    np.testing.assert_array_equal(a.predicted, b.predicted)
    np.testing.assert_array_equal(a.error, b.error)
    np.testing.assert_array_equal(loaded.covariance, pair.covariance)
    assert loaded.spec == pair.spec and loaded.name == "left"


def test_existing_directory_needs_overwrite(tmp_path, make_transitions):
    _, pair = _fit(make_transitions, "knn")
    save_pair(pair, tmp_path / "m")
    with pytest.raises(OutputExistsError, match="--force"):
        save_pair(pair, tmp_path / "m")
    save_pair(pair, tmp_path / "m", overwrite=True)


def test_tampered_file_is_refused(tmp_path, make_transitions):
    _, pair = _fit(make_transitions, "knn")
    out = save_pair(pair, tmp_path / "m")
    data = bytearray((out / "inverse.skops").read_bytes())
    data[-10] ^= 0xFF
    (out / "inverse.skops").write_bytes(bytes(data))
    with pytest.raises(ArtifactError, match=r"inverse\.skops' was modified: its sha256"):
        load_pair(out)


def test_untrusted_type_is_refused_even_with_matching_hash(tmp_path, make_transitions):
    tr, pair = _fit(make_transitions, "knn")
    out = save_pair(pair, tmp_path / "m")
    X, y = tr.forward_xy()
    sio.dump(Sneaky().fit(X, y), out / "forward.skops")
    meta = json.loads((out / "pair.json").read_text())
    meta["files"]["forward.skops"]["sha256"] = _sha256(out / "forward.skops")
    (out / "pair.json").write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match=r"untrusted types .*Sneaky: refusing to load it"):
        load_pair(out)


def test_missing_or_foreign_directory(tmp_path):
    with pytest.raises(ArtifactError, match="pair.json is missing"):
        load_pair(tmp_path)
    (tmp_path / "pair.json").write_text('{"format_version": 99}')
    with pytest.raises(ArtifactError, match="has format version sensorimotor-pair/99, newer than"):
        load_pair(tmp_path)


class FakeDataset:
    feature_sets = {"hand_xyz": 3, "arm_joints": 4}


def test_dataset_that_cannot_provide_the_features_is_refused(tmp_path, make_transitions):
    _, pair = _fit(make_transitions, "knn")
    out = save_pair(pair, tmp_path / "m")
    with pytest.raises(ArtifactError, match="motor feature set 'hand_displacement', which the dataset cannot"):
        load_pair(out, dataset=FakeDataset())


def test_dataset_registry_refuses_unknown_set_or_wrong_dims(tmp_path, make_transitions):
    _, pair = _fit(make_transitions, "knn")
    out = save_pair(pair, tmp_path / "m")
    load_pair(out, dataset=object())  # hand_xyz (3) -> hand_displacement (3): the registry provides both
    meta = json.loads((out / "pair.json").read_text())
    meta["spec"]["motor_dim"] = 4
    (out / "pair.json").write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match="has 4 dims for motor feature set 'hand_displacement', the dataset's has 3"):
        load_pair(out, dataset=object())
    meta["spec"]["state"] = "hand_xyzw"
    (out / "pair.json").write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match="state feature set 'hand_xyzw', which the dataset cannot provide"):
        load_pair(out, dataset=object())
