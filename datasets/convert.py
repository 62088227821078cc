"""`convert`: session logs (MCAP) -> the dataset, parallel, idempotent, atomic and locked (DESIGN §5).

Each file is converted by a worker (`LocalEngine` processes or Ray tasks) into its own staging folder
inside the dataset (``.staging/<uuid>/``, same file system so the final move is a rename; `store.staging`
locks it while the convert lives, so what killed converts left is told apart and removed). Nothing of the
dataset changes until every worker is done; then, under the lock, the staged sessions that are still new
are committed in one transaction (`store.apply`). A failure or an interruption before that leaves the
dataset as it was; the staging folders are deleted.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from sensorimotor.datasets import format as fmt
from sensorimotor.datasets import store
from sensorimotor.datasets.ingest import StagedSession, ingest_file
from sensorimotor.paths import file_sha256
from sensorimotor.engine import get_engine
from sensorimotor.errors import DatasetError, InputFileError, SensorimotorError, UsageError


@dataclass(frozen=True)
class ConvertConfig:
    """What `convert` does.

    Attributes:
        inputs: MCAP files, or folders searched (recursively) for ``*.mcap``.
        out: the dataset folder (created if missing).
        jobs: parallel workers (0 = one per CPU).
        engine: "local" or "ray".
        recover: salvage the readable part of damaged files (the session is marked `recovered`).
        fail_fast: stop at the first bad file and commit nothing.
        batch_frames: frames per Parquet row group (bounds memory).
    """

    inputs: tuple[Path, ...]
    out: Path
    jobs: int = 1
    engine: str = "local"
    recover: bool = False
    fail_fast: bool = False
    batch_frames: int = 4096
    #: a topic mapping: the inputs are foreign logs (ROS 2 bags / Foxglove MCAP), read through it
    mapping: Path | None = None
    #: frames per second of a foreign log's resampling (None: the mapping's, else the joint states' median rate)
    fps: float | None = None


@dataclass
class FileOutcome:
    """What happened to one input file: status is "added", "skipped" or "failed"."""

    path: Path
    status: str
    session: str | None = None
    frames: int = 0
    reason: str | None = None
    recovered: bool = False


@dataclass
class ConvertReport:
    """The outcome of a `convert` call, one entry per input file in input order."""

    dataset: Path
    files: list[FileOutcome] = field(default_factory=list)

    @property
    def added(self) -> list[FileOutcome]:
        return [f for f in self.files if f.status == "added"]

    @property
    def skipped(self) -> list[FileOutcome]:
        return [f for f in self.files if f.status == "skipped"]

    @property
    def failed(self) -> list[FileOutcome]:
        return [f for f in self.files if f.status == "failed"]


@dataclass(frozen=True)
class _Job:
    path: Path
    staging: Path
    known: frozenset[str]
    recover: bool
    batch_frames: int
    mapping: Any = None
    fps: float | None = None


@dataclass
class _Result:
    path: Path
    sha256: str | None = None
    staged: StagedSession | None = None
    error: str | None = None


def _work(job: _Job) -> _Result:
    """Worker: hash, skip if known, else stage the session. Returns failures instead of raising."""
    if job.mapping is not None:
        return _work_foreign(job)
    try:
        sha = file_sha256(job.path)
    except OSError as exc:
        return _Result(job.path, error=f"{job.path}: cannot be read ({exc.strerror or exc})")
    if sha in job.known:
        return _Result(job.path, sha)
    return _stage(job, sha, lambda: ingest_file(job.path, sha, job.staging, recover=job.recover,
                                                batch_frames=job.batch_frames))


def _stage(job: _Job, sha: str, ingest: Callable[[], Any]) -> _Result:
    """Run `ingest` into a new staging folder; any failure removes the folder and names the file in one line."""
    job.staging.mkdir(parents=True)
    try:
        staged = ingest()
    except SensorimotorError as exc:
        shutil.rmtree(job.staging, ignore_errors=True)
        return _Result(job.path, sha, error=str(exc))
    except Exception as exc:  # an unexpected reader error still names the file, never a traceback
        shutil.rmtree(job.staging, ignore_errors=True)
        return _Result(job.path, sha, error=f"{job.path}: cannot be converted ({type(exc).__name__}: {exc})")
    return _Result(job.path, sha, staged)


def _work_foreign(job: _Job) -> _Result:
    """`_work` for a foreign log read through the mapping (its hash covers the bag's files and the mapping)."""
    from sensorimotor.datasets.ros_ingest import bag_sha256, ingest_foreign

    try:
        sha = bag_sha256(job.path, job.mapping, job.fps)
    except SensorimotorError as exc:
        return _Result(job.path, error=str(exc))
    except OSError as exc:
        return _Result(job.path, error=f"{job.path}: cannot be read ({exc.strerror or exc})")
    if sha in job.known:
        return _Result(job.path, sha)
    return _stage(job, sha, lambda: ingest_foreign(job.path, sha, job.staging, job.mapping, recover=job.recover,
                                                   batch_frames=job.batch_frames, fps=job.fps))


def expand_inputs(inputs: Sequence[Path], *, bags: bool = False) -> list[Path]:
    """Files as given, folders replaced by their ``*.mcap`` files (sorted, recursive).

    A file found in a folder is taken only if neither it nor a folder between it and the input folder is a
    symbolic link: a link could lead to a file anywhere (name a linked file directly to convert it).

    Raises:
        UsageError: an input does not exist, a folder holds no MCAP file, or a link to one.
    """
    files: list[Path] = []
    for p in map(Path, inputs):
        if bags and p.is_dir() and (p / "metadata.yaml").is_file():
            files.append(p)  # a rosbag2 folder is one session (its split files, in metadata.yaml's order)
        elif p.is_dir():
            found = sorted(q for q in p.rglob("*.mcap") if q.is_file())
            for q in found:
                rel = q.relative_to(p)
                for part in (rel, *rel.parents[:-1]):  # the file, then each folder between it and `p`
                    if (p / part).is_symlink():
                        raise UsageError(f"input folder {str(p)!r} holds a symbolic link {str(p / part)!r}: a "
                                         "folder's files are converted only when they are its own (name a linked "
                                         "file directly)")
            if not found:
                raise UsageError(f"input folder {str(p)!r} contains no .mcap file")
            files += found
        elif p.exists():
            files.append(p)
        else:
            raise UsageError(f"input {str(p)!r} does not exist")
    seen: set[Path] = set()
    return [f for f in files if not (f.resolve() in seen or seen.add(f.resolve()))]


def convert(config: ConvertConfig, *, on_file: Callable[[FileOutcome], None] | None = None,
            on_wait: Callable[[str], None] | None = None) -> ConvertReport:
    """Convert `config.inputs` into the dataset `config.out`.

    Args:
        config: the conversion settings.
        on_file: called once per file as soon as its worker is done (for progress).
        on_wait: told who holds the dataset's lock when the commit has to wait for it (default: stderr).

    Returns:
        per-file outcomes; failed files are reported, not raised (unless `fail_fast`).

    Raises:
        InputFileError: with `fail_fast`, the first bad file (nothing is committed).
        DatasetError / FormatVersionError: the output is not a dataset of this format.
    """
    mapping = None
    if config.mapping is not None:
        from sensorimotor.datasets.ros_mapping import load_mapping

        mapping = load_mapping(config.mapping)
    files = expand_inputs(config.inputs, bags=mapping is not None)
    if not files:
        raise UsageError("no input files given")
    root = Path(config.out)
    created = not root.exists()
    store.ensure_dataset(root)
    report = ConvertReport(root)
    try:
        store.clean_staging(root)  # what killed converts left behind
        with store.staging(root) as staging_root:
            with store.locked(root, on_wait=on_wait):  # not between another convert's table writes
                known = frozenset(_known_hashes(root))
            jobs = [_Job(f, staging_root / str(i), known, config.recover, config.batch_frames, mapping,
                         config.fps) for i, f in enumerate(files)]
            results: list[_Result] = []
            for res in get_engine(config.engine, config.jobs).map(_work, jobs):
                results.append(res)
                outcome = _outcome(res)
                report.files.append(outcome)
                if on_file:
                    on_file(outcome)
                if res.error and config.fail_fast:
                    raise InputFileError(res.error)
            _commit(root, results, report, on_wait, fail_fast=config.fail_fast)
    finally:
        if created and not (root / fmt.INFO_FILE).exists():
            # Nothing was committed into a dataset this call created: leave no trace.
            shutil.rmtree(root, ignore_errors=True)
    return report


def _outcome(res: _Result) -> FileOutcome:
    if res.error:
        return FileOutcome(res.path, "failed", reason=res.error)
    if res.staged is None:
        return FileOutcome(res.path, "skipped", reason="already in the dataset (same sha256)")
    s = res.staged
    return FileOutcome(res.path, "added", s.session, s.frames, recovered=bool(s.row["recovered"]))


def _known_hashes(root: Path) -> set[str]:
    table = store.read_table(root, fmt.SESSIONS_FILE, fmt.SESSIONS_SCHEMA)
    return set(table.column("source_sha256").to_pylist())


def _commit(root: Path, results: list[_Result], report: ConvertReport,
            on_wait: Callable[[str], None] | None = None, *, fail_fast: bool = False) -> None:
    staged = [r.staged for r in results if r.staged is not None]
    if not staged:
        return
    by_path = {o.path: o for o in report.files}
    with store.locked(root, on_wait=on_wait):
        # Another converter may have committed the same file since the workers started.
        known = _known_hashes(root)
        change = store.Change(store.read_table(root, fmt.SESSIONS_FILE, fmt.SESSIONS_SCHEMA),
                              store.read_table(root, fmt.SEGMENTS_FILE, fmt.SEGMENTS_SCHEMA),
                              store.dataset_robots(root))
        rows, segs = [], []
        new_models: set[str] = set()
        for res in results:
            s = res.staged
            if s is None:
                continue
            if s.row["source_sha256"] in known:
                o = by_path[res.path]
                o.status, o.reason, o.session = "skipped", "already in the dataset (same sha256)", None
                continue
            try:  # a robot the dataset has not seen yet adds its columns (schema evolution)
                robots = fmt.union_robots(change.robots, s.robots, str(res.path))
            except DatasetError as exc:
                if fail_fast:
                    raise InputFileError(str(exc)) from None
                o = by_path[res.path]
                o.status, o.reason, o.session = "failed", str(exc), None
                continue
            change.robots = robots
            known.add(s.row["source_sha256"])
            for table in fmt.PARTITION_DIRS:
                part = fmt.partition_dir(s.staging, table, s.session)
                if table not in fmt.OPTIONAL_DIRS or part.is_dir():  # camera, attention: only some sessions
                    change.add.append((part, f"{table}/{part.name}"))
            staged_model = fmt.model_file(s.staging, s.mjcf_sha256) if s.mjcf_sha256 else None
            if staged_model is not None and staged_model.is_file() \
                    and not fmt.model_file(root, s.mjcf_sha256).exists() and s.mjcf_sha256 not in new_models:
                new_models.add(s.mjcf_sha256)
                change.add.append((staged_model, f"{fmt.MODELS_DIR}/{staged_model.name}"))
            rows.append(s.row)
            segs += s.segments
        if not rows and (root / fmt.INFO_FILE).exists():
            return
        change.sessions = pa.concat_tables([change.sessions,
                                            pa.Table.from_pylist(rows, schema=fmt.SESSIONS_SCHEMA)])
        change.segments = pa.concat_tables([change.segments,
                                            pa.Table.from_pylist(segs, schema=fmt.SEGMENTS_SCHEMA)])
        store.apply(root, change)

