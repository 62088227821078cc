"""Model artifacts from someone else: pair.json checked, skops files bounded and re-validated after loading
like freshly fitted models (issue 9, DESIGN §11). One line each, nothing outside the named paths changes."""

from __future__ import annotations

import json
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import skops.io as sio
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.errors import ArtifactError
from sensorimotor.training import ModelPair, load_pair, save_pair
from sensorimotor.training._artifacts import TRUSTED_TYPES, _sha256


def _save(tmp_path: Path, make_transitions, backend: str = "knn") -> Path:
    tr = make_transitions(200, history=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pair = ModelPair.fit(tr, backend=backend, params={"max_iter": 5, "n_neighbors": 3}, random_state=0)
    return save_pair(pair, tmp_path / "model")


def _rehash(out: Path) -> None:
    meta = json.loads((out / "pair.json").read_text())
    for fname in ("forward.skops", "inverse.skops"):
        meta["files"][fname]["sha256"] = _sha256(out / fname)
    (out / "pair.json").write_text(json.dumps(meta))


def _tamper(out: Path, role: str, **attrs) -> None:
    """Change attributes of a saved estimator and record the new hash, as a careful attacker would."""
    path = out / f"{role}.skops"
    model = sio.load(path, trusted=list(TRUSTED_TYPES))
    for name, value in attrs.items():
        target = model
        *parents, last = name.split(".")
        for p in parents:
            target = getattr(target, p)
        setattr(target, last, value)
    sio.dump(model, path)
    _rehash(out)


def _edit_meta(out: Path, edit) -> None:
    meta = json.loads((out / "pair.json").read_text())
    edit(meta)
    (out / "pair.json").write_text(json.dumps(meta))


def _refused(out: Path, text: str, guard) -> None:
    with pytest.raises(ArtifactError) as exc:
        load_pair(out)
    assert text in str(exc.value) and "\n" not in str(exc.value), str(exc.value)
    guard.assert_unchanged()


KNN_CASES = {
    "huge-k": ("forward", {"n_neighbors": 10**9}, "n_neighbors=1000000000 needs at least as many training samples"),
    "negative-k": ("inverse", {"n_neighbors": -3}, "n_neighbors (k) of InverseModel must be an integer >= 1, got -3"),
    "backend": ("forward", {"backend": "gpu"}, "backend 'gpu' of ForwardModel is unknown: use one of 'knn', 'mlp'"),
    "weights": ("forward", {"weights": "evil"}, "weights 'evil' of ForwardModel is unknown"),
    "threads": ("inverse", {"n_jobs": 10**6}, "n_jobs of InverseModel must be -1, None or an integer from 1 to"),
    "width": ("forward", {"n_features_in_": 7}, "n_features_in_ must be 6 (the pair's inputs), got 7"),
    "base": ("forward", {"base_X_": np.zeros((5, 9))}, "base_X_ must be a float array of shape ('n', 6)"),
    "base-y": ("inverse", {"base_y_": np.zeros((3, 3))}, "base_y_ must be a float array of shape (200, 3)"),
    "nan": ("forward", {"x_scaler_.scale_": np.full(6, np.nan)}, "scale_ holds NaN or Inf"),
}


@pytest.mark.parametrize("case", list(KNN_CASES))
def test_loaded_knn_models_are_revalidated(case: str, tmp_path: Path, make_transitions, outside) -> None:
    out = _save(tmp_path, make_transitions)
    role, attrs, text = KNN_CASES[case]
    _tamper(out, role, **attrs)
    _refused(out, text, outside())


MLP_CASES = {
    "activation": ("forward", {"mlp_.out_activation_": "softmax"}, "tanh hidden units and an identity output"),
    "coefs": ("inverse", {"mlp_.coefs_": [np.zeros((6, 2)), np.zeros((2, 3))]}, "mlp_.coefs_[0] must be"),
    "hidden": ("forward", {"hidden_layer_size_": 10**9}, "hidden_layer_size_ must be an integer from 1 to"),
}


@pytest.mark.parametrize("case", list(MLP_CASES))
def test_loaded_mlp_models_are_revalidated(case: str, tmp_path: Path, make_transitions, outside) -> None:
    out = _save(tmp_path, make_transitions, "mlp")
    role, attrs, text = MLP_CASES[case]
    _tamper(out, role, **attrs)
    _refused(out, text, outside())


def test_swapped_forward_and_inverse_files_are_refused(tmp_path: Path, make_transitions, outside) -> None:
    out = _save(tmp_path, make_transitions)
    (out / "forward.skops").rename(out / "tmp.skops")
    (out / "inverse.skops").rename(out / "forward.skops")
    (out / "tmp.skops").rename(out / "inverse.skops")
    _rehash(out)
    _refused(out, "holds a InverseModel, expected a ForwardModel (files swapped?)", outside())


META_CASES = {
    "no-spec": (lambda m: m.pop("spec"), "the required key 'spec' is missing"),
    "no-files": (lambda m: m.pop("files"), "the required key 'files' is missing"),
    "spec-type": (lambda m: m.update(spec=[1, 2]), "spec must be an object"),
    "history": (lambda m: m["spec"].update(history=10**9), "spec.history must be an integer from 0 to 64"),
    "dims": (lambda m: m["spec"].update(state_dim=-1), "spec.state_dim must be an integer from 1 to 1024"),
    "backend": (lambda m: m.update(backend="gpu"), "backend 'gpu' is unknown"),
    "error": (lambda m: m.update(error="cosine"), "error 'cosine' is unknown"),
    "sha": (lambda m: m["files"]["forward.skops"].update(sha256="../../x"), "files.forward.skops.sha256 must be 64"),
    "cov": (lambda m: m.update(covariance=[[1, 2], [3, 4]]), "covariance must be a finite 3 x 3 matrix"),
    "sessions": (lambda m: m.update(sessions="all"), "sessions must be a JSON list"),
    "not-object": (lambda m: None, "format_version None"),
}


@pytest.mark.parametrize("case", list(META_CASES))
def test_pair_json_is_checked_before_use(case: str, tmp_path: Path, make_transitions, outside) -> None:
    out = _save(tmp_path, make_transitions)
    edit, text = META_CASES[case]
    if case == "not-object":
        (out / "pair.json").write_text("[1, 2, 3]")
    else:
        _edit_meta(out, edit)
    _refused(out, text, outside())


def test_a_zip_bomb_in_a_skops_file_is_refused_before_inflating(tmp_path: Path, make_transitions, outside) -> None:
    out = _save(tmp_path, make_transitions)
    with zipfile.ZipFile(out / "forward.skops", "w", compression=zipfile.ZIP_DEFLATED) as z, \
            z.open("schema.json", "w", force_zip64=True) as f:
        block = bytes(1 << 20)
        for _ in range(120):  # 120 MiB of zeros: a ~120 KB file
            f.write(block)
    assert (out / "forward.skops").stat().st_size < 1 << 20
    _rehash(out)
    _refused(out, "would inflate to 125829120 bytes, more than 104857600", outside())


@pytest.fixture()
def real_model(small_dataset: Path, tmp_path: Path) -> Path:
    out = tmp_path / "model"
    res = CliRunner().invoke(app, ["train", "--dataset", str(small_dataset), "--state", "hand_xyz", "--motor",
                                   "arm_targets", "--k", "3", "--test-fraction", "0.34", "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    return out


def test_evaluate_and_replay_refuse_a_hostile_model_in_one_line(real_model: Path, small_dataset: Path,
                                                                tmp_path: Path, outside, one_line) -> None:
    _tamper(real_model, "forward", n_neighbors=10**9)
    guard = outside(small_dataset, real_model, tmp_path / "r.rrd")
    runner = CliRunner()
    one_line(runner.invoke(app, ["evaluate", str(real_model), "--dataset", str(small_dataset), "-q"]), 1,
             "forward.skops", "n_neighbors=1000000000 needs at least as many training samples")
    one_line(runner.invoke(app, ["replay", str(small_dataset), "-m", str(real_model), "-o", str(tmp_path / "r.rrd"),
                                 "-q"]), 1, "n_neighbors=1000000000")
    guard.assert_unchanged()


def test_unscaled_models_load_and_a_mismatched_scaler_is_refused(tmp_path: Path, make_transitions, outside) -> None:
    tr = make_transitions(200, history=1)
    pair = ModelPair.fit(tr, backend="knn", params={"n_neighbors": 3, "scale_inputs": False})
    out = save_pair(pair, tmp_path / "model")
    np.testing.assert_array_equal(load_pair(out).simulate_transitions(tr).error, pair.simulate_transitions(tr).error)
    _tamper(out, "forward", scale_inputs=True)
    _refused(out, "mean_ must be a float array of shape (6,), got NoneType", outside())
