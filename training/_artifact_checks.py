"""Checks of a model artifact from someone else: pair.json's fields, the skops files' sizes, and every loaded
estimator re-validated like a freshly fitted one (DESIGN §11). Each failure is one `ArtifactError` line naming
the file, the field and the value.

The sha256 in pair.json proves only that the files belong together, not that their author meant well: a
trusted type with `n_neighbors = 10**9`, an unknown backend or a forward model in the inverse's file must be
refused here, before any prediction allocates or indexes with those values.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.errors import ArtifactError, SensorimotorError
from sensorimotor.paths import is_sha256

MAX_DIM = 1024  # state/motor dimensions: ours have at most 10
MAX_HISTORY = 64  # past states: the thesis uses up to 4
MAX_INFLATE_RATIO = 100  # skops stores its members uncompressed: a legitimate file inflates to ~1x
MAX_INFLATED_BYTES = 4 << 30
MAX_MEMBERS = 10_000


def _fail(where: str, what: str) -> ArtifactError:
    return ArtifactError(f"{where}: {what}")


def _int(value: Any, lo: int, hi: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def check_metadata(meta: Any, path: Path, files: dict[str, str], backends: tuple[str, ...],
                   errors: tuple[str, ...]) -> None:
    """Refuse a pair.json whose required keys are missing or wrongly typed (before anything uses them)."""
    where = repr(str(path))
    if not isinstance(meta, dict):
        raise _fail(where, f"expected a JSON object, got {type(meta).__name__}")
    for key in ("spec", "backend", "error", "files"):
        if key not in meta:
            raise _fail(where, f"the required key {key!r} is missing")
    spec = meta["spec"]
    if not isinstance(spec, dict):
        raise _fail(where, f"spec must be an object, got {_short(spec)}")
    for key in ("state", "motor"):
        if not isinstance(spec.get(key), str) or not spec[key]:
            raise _fail(where, f"spec.{key} must be a feature set name, got {_short(spec.get(key))}")
    if not _int(spec.get("history"), 0, MAX_HISTORY):
        raise _fail(where, f"spec.history must be an integer from 0 to {MAX_HISTORY}, got {_short(spec.get('history'))}")
    for key in ("state_dim", "motor_dim"):
        if not _int(spec.get(key), 1, MAX_DIM):
            raise _fail(where, f"spec.{key} must be an integer from 1 to {MAX_DIM}, got {_short(spec.get(key))}")
    if spec.get("object") is not None and not isinstance(spec["object"], str):
        raise _fail(where, f"spec.object must be a marker id or null, got {_short(spec['object'])}")
    for key in ("state_names", "motor_names"):
        names = spec.get(key, [])
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise _fail(where, f"spec.{key} must be a list of names, got {_short(names)}")
    if meta["backend"] not in backends:
        raise _fail(where, f"backend {_short(meta['backend'])} is unknown: use one of {', '.join(map(repr, backends))}")
    if meta["error"] not in errors:
        raise _fail(where, f"error {_short(meta['error'])} is unknown: use one of {', '.join(map(repr, errors))}")
    recorded = meta["files"]
    for fname in files.values():
        entry = recorded.get(fname) if isinstance(recorded, dict) else None
        if not isinstance(entry, dict) or not is_sha256(entry.get("sha256")):
            raise _fail(where, f"files.{fname}.sha256 must be 64 hex digits, got "
                               f"{_short(entry.get('sha256') if isinstance(entry, dict) else entry)}")
    if not isinstance(meta.get("name", ""), str):
        raise _fail(where, f"name must be a string, got {_short(meta['name'])}")
    for key, kind in (("info", dict), ("metrics", dict), ("sessions", list)):
        if key in meta and not isinstance(meta[key], kind):
            raise _fail(where, f"{key} must be a JSON {'object' if kind is dict else 'list'}, got {_short(meta[key])}")
    cov = meta.get("covariance")
    ds = spec["state_dim"]
    if cov is not None:
        try:
            arr = np.asarray(cov, dtype=np.float64)
        except (TypeError, ValueError):
            raise _fail(where, "covariance must be a matrix of numbers") from None
        if arr.shape != (ds, ds) or not np.isfinite(arr).all():
            raise _fail(where, f"covariance must be a finite {ds} x {ds} matrix (the state's dims), got shape "
                               f"{arr.shape}")


def check_zip(path: Path) -> None:
    """Bound what a skops file (a zip) inflates to before skops opens it: declared member sizes (which the zip
    reader also enforces on the real data) against the file's own size and an absolute cap."""
    where = f"model file {str(path)!r}"
    try:
        with zipfile.ZipFile(path) as z:
            members = z.infolist()
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise _fail(where, f"is not a skops file ({' '.join(str(exc).split())})") from None
    if len(members) > MAX_MEMBERS:
        raise _fail(where, f"has {len(members)} members, more than a model holds ({MAX_MEMBERS})")
    declared = sum(m.file_size for m in members)
    limit = min(MAX_INFLATED_BYTES, MAX_INFLATE_RATIO * max(path.stat().st_size, 1 << 20))
    if declared > limit:
        raise _fail(where, f"would inflate to {declared} bytes, more than {limit} (at most {MAX_INFLATE_RATIO} "
                           f"times its size on disk, and {MAX_INFLATED_BYTES} bytes): refusing to load it")


def _array(model: Any, name: str, shape: tuple[int | None, ...], where: str) -> np.ndarray:
    value = getattr(model, name, None)
    ok = isinstance(value, np.ndarray) and value.ndim == len(shape) and value.dtype.kind == "f" and all(
        want is None or got == want for got, want in zip(value.shape, shape))
    if not ok:
        got = f"shape {value.shape}, dtype {value.dtype}" if isinstance(value, np.ndarray) else type(value).__name__
        raise _fail(where, f"{name} must be a float array of shape {tuple('n' if s is None else s for s in shape)}, "
                           f"got {got}")
    if not np.isfinite(value).all():
        raise _fail(where, f"{name} holds NaN or Inf")
    return value


def check_estimator(model: Any, expected_type: type, path: Path, n_in: int, n_out: int, backend: str) -> None:
    """Re-validate a loaded estimator like a freshly fitted one: its role (type), its hyperparameters (the
    same checks and messages as `fit`), its backend, and the fitted arrays' shapes against the pair's spec."""
    where = f"model file {str(path)!r}"
    if type(model) is not expected_type:
        raise _fail(where, f"holds a {type(model).__name__}, expected a {expected_type.__name__} (files swapped?)")
    try:
        model._check_params()
    except SensorimotorError as exc:
        raise _fail(where, str(exc)) from None
    if model.backend != backend:
        raise _fail(where, f"has backend {model.backend!r}, pair.json says {backend!r}")
    if not _int(getattr(model, "n_features_in_", None), n_in, n_in):
        raise _fail(where, f"n_features_in_ must be {n_in} (the pair's inputs), got "
                           f"{_short(getattr(model, 'n_features_in_', None))}")
    if not _int(getattr(model, "n_outputs_", None), n_out, n_out):
        raise _fail(where, f"n_outputs_ must be {n_out} (the pair's outputs), got "
                           f"{_short(getattr(model, 'n_outputs_', None))}")
    if not isinstance(getattr(model, "_y_1d", None), bool) or (model._y_1d and n_out != 1):
        raise _fail(where, "its output layout (_y_1d) does not match the pair's outputs")
    scaler = getattr(model, "x_scaler_", None)
    if type(scaler).__name__ != "StandardScaler":
        raise _fail(where, f"x_scaler_ must be a StandardScaler, got {type(scaler).__name__}")
    if not isinstance(model.scale_inputs, (bool, np.bool_)):
        raise _fail(where, f"scale_inputs must be true or false, got {_short(model.scale_inputs)}")
    if model.scale_inputs:
        _array(scaler, "mean_", (n_in,), where)
        _array(scaler, "scale_", (n_in,), where)
    elif scaler.with_mean or scaler.with_std or scaler.mean_ is not None or scaler.scale_ is not None:
        # scale_inputs=False fits a pass-through scaler (no mean, no scale): anything else is not ours.
        raise _fail(where, "x_scaler_ must pass inputs through unchanged when scale_inputs is False")
    # The backend's own fitted state (k-NN base, MLP weights): its check lives in the backend registry.
    from sensorimotor.training.backends import get_backend

    get_backend(backend).check_fitted(model, n_in, n_out, where)
