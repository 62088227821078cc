"""Training jobs: a typed config, TOML job files with `[grid]` and `[[job]]`, and a runner (DESIGN §6).

A job file::

    dataset = "ds"                      # relative paths are relative to the TOML file
    state = "hand_xyz"
    motor = "arm_targets"
    history = 1
    where = "arm = 'left'"
    backend = "knn"

    [grid]                              # Cartesian product over the listed keys: 3 jobs
    k = [5, 11, 55]

    [[job]]                             # one more, heterogeneous job
    name = "mlp"
    backend = "mlp"
    hidden = 19

The top-level keys are defaults for every job. The top-level job itself (expanded over `[grid]`) runs when
the file has a `[grid]` or no `[[job]]`; each `[[job]]` overrides the defaults and may have its own `grid`.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.errors import ConfigError, ModelError, SensorimotorError
from sensorimotor.loads import TooDeep, parse_toml
from sensorimotor.paths import check_component
from sensorimotor.training.backends import BACKENDS as _REGISTRY
from sensorimotor.training.backends import KnnParams, MlpParams, make_params

# scikit-learn and skops (seconds to import) are imported by `run_job` only: a job file or the flags of `train` are
# checked first, so a usage error answers at once. The estimators' choices are therefore written out here
# (`_estimators.BACKENDS`, `_knn.WEIGHTS`, `_pair.ERRORS`; tests/training/test_jobs.py keeps them equal).
BACKENDS = tuple(_REGISTRY)  # the backend registry is light: no scikit-learn
WEIGHTS = ("uniform", "distance")
ERRORS = ("euclidean", "mahalanobis")

SPLITS = ("session", "time")
#: Bytes a job file may have (a job file of ours is a few hundred bytes).
MAX_JOB_FILE_BYTES = 1 << 20
#: Jobs a job file may expand to without `--yes` (a 574-byte grid can expand to 810,000).
MAX_JOBS = 1000


@dataclass(frozen=True)
class JobConfig:
    """One training job: data selection, features, learner, split.

    Attributes:
        dataset: dataset folder.
        state / motor: feature set names (`sensorimotor.datasets.features.FEATURE_SETS`).
        history: k past states (0 = body map; thesis configurations A, B, C are 1, 2, 4).
        where: DuckDB SQL filter over the sessions' and segments' columns, or None for everything.
        object: object marker id for the hand_object sets.
        backend: ``"knn"`` or ``"mlp"``.
        k, weights: k-NN neighbours and weighting.
        hidden, max_iter, tol, early_stopping, batch_size, learning_rate, alpha: MLP settings
            (hidden None = the thesis topology where it gives one, else twice the input width).
        split: ``"session"`` (whole sessions held out, chosen with `seed`) or ``"time"`` (the last
            `test_fraction` of each session's transitions held out).
        test_fraction: share of sessions (or of each session's frames) held out, in (0, 1).
        seed: seeds the split and the MLP.
        error: simulation error, ``"euclidean"`` or ``"mahalanobis"``.
        name: the artifact's folder name inside the output folder (default derived from the settings).
    """

    dataset: str = ""
    state: str = ""
    motor: str = ""
    history: int = 1
    where: str | None = None
    object: str | None = None
    backend: str = "knn"
    k: int = 5
    weights: str = "uniform"
    hidden: int | None = None
    max_iter: int = 500
    tol: float = 1e-4
    early_stopping: bool = False
    batch_size: int = 128
    learning_rate: float = 3e-3
    alpha: float = 1e-4
    split: str = "session"
    test_fraction: float = 0.2
    seed: int = 0
    error: str = "euclidean"
    name: str = ""

    def validate(self) -> JobConfig:
        """Check every value; return self (with the default name filled in)."""
        where = f"job {self.name!r}: " if self.name else ""
        for key in ("dataset", "state", "motor"):
            if not getattr(self, key):
                raise ConfigError(f"{where}{key} is required (e.g. {key} = {_EXAMPLE[key]!r})")
        _check_feature_set(self.state, "state", where)
        _check_feature_set(self.motor, "motor", where)
        for key, choices in (("backend", BACKENDS), ("weights", WEIGHTS), ("split", SPLITS), ("error", ERRORS)):
            if getattr(self, key) not in choices:
                raise ConfigError(f"{where}{key} {getattr(self, key)!r} is unknown: use one of "
                                  f"{', '.join(map(repr, choices))}")
        if self.history < 0:
            raise ConfigError(f"{where}history must be >= 0, got {self.history}")
        if self.k < 1:
            raise ConfigError(f"{where}k must be >= 1, got {self.k}")
        if self.hidden is not None and self.hidden < 1:
            raise ConfigError(f"{where}hidden must be >= 1, got {self.hidden}")
        self.backend_params()  # every other hyperparameter, checked by the backend registry
        if self.seed < 0:
            raise ConfigError(f"{where}seed must be >= 0, got {self.seed}")
        if not 0.0 < self.test_fraction < 1.0:
            raise ConfigError(f"{where}test_fraction must be between 0 and 1 (exclusive), got {self.test_fraction}")
        return self if self.name else replace(self, name=self.default_name())

    def default_name(self) -> str:
        learner = f"knn{self.k}" if self.backend == "knn" else f"mlp{self.hidden or ''}"
        obj = f"-{self.object}" if self.object else ""
        return f"{self.state}-{self.motor}-h{self.history}{obj}-{learner}"

    def backend_params(self) -> KnnParams | MlpParams:
        """The typed, checked hyperparameters of the job's backend (`training.backends`): the job file's and the
        flags' short names (k, hidden, learning_rate) map onto the one vocabulary there."""
        where = f"job {self.name!r}: " if self.name else ""
        if self.backend == "knn":
            return make_params("knn", {"n_neighbors": self.k, "weights": self.weights}, where)
        return make_params("mlp", {"hidden_layer_size": self.hidden, "max_iter": self.max_iter, "tol": self.tol,
                                   "early_stopping": self.early_stopping, "batch_size": self.batch_size,
                                   "learning_rate_init": self.learning_rate, "alpha": self.alpha}, where)


_EXAMPLE = {"dataset": "ds", "state": "hand_xyz", "motor": "arm_targets"}
_FIELDS = {f.name: f for f in fields(JobConfig)}
_TYPES: dict[str, tuple[type, ...]] = {
    "str": (str,), "str | None": (str,), "int": (int,), "int | None": (int,), "float": (float, int),
    "bool": (bool,),
}


def _check_feature_set(name: str, role: str, where: str) -> None:
    try:
        from sensorimotor.datasets.features import FEATURE_SETS
    except ImportError:  # pragma: no cover - datasets always ships its registry
        return
    if name not in FEATURE_SETS:
        from sensorimotor.errors import FeatureError

        raise FeatureError(f"{where}unknown {role} feature set {name!r}: valid sets are {', '.join(FEATURE_SETS)}")


def _check_value(key: str, value: Any, context: str) -> Any:
    if key not in _FIELDS:
        raise ConfigError(f"{context}unknown key {key!r}: valid keys are {', '.join(_FIELDS)}, grid, job")
    types = _TYPES[str(_FIELDS[key].type)]
    ok = isinstance(value, types) and not (isinstance(value, bool) and bool not in types)
    if not ok:
        names = " or ".join(t.__name__ for t in types)
        raise ConfigError(f"{context}{key} must be {names}, got {value!r}")
    return float(value) if float in types else value


def config_from_mapping(values: dict[str, Any], base: JobConfig | None = None, context: str = "") -> JobConfig:
    """A `JobConfig` from plain keys (TOML/flags), on top of `base`; unknown keys and bad types are refused."""
    checked = {key: _check_value(key, value, context) for key, value in values.items()}
    return replace(base or JobConfig(), **checked)


def _expand(defaults: JobConfig, grid: Any, context: str) -> list[JobConfig]:
    if grid is None:
        return [defaults]
    if not isinstance(grid, dict) or not grid:
        raise ConfigError(f"{context}grid must be a table of lists, e.g. [grid] k = [5, 11, 55]")
    keys = list(grid)
    for key in keys:
        if not isinstance(grid[key], list) or not grid[key]:
            raise ConfigError(f"{context}grid.{key} must be a non-empty list, got {grid[key]!r}")
        if key == "name":
            raise ConfigError(f"{context}grid cannot vary name: names are derived per job")
    jobs = []
    for combo in itertools.product(*(grid[key] for key in keys)):
        values = dict(zip(keys, combo))
        job = config_from_mapping(values, defaults, context)
        # Name each grid point by the values it varies that its default name does not already show.
        shown = set() if defaults.name else {"state", "motor", "history", "object", "backend", "k", "hidden"}
        suffix = "-".join(f"{key}{value}" for key, value in values.items() if key not in shown)
        name = defaults.name or job.default_name()
        jobs.append(replace(job, name=f"{name}-{suffix}" if suffix else name))
    return jobs


def count_jobs(doc: dict[str, Any]) -> int:
    """How many jobs a parsed job file expands to, counted before any is built (a grid multiplies)."""
    def product(grid: Any) -> int:
        n = 1
        if isinstance(grid, dict):
            for values in grid.values():
                n *= len(values) if isinstance(values, list) and values else 1
        return n

    grid, entries = doc.get("grid"), doc.get("job")
    total = product(grid) if grid is not None or entries is None else 0
    if isinstance(entries, list):
        total += sum(product(e.get("grid")) if isinstance(e, dict) else 1 for e in entries)
    return total


def parse_jobs(text: str, *, base_dir: Path | None = None, source: str = "job file",
               max_jobs: int | None = MAX_JOBS) -> list[JobConfig]:
    """The jobs of a TOML job file's `text` (see the module docstring), validated, with unique names.

    Raises:
        ConfigError: invalid TOML or values, or more than `max_jobs` jobs (None: no bound), counted first.
    """
    try:
        doc = parse_toml(text)
    except TooDeep as exc:
        raise ConfigError(f"{source} is {exc}") from None
    except ValueError as exc:  # tomllib.TOMLDecodeError
        raise ConfigError(f"{source} is not valid TOML: {exc}") from None
    n = count_jobs(doc)
    if max_jobs is not None and n > max_jobs:
        raise ConfigError(f"{source} expands to {n:,} jobs, more than {max_jobs:,}: pass --yes to train them all, "
                          "or make the grid smaller")
    grid = doc.pop("grid", None)
    entries = doc.pop("job", None)
    defaults = config_from_mapping(doc, context=f"{source}: ")
    jobs: list[JobConfig] = []
    if grid is not None or entries is None:
        jobs += _expand(defaults, grid, f"{source}: ")
    if entries is not None:
        if not isinstance(entries, list):
            raise ConfigError(f"{source}: job must be an array of tables ([[job]])")
        for i, entry in enumerate(entries):
            entry = dict(entry)
            sub_grid = entry.pop("grid", None)
            context = f"{source}: job {i + 1}: "
            jobs += _expand(config_from_mapping(entry, defaults, context), sub_grid, context)
    if base_dir is not None:
        jobs = [replace(j, dataset=str(base_dir / j.dataset)) if j.dataset and not Path(j.dataset).is_absolute()
                else j for j in jobs]
    jobs = [j.validate() for j in jobs]
    seen: dict[str, int] = {}
    for j in jobs:
        seen[j.name] = seen.get(j.name, 0) + 1
    dup = sorted(n for n, c in seen.items() if c > 1)
    if dup:
        raise ConfigError(f"{source}: several jobs are named {', '.join(map(repr, dup))}: give them distinct names")
    for j in jobs:  # each name becomes the folder <out>/<name>
        check_component(j.name, f"{source}: job name", ConfigError)
    return jobs


def load_jobs(path: str | Path, *, max_jobs: int | None = MAX_JOBS) -> list[JobConfig]:
    """`parse_jobs` on a TOML file (at most `MAX_JOB_FILE_BYTES`)."""
    path = Path(path)
    if path.is_dir():
        hint = " (a dataset folder goes with --state and --motor)" if (path / "dataset.json").is_file() else ""
        raise ConfigError(f"job file {str(path)!r} is a folder: give a TOML job file{hint}")
    if not path.is_file():
        raise ConfigError(f"job file {str(path)!r} does not exist")
    if path.stat().st_size > MAX_JOB_FILE_BYTES:
        raise ConfigError(f"job file {str(path)!r} is {path.stat().st_size:,} bytes, more than a job file holds "
                          f"({MAX_JOB_FILE_BYTES:,})")
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        what = "an MCAP session log: convert it to a dataset and train with --dataset" \
            if data.startswith(b"\x89MCAP") else "binary, not a TOML text file"
        raise ConfigError(f"job file {str(path)!r} is {what}") from None
    return parse_jobs(text, base_dir=path.parent, source=f"job file {str(path)!r}", max_jobs=max_jobs)


@dataclass(frozen=True)
class Split:
    """Train/test transitions and the sessions on each side."""

    train: Any
    test: Any
    train_sessions: tuple[str, ...]
    test_sessions: tuple[str, ...]


def split_transitions(tr: Any, split: str, test_fraction: float, seed: int) -> Split:
    """Hold out whole sessions (seeded choice) or, with ``"time"``, the last part of every session."""
    sessions = np.unique(tr.session)
    if split == "session":
        if len(sessions) < 2:
            raise ConfigError(f"the selection has a single session ({', '.join(sessions)}): it cannot be split by "
                              "session; set split = \"time\" (--split time) to hold out its last frames")
        rng = np.random.default_rng(seed)
        n_test = min(max(1, int(round(test_fraction * len(sessions)))), len(sessions) - 1)
        test_s = np.sort(rng.choice(sessions, n_test, replace=False))
        test = np.isin(tr.session, test_s)
    else:
        test = np.zeros(len(tr), bool)
        for s in sessions:
            rows = np.flatnonzero(tr.session == s)
            cut = np.quantile(tr.frame[rows], 1.0 - test_fraction)
            test[rows[tr.frame[rows] > cut]] = True
        test_s = sessions
    train_s = sessions if split == "time" else np.setdiff1d(sessions, test_s)
    return Split(tr.select(~test), tr.select(test), tuple(map(str, train_s)), tuple(map(str, test_s)))


def _check_finite(tr: Any, cfg: JobConfig) -> None:
    for label, arr, fs in (("state", tr.state_next, cfg.state), ("state history", tr.state_hist, cfg.state),
                           ("motor", tr.motor_prev, cfg.motor)):
        bad = ~np.isfinite(arr.reshape(len(arr), -1)).all(axis=1)
        if bad.any():
            raise ModelError(f"job {cfg.name!r}: {int(bad.sum())} of {len(arr)} transitions have NaN or inf in "
                             f"the {label} ({fs!r}), first in session {tr.session[bad][0]} frame "
                             f"{int(tr.frame[bad][0])}")


def load_transitions(cfg: JobConfig, dataset: Any = None) -> tuple[Any, Any]:
    """(dataset, transitions) of a job's selection, with one-line errors for empty or unusable selections."""
    if dataset is None:
        from sensorimotor.datasets import open_dataset

        dataset = open_dataset(cfg.dataset)
    tr = dataset.transitions(cfg.state, cfg.motor, cfg.history, where=cfg.where, object=cfg.object)
    if len(tr) == 0:
        frames = dataset.select(cfg.where) if hasattr(dataset, "select") else {}
        sel = f" where {cfg.where!r}" if cfg.where else ""
        if not frames:
            raise ModelError(f"job {cfg.name!r}: the selection{sel} of dataset {cfg.dataset!r} is empty")
        longest = max(len(f) for f in frames.values())
        if cfg.history >= longest:
            raise ConfigError(f"job {cfg.name!r}: history {cfg.history} is not shorter than the longest selected "
                              f"session ({longest} frames): use a smaller history")
        raise ModelError(f"job {cfg.name!r}: the selection{sel} has {sum(map(len, frames.values()))} frames but "
                         f"no valid transitions of {cfg.state!r} -> {cfg.motor!r} with history {cfg.history} "
                         "(markers never detected long enough?)")
    _check_finite(tr, cfg)
    return dataset, tr


def mixed_body_warning(cfg: JobConfig, dataset: Any, tr: Any) -> str | None:
    """A warning when a hand-position state (`hand_*` sets: the session's effector marker) is learnt from
    sessions of several arms or effectors: the pair then learns two bodies at once, and a session split may
    train on one and test on the other (errors several times larger, silently)."""
    if not cfg.state.startswith("hand_") or not hasattr(dataset, "sessions"):
        return None
    used = set(np.unique(tr.session).tolist())
    rows = [r for r in dataset.sessions.select(["session", "arm", "effector"]).to_pylist() if r["session"] in used]
    arms = sorted({str(r["arm"]) for r in rows})
    effectors = sorted({str(r["effector"]) for r in rows})
    if len(arms) < 2 and len(effectors) < 2:
        return None
    return (f"job {cfg.name!r}: the selection mixes arms {', '.join(arms)} and effectors {', '.join(effectors)} "
            f"for the hand-position state {cfg.state!r}: one pair then learns several bodies, and a session split "
            "may train on one and test on another; select one, e.g. --where \"arm = 'left' AND tool = false\"")


@dataclass(frozen=True)
class JobResult:
    """The outcome of one job: its artifact and metrics, or the one-line error that stopped it; `warnings`
    are one-line notes on a job that ran (e.g. `mixed_body_warning`)."""

    name: str
    path: str | None
    metrics: dict[str, Any]
    error: str | None = None
    exit_code: int = 0
    warnings: tuple[str, ...] = ()


def run_job(cfg: JobConfig, out: str | Path, *, overwrite: bool = False, dataset: Any = None) -> JobResult:
    """Train one pair, evaluate it on the held-out part and write the artifact to `out`."""
    cfg = cfg.validate()
    dataset, tr = load_transitions(cfg, dataset)
    mixed = mixed_body_warning(cfg, dataset, tr)
    parts = split_transitions(tr, cfg.split, cfg.test_fraction, cfg.seed)
    if len(parts.train) == 0 or len(parts.test) == 0:
        raise ModelError(f"job {cfg.name!r}: the {cfg.split} split leaves {len(parts.train)} training and "
                         f"{len(parts.test)} test transitions: select more data or change test_fraction")
    if cfg.backend == "knn" and len(parts.train) < cfg.k:
        raise ModelError(f"job {cfg.name!r}: k = {cfg.k} needs at least {cfg.k} training transitions, got "
                         f"{len(parts.train)}")
    from sklearn.exceptions import ConvergenceWarning

    from sensorimotor.training._artifacts import save_pair
    from sensorimotor.training._evaluate import evaluate_pair
    from sensorimotor.training._pair import ModelPair

    with warnings.catch_warnings():
        # Reported as `converged` in the metrics instead of one warning per model.
        warnings.simplefilter("ignore", ConvergenceWarning)
        pair = ModelPair.fit(parts.train, backend=cfg.backend, params=cfg.backend_params(), error=cfg.error,
                             name=cfg.name, random_state=cfg.seed)
    metrics = evaluate_pair(pair, parts.test)
    metrics.update(n_train=len(parts.train), n_test=len(parts.test))
    if cfg.backend == "mlp":
        metrics["epochs"] = {"forward": pair.forward.n_iter_, "inverse": pair.inverse.n_iter_}
        metrics["converged"] = bool(max(pair.forward.n_iter_, pair.inverse.n_iter_) < cfg.max_iter)
    pair.info.update(
        dataset=getattr(dataset, "fingerprint", None), dataset_path=str(cfg.dataset),
        sessions=list(parts.train_sessions), test_sessions=list(parts.test_sessions), metrics=metrics,
        job=asdict(cfg),
    )
    path = save_pair(pair, out, overwrite=overwrite, inputs=(cfg.dataset,))
    return JobResult(cfg.name, str(path), metrics, warnings=(mixed,) if mixed else ())


def _run_item(item: tuple[JobConfig, str, bool]) -> JobResult:
    """Engine entry point (module level, picklable): failures come back as values."""
    cfg, out, overwrite = item
    try:
        return run_job(cfg, out, overwrite=overwrite)
    except SensorimotorError as exc:
        return JobResult(cfg.name, None, {}, " ".join(str(exc).split()), exc.exit_code)


def run_jobs(jobs: list[JobConfig], out_dir: str | Path, *, engine: Any = None, overwrite: bool = False,
             single: bool = False) -> Any:
    """Yield a `JobResult` per job, in order, running them on `engine` (default: this process).

    Each job writes `out_dir/<name>/`, or `out_dir` itself when `single` (the flags form of `train`).
    """
    from sensorimotor.engine import LocalEngine

    engine = engine or LocalEngine(1)
    out_dir = Path(out_dir)
    if not single:
        for j in jobs:
            check_component(j.name, "job name", ConfigError)
    items = [(j, str(out_dir if single else out_dir / j.name), overwrite) for j in jobs]
    yield from engine.map(_run_item, items)
