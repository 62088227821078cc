"""Model-pair artifacts: a directory with `pair.json` and two skops files, never pickle (DESIGN §6).

```
<model>/
  pair.json        format_version, name, spec (features, history, object, names, dims), backend,
                   hyperparameters, error kind, covariance, dataset fingerprint + sessions used, split,
                   metrics, package version, sha256 of each skops file
  forward.skops    the ForwardModel
  inverse.skops    the InverseModel
```

Loading checks pair.json's fields, the sha256 of each file and what it would inflate to, then asks skops which
types the file would build and refuses any type not on `TRUSTED_TYPES` before anything is constructed; no code
from the artifact runs. The loaded estimators are then re-validated like freshly fitted ones (role,
hyperparameters, fitted shapes: `_artifact_checks`), so a trusted type with hostile values is refused too.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import skops.io as sio

import sensorimotor
from sensorimotor.errors import ArtifactError, SensorimotorError
from sensorimotor.loads import parse_json
from sensorimotor.paths import check_replace, file_sha256, replace_folder
from sensorimotor.training._artifact_checks import check_estimator, check_metadata, check_zip
from sensorimotor.training._estimators import BACKENDS, ForwardModel, InverseModel
from sensorimotor.training.backends import trusted_types
from sensorimotor.training._pair import ERRORS, ModelPair, PairSpec
from sensorimotor.training._skops_bytes import canonical

#: pair.json's format: ``"sensorimotor-pair/<FORMAT_VERSION>"`` (artifacts written before the one version style
#: hold the bare integer 1, read as the same version).
PAIR_FORMAT = "sensorimotor-pair"
FORMAT_VERSION = 1
PAIR_JSON = "pair.json"
#: What `train JOB.toml` writes beside its pair folders: one summary row per job.
METRICS_JSON = "metrics.json"
FILES = {"forward": "forward.skops", "inverse": "inverse.skops"}
MAX_PAIR_JSON = 64 << 20  # far above any pair.json we write (the covariance is ds x ds)

# Types skops does not trust by default that our estimators contain (per backend: `backends`). Anything else in a
# file is refused.
TRUSTED_TYPES = trusted_types()


_sha256 = file_sha256  # the one file hash (sensorimotor.paths); the name stays for the tests that use it


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


@dataclass(frozen=True)
class PairInfo:
    """The content of `pair.json` (like `SessionMeta` and `DatasetInfo`: `encode`/`decode`, version checked).

    Attributes:
        spec: the pair's `PairSpec` as a dict (features, history, object, names, dims).
        backend: the estimators' backend (`BACKENDS`); hyperparameters: {"forward": ..., "inverse": ...}.
        error: the error kind (`ERRORS`); covariance: the state's ds x ds error covariance, or None.
        files: file name -> {"sha256": 64 hex} of each skops file.
        dataset: the training dataset's provenance (fingerprint, path, ...) or None; sessions: those used.
        metrics: held-out metrics; info: other provenance (split, ...); package_version: who wrote it.
    """

    spec: dict[str, Any]
    backend: str
    error: str
    files: dict[str, dict[str, str]]
    name: str = ""
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    covariance: list[list[float]] | None = None
    dataset: Any = None
    sessions: list[Any] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    package_version: str = ""
    format_version: str = f"{PAIR_FORMAT}/{FORMAT_VERSION}"

    #: the keys a pair.json must have (the others default)
    REQUIRED = ("format_version", "spec", "backend", "error", "files")

    def encode(self) -> dict[str, Any]:
        """The JSON object written to pair.json."""
        return _jsonable(asdict(self))

    @classmethod
    def decode(cls, data: Any, path: Path) -> PairInfo:
        """The record from a pair.json's parsed content, every field checked.

        Raises:
            ArtifactError: one line naming the file and: the version it holds and the one this code reads, an
                unknown key (with the valid keys), a missing key, or the first bad field.
        """
        from sensorimotor.versions import check_version

        where = repr(str(path))
        if not isinstance(data, dict):
            raise ArtifactError(f"{where}: expected a JSON object, got {type(data).__name__} (format_version None)")
        check_version(data.get("format_version"), name=PAIR_FORMAT, current=FORMAT_VERSION, what=where,
                      error=ArtifactError, allow_int=True)
        keys = [f for f in cls.__dataclass_fields__]
        unknown = sorted(set(data) - set(keys))
        if unknown:
            raise ArtifactError(f"{where}: unknown key {unknown[0][:40]!r} (a pair.json holds {', '.join(keys)})")
        for key in cls.REQUIRED:
            if key not in data:
                raise ArtifactError(f"{where}: the required key {key!r} is missing")
        check_metadata(data, path, FILES, BACKENDS, ERRORS)
        if not isinstance(data.get("hyperparameters", {}), dict):
            raise ArtifactError(f"{where}: hyperparameters must be a JSON object")
        if not isinstance(data.get("package_version", ""), str):
            raise ArtifactError(f"{where}: package_version must be a string")
        return cls(**{k: data[k] for k in keys if k in data})


def pair_metadata(pair: ModelPair) -> dict[str, Any]:
    """The `pair.json` content of `pair`, without the file hashes."""
    return _pair_info(pair, {}).encode()


def _pair_info(pair: ModelPair, files: dict[str, dict[str, str]]) -> PairInfo:
    info = dict(pair.info)
    return PairInfo(
        name=pair.name, spec=pair.spec.to_dict(),
        backend=getattr(pair.forward, "backend", type(pair.forward).__name__),
        hyperparameters={"forward": pair.forward.get_params(), "inverse": pair.inverse.get_params()},
        error=pair.error, covariance=None if pair.covariance is None else _jsonable(pair.covariance),
        dataset=info.pop("dataset", None), sessions=info.pop("sessions", []), metrics=info.pop("metrics", {}),
        info=info, package_version=sensorimotor.__version__, files=files)


def is_artifact_folder(path: Path) -> bool:
    """True for a folder with a pair.json of ours (any format version): what `train --force` may replace."""
    meta = Path(path) / PAIR_JSON
    if not Path(path).is_dir() or not meta.is_file() or meta.stat().st_size > MAX_PAIR_JSON:
        return False
    try:
        data = parse_json(meta.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and "format_version" in data and isinstance(data.get("files"), dict)


def save_pair(pair: ModelPair, directory: str | Path, *, overwrite: bool = False,
              inputs: tuple[str | Path, ...] = ()) -> Path:
    """Write `pair` as an artifact directory and return its path.

    The directory is written next to its final place and swapped into it in one atomic step
    (`paths.replace_folder`), so a failed or killed save leaves the old artifact or the new one, never a mix
    or nothing. An existing directory is replaced only with `overwrite`, and only if it is a model artifact
    (or empty) and none of `inputs` (`paths.check_replace`).
    """
    directory = check_replace(directory, force=overwrite, kind="model folder", is_kind=is_artifact_folder,
                              inputs=inputs, folder=True)
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{directory.name}.", dir=directory.parent))
    try:
        files = {}
        for role, fname in FILES.items():
            # canonical: the same fitted model gives the same bytes (and sha256) in every process and engine
            with open(tmp / fname, "xb") as f:
                f.write(canonical(sio.dumps(getattr(pair, role))))
            files[fname] = {"sha256": file_sha256(tmp / fname)}
        with open(tmp / PAIR_JSON, "x") as f:
            f.write(json.dumps(_pair_info(pair, files).encode(), indent=2, sort_keys=False) + "\n")
            f.flush()
            os.fsync(f.fileno())
        replace_folder(tmp, directory)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return directory


def read_metadata(directory: str | Path) -> dict[str, Any]:
    """The parsed and checked `pair.json` of an artifact directory (`PairInfo.decode`), as a dict."""
    return asdict(read_pair_info(directory))


def read_pair_info(directory: str | Path) -> PairInfo:
    """The `PairInfo` of an artifact directory.

    Raises:
        ArtifactError: no pair.json, too large, not JSON, or refused by `PairInfo.decode` (one line).
    """
    path = Path(directory) / PAIR_JSON
    if not path.is_file():
        raise ArtifactError(f"{str(directory)!r} is not a model artifact: {PAIR_JSON} is missing")
    if path.stat().st_size > MAX_PAIR_JSON:
        raise ArtifactError(f"{str(path)!r} is {path.stat().st_size} bytes, more than a pair.json holds")
    try:
        meta = parse_json(path.read_text())
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{str(path)!r} is not valid JSON: {' '.join(str(exc).split())}") from None
    return PairInfo.decode(meta, path)


def _load_estimator(path: Path, expected_sha: str | None) -> Any:
    if not path.is_file():
        raise ArtifactError(f"model file {str(path)!r} is missing")
    sha = file_sha256(path)
    if sha != expected_sha:
        raise ArtifactError(f"model file {str(path)!r} was modified: its sha256 {sha[:12]}… does not match "
                            f"{str(expected_sha)[:12]}… recorded in {PAIR_JSON}")
    check_zip(path)  # bounded: declared sizes before skops inflates anything
    try:
        untrusted = sio.get_untrusted_types(file=path)
    except Exception as exc:  # skops raises assorted errors on a damaged zip
        raise ArtifactError(f"model file {str(path)!r} cannot be read by skops: {exc}") from None
    refused = sorted(set(untrusted) - set(TRUSTED_TYPES))
    if refused:
        raise ArtifactError(f"model file {str(path)!r} contains untrusted types {', '.join(refused)}: refusing to "
                            f"load it (trusted: {', '.join(TRUSTED_TYPES)})")
    try:
        return sio.load(path, trusted=list(untrusted))
    except Exception as exc:
        raise ArtifactError(f"model file {str(path)!r} cannot be loaded: {exc}") from None


def check_dataset(meta: dict[str, Any], dataset: Any, where: str = "artifact") -> None:
    """Refuse when `dataset` cannot provide the feature sets of the artifact described by `meta`."""
    feature_sets = _feature_registry()
    available = getattr(dataset, "feature_sets", None)
    names = set(available) if available is not None else set(feature_sets)
    spec = meta["spec"]
    for role in ("state", "motor"):
        fs = spec[role]
        if fs not in names:
            raise ArtifactError(f"{where} needs {role} feature set {fs!r}, which the dataset cannot provide "
                                f"(it provides: {', '.join(sorted(names))})")
        dims = _dims(feature_sets.get(fs))
        if dims is not None and dims != spec[f"{role}_dim"]:
            raise ArtifactError(f"{where} has {spec[f'{role}_dim']} dims for {role} feature set {fs!r}, the "
                                f"dataset's has {dims}")
    if spec.get("object") is not None:
        objects = getattr(dataset, "objects", None)
        if objects is not None and spec["object"] not in set(objects):
            raise ArtifactError(f"{where} needs object {spec['object']!r}, which the dataset does not have "
                                f"(objects: {', '.join(map(str, objects))})")


def _feature_registry() -> Any:
    try:
        from sensorimotor.datasets.features import FEATURE_SETS
    except ImportError:  # datasets without its registry (tests with fake datasets)
        return {}
    return FEATURE_SETS


def _dims(entry: Any) -> int | None:
    if entry is None or getattr(entry, "per_robot", False):  # a per-robot set's width is the dataset's robot's
        return None
    if isinstance(entry, int):
        return entry
    for attr in ("dims", "dim", "size"):
        value = getattr(entry, attr, None)
        if isinstance(value, int):
            return value
    names = getattr(entry, "names", None)
    return len(names) if names is not None else None


def load_pair(directory: str | Path, dataset: Any = None) -> ModelPair:
    """Load an artifact directory written by `save_pair`.

    Args:
        directory: the artifact directory.
        dataset: optional `Dataset`; the artifact is refused when its feature sets cannot be provided by it.

    Raises:
        ArtifactError: missing or invalid files, a modified skops file, untrusted types, a dataset mismatch.
    """
    directory = Path(directory)
    meta = read_metadata(directory)
    if dataset is not None:
        check_dataset(meta, dataset, where=f"model {str(directory)!r}")
    files = meta["files"]
    models = {role: _load_estimator(directory / fname, files[fname]["sha256"]) for role, fname in FILES.items()}
    # Re-validated like freshly fitted models: role, hyperparameters, backend, shapes against the spec.
    spec_d = meta["spec"]
    k, ds, dm = spec_d["history"], spec_d["state_dim"], spec_d["motor_dim"]
    check_estimator(models["forward"], ForwardModel, directory / FILES["forward"], k * ds + dm, ds, meta["backend"])
    check_estimator(models["inverse"], InverseModel, directory / FILES["inverse"], k * ds + ds, dm, meta["backend"])
    try:
        spec = PairSpec.from_dict(meta["spec"])
        info = dict(meta.get("info", {}))
        info.update(dataset=meta.get("dataset"), sessions=meta.get("sessions", []), metrics=meta.get("metrics", {}))
        cov = meta.get("covariance")
        return ModelPair(models["forward"], models["inverse"], spec, error=meta["error"],
                         covariance=None if cov is None else np.asarray(cov, dtype=np.float64),
                         name=meta.get("name", ""), info=info)
    except (KeyError, TypeError, ValueError, SensorimotorError) as exc:
        raise ArtifactError(f"{str(directory / PAIR_JSON)!r} is incomplete or invalid: {exc}") from None


def write_metrics(folder: str | Path, rows: list[dict[str, Any]]) -> Path:
    """Write `metrics.json` (one summary row per training job: name, path, metrics, error) into `folder`,
    atomically and never through a link (`paths.write_text_atomic`)."""
    from sensorimotor.paths import write_text_atomic

    path = Path(folder) / METRICS_JSON
    write_text_atomic(path, json.dumps(_jsonable(rows), indent=2) + "\n")
    return path


def is_jobs_folder(path: str | Path) -> bool:
    """A folder `train JOB.toml` wrote (it holds metrics.json): what `train JOB.toml --force` may replace."""
    return (Path(path) / METRICS_JSON).is_file()
