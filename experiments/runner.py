"""Running an experiment in its folder: options, the folder's identity, stages cached by content hash, progress.

An experiment folder::

    <out>/
      experiment.json     which experiment, seed, quick or full, its whole config, package version
      stages.json         per finished stage: its key (content hash of its inputs) and the sha256 of its files
      <stage>/            what each stage wrote (sessions, dataset, models, ...)
      results.json        every figure of the report and the per-item values they come from
      report.md           setup, "thesis | ours" tables, verdicts
      *.png               figures
      replay/replay.rrd   the Rerun replay (a stage, so --resume reuses it)
      run.json            wall time per stage and which stages were reused, one entry per invocation

The same seed gives the same results.json, report.md and figures; run.json and the recordings' wall-clock
metadata (hence session ids) differ between runs.

A stage's key is the sha256 of its name, its parameters, the package version and file formats, and the keys and
file hashes of the stages it depends on. `--resume` reuses a stage whose key and files are unchanged; anything else is
recomputed, and so is everything after it whose inputs changed.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path
from typing import Any, TypeVar

from sensorimotor import __version__
from sensorimotor.errors import OutputExistsError, SensorimotorError, UsageError
from sensorimotor.console import check_parent
from sensorimotor.loads import parse_json, read_text
from sensorimotor.paths import check_replace, file_sha256, is_sha256, write_text_atomic

T = TypeVar("T")
R = TypeVar("R")

EXPERIMENT_FILE = "experiment.json"
STAGES_FILE = "stages.json"
RUN_FILE = "run.json"
#: Bytes an experiment.json, stages.json or run.json may have (ours are a few KB to a few hundred KB).
MAX_JSON_BYTES = 64 << 20
FORMAT = "sensorimotor-experiment/1"


@dataclass(frozen=True)
class RunOptions:
    """How to run an experiment.

    Attributes:
        out: the experiment's folder.
        seed: the experiment seed; every session, split, target and model seed derives from it.
        quick: the reduced version (about a minute; for tests).
        resume: reuse the finished stages of an existing folder of the same experiment, seed and size.
        force: start over in an existing folder of an experiment (its contents are deleted).
        jobs: parallel workers (0 = one per CPU).
        engine: "local" or "ray".
        quiet: no progress bars.
        reuse_from: other experiment folders (e.g. the siblings of one `run all`) whose finished stages with the
            same key and intact files are brought in instead of computed (`stage_reuse`).
    """

    out: Path
    seed: int = 0
    quick: bool = False
    resume: bool = False
    force: bool = False
    jobs: int = 1
    engine: str = "local"
    quiet: bool = False
    reuse_from: tuple[Path, ...] = ()


def to_jsonable(value: Any) -> Any:
    """Plain JSON values from dataclasses, numpy arrays and scalars, paths and tuples (NaN -> None)."""
    import numpy as np

    if is_dataclass(value) and not isinstance(value, type):
        return to_jsonable(asdict(value))
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    if isinstance(value, float):
        return None if not math.isfinite(value) else value
    if isinstance(value, Path):
        return str(value)
    return value


def canonical(value: Any) -> str:
    return json.dumps(to_jsonable(value), sort_keys=True, separators=(",", ":"))


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def code_version() -> str:
    """What a stage's key holds of the code: the package version and the formats of the files stages write (log,
    dataset, model artifact), so that a release or a format change redoes the stages, while editing the reports
    does not invalidate recordings."""
    from sensorimotor.datasets.format import FORMAT_VERSION as DATASET_FORMAT
    from sensorimotor.recorder.log.schemas import LOG_FORMAT
    from sensorimotor.training._artifacts import FORMAT_VERSION as ARTIFACT_FORMAT

    return f"{__version__}|{LOG_FORMAT}|{DATASET_FORMAT}|pair/{ARTIFACT_FORMAT}"


def write_json(path: Path, value: Any) -> None:
    """Write `value` as indented JSON atomically (`paths.write_text_atomic`: an exclusively created temp file
    beside it, then a rename; a link planted at `path` or at any temp name is never written through)."""
    write_text_atomic(path, json.dumps(to_jsonable(value), indent=2, sort_keys=False) + "\n")


def read_manifest(path: Path) -> dict[str, Any]:
    """The stages of `stages.json` ({} if it does not exist), each checked to be a stage entry of ours.

    Raises:
        UsageError: not JSON, too large or too deep, or an entry that is not ``{"key": str, "value": ...,
            "files": {path: sha256}}`` (one line naming the file and the entry).
    """
    if not os.path.lexists(path):
        return {}
    bad = f"{str(path)!r} is not a stages file of ours"
    try:
        manifest = parse_json(read_text(path, UsageError, max_bytes=MAX_JSON_BYTES, what="stages file"))
    except ValueError as exc:
        raise UsageError(f"{bad} ({' '.join(str(exc).split())[:120]}): pass --force to start over") from None
    if not isinstance(manifest, dict):
        raise UsageError(f"{bad} (expected an object of stages): pass --force to start over")
    for name, entry in manifest.items():
        ok = isinstance(entry, dict) and isinstance(entry.get("key"), str) and "value" in entry \
            and isinstance(entry.get("files"), dict) \
            and all(isinstance(k, str) and is_sha256(v) for k, v in entry["files"].items())
        if not ok:
            raise UsageError(f"{bad} (stage {name[:40]!r} is {repr(entry)[:60]}): pass --force to start over")
    return manifest


def _describe(doc: dict[str, Any]) -> str:
    size = "quick" if doc.get("quick") else "full"
    return f"experiment {doc.get('experiment')!r} with seed {doc.get('seed')} ({size})"


def prepare_folder(name: str, options: RunOptions, config: Any) -> dict[str, Any]:
    """Create or check the experiment folder; returns the manifest of reusable stages ({} unless resuming).

    Raises:
        UsageError: `--resume` on a folder of another experiment, seed or size (naming both), or a folder that
            is not an experiment's. OutputExistsError: the folder exists and neither --resume nor --force is given.
    """
    out = Path(options.out)
    doc = {"format": FORMAT, "experiment": name, "seed": options.seed, "quick": options.quick,
           "package_version": __version__, "config": to_jsonable(config)}
    if out.exists() and not out.is_dir():
        raise UsageError(f"output {str(out)!r} is a file: give a folder for the experiment")
    if out.is_dir() and any(out.iterdir()):
        ident = out / EXPERIMENT_FILE
        if not ident.is_file():
            raise UsageError(f"output folder {str(out)!r} exists and is not an experiment folder (no "
                             f"{EXPERIMENT_FILE}): choose another -o")
        try:
            found = parse_json(read_text(ident, UsageError, max_bytes=MAX_JSON_BYTES, what="experiment file"))
            if not isinstance(found, dict) or found.get("format") != FORMAT:
                raise ValueError("unknown format")
        except ValueError:
            raise UsageError(f"{str(ident)!r} is not a valid experiment file: choose another -o") from None
        if options.resume:
            if (found.get("experiment"), found.get("seed"), bool(found.get("quick"))) != \
                    (name, options.seed, options.quick):
                raise UsageError(f"cannot resume {str(out)!r}: it holds {_describe(found)}, not {_describe(doc)}")
            manifest = read_manifest(out / STAGES_FILE)
            write_json(ident, doc)
            return manifest
        if not options.force:
            raise OutputExistsError(f"output folder {str(out)!r} holds {_describe(found)}: pass --resume to "
                                    "continue it or --force to start over")
        # An experiment folder, but never the working folder, a parent of it or a link (docs/security.md).
        check_replace(out, force=True, kind="experiment folder", is_kind=lambda p: True)
        shutil.rmtree(out)
    check_parent(out)  # the rule of every command: a missing parent folder is a typo, not a tree to grow
    out.mkdir(exist_ok=True)
    write_json(out / EXPERIMENT_FILE, doc)
    return {}


@dataclass
class StageRecord:
    """What `run.json` says about one stage."""

    name: str
    key: str
    reused: bool
    wall_s: float
    reused_from: str | None = None  # the sibling folder a reused stage came from, relative to ours


@dataclass
class Run:
    """One experiment run: its folder, engine, progress and stage cache. Experiments get one from `run_experiment`.

    Attributes:
        name: the experiment's name.
        options: the run options.
        folder: the experiment folder.
        engine: the execution engine (`sensorimotor.engine`).
        progress: a rich-like progress (one task per stage or per fan-out).
    """

    name: str
    options: RunOptions
    folder: Path
    engine: Any
    progress: Any
    manifest: dict[str, Any] = field(default_factory=dict)
    records: list[StageRecord] = field(default_factory=list)
    _code: str = field(default_factory=code_version)

    @property
    def seed(self) -> int:
        return self.options.seed

    @property
    def quick(self) -> bool:
        return self.options.quick

    def key(self, name: str, params: Any, deps: Iterable[str] = ()) -> str:
        deps = list(deps)
        missing = [d for d in deps if d not in self.manifest]
        if missing:
            raise SensorimotorError(f"stage {name!r} depends on stage {missing[0]!r}, which has not run")
        # A dependency counts by its key and by the content of its files (a recomputed recording that came out
        # different changes everything downstream).
        return sha256_text(canonical({"stage": name, "params": params, "code": self._code,
                                      "deps": {d: [self.manifest[d]["key"], sha256_text(canonical(
                                          self.manifest[d]["files"]))] for d in deps}}))

    def stage(self, name: str, params: Any, fn: Callable[[Path], Any], deps: Iterable[str] = ()) -> Any:
        """Run stage `name` (or reuse it, when resuming and its key and files are unchanged).

        `fn(folder)` writes only into `folder` (``<out>/<name>/``, created empty) and returns a JSON-able value,
        which is what later runs get back when the stage is reused.
        """
        deps = list(deps)
        key = self.key(name, params, deps)
        folder = self.folder / name
        entry = self.manifest.get(name)
        t0 = time.perf_counter()
        if entry and entry.get("key") == key and self._files_intact(folder, entry.get("files", {})):
            self.records.append(StageRecord(name, key, True, 0.0))
            task = self.progress.add_task(f"{self.name}: {name}", total=1, info="reused")
            self.progress.update(task, completed=1)
            return entry["value"]
        # A stage that is redone invalidates everything recorded after it.
        self.manifest.pop(name, None)
        if folder.is_symlink():  # a planted link: removed itself, never followed into (rmtree would refuse)
            folder.unlink()
        elif folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        if (brought := self._from_sibling(name, key, sha256_text(canonical(params)), folder, t0)) is not None:
            return brought
        value = to_jsonable(fn(folder))
        files = {str(p.relative_to(folder)): file_sha256(p) for p in sorted(folder.rglob("*")) if p.is_file()}
        # the parameters' own hash beside the key (which also holds the code version and the dependencies'
        # files): what tests compare to prove a refactor left a stage's inputs unchanged
        self.manifest[name] = {"key": key, "params": sha256_text(canonical(params)), "value": value, "files": files}
        write_json(self.folder / STAGES_FILE, self.manifest)
        self.records.append(StageRecord(name, key, False, round(time.perf_counter() - t0, 3)))
        return value

    def _from_sibling(self, name: str, key: str, params_hash: str, folder: Path, t0: float) -> Any:
        """The value of stage `name` brought in from a sibling experiment folder (`RunOptions.reuse_from`) with the
        same key and intact files, recorded as reused from there; None if no sibling has it."""
        from sensorimotor.experiments.stage_reuse import reuse_stage

        siblings = [Path(s) for s in self.options.reuse_from if Path(s).resolve() != self.folder.resolve()]
        found = reuse_stage(siblings, name, key, folder) if siblings else None
        if found is None:
            return None
        entry, sibling = found
        origin = os.path.relpath(sibling, self.folder)
        self.manifest[name] = {"key": key, "params": params_hash, "value": entry["value"],
                               "files": dict(entry["files"]), "reused_from": origin}
        write_json(self.folder / STAGES_FILE, self.manifest)
        # the wall time of bringing the files in and hashing them
        self.records.append(StageRecord(name, key, True, round(time.perf_counter() - t0, 3), origin))
        task = self.progress.add_task(f"{self.name}: {name}", total=1, info=f"reused from {origin}")
        self.progress.update(task, completed=1)
        return entry["value"]

    @staticmethod
    def _files_intact(folder: Path, files: dict[str, str]) -> bool:
        if not folder.is_dir():
            return False
        present = {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}
        if present != set(files):
            return False
        return all(file_sha256(folder / rel) == sha for rel, sha in files.items())

    def map(self, fn: Callable[[T], R], items: list[T], description: str, info: Callable[[R], str] | None = None,
            *, task: Any = None, weight: Callable[[R], float] | None = None) -> list[R]:
        """`engine.map(fn, items)` with a progress task advancing per finished item (results in input order).

        `task`: a task of `self.progress` to advance instead of a new one (`description` is then unused), by
        `weight(result)` per item (default 1): e.g. samples, for work counted in samples rather than items."""
        if task is None:
            task = self.progress.add_task(f"{self.name}: {description}", total=len(items), info="")
        out = []
        for result in self.engine.map(fn, items):
            out.append(result)
            self.progress.update(task, advance=weight(result) if weight else 1, info=info(result) if info else "")
        return out

    def task(self, description: str, total: float | None) -> Callable[..., None]:
        """A progress task for work done in this process: returns `advance(n=1, info="")`."""
        task = self.progress.add_task(f"{self.name}: {description}", total=total, info="")

        def advance(n: float = 1, info: str = "") -> None:
            self.progress.update(task, advance=n, info=info)

        return advance


@dataclass(frozen=True)
class Outcome:
    """What an experiment's `run` returns: the results and the report's Markdown, figures already written."""

    results: dict[str, Any]
    report: str
    verdicts: dict[str, bool | None]


def run_experiment(experiment: Any, options: RunOptions, progress: Any = None) -> dict[str, Any]:
    """Run `experiment` (a registry entry) with `options`; returns a summary (folder, verdicts, wall time).

    Writes results.json, report.md and run.json into the folder (the experiment writes its figures and replay).
    """
    from contextlib import nullcontext

    from sensorimotor.console import make_progress
    from sensorimotor.engine import get_engine

    engine = get_engine(options.engine, options.jobs)
    config = experiment.config(quick=options.quick, seed=options.seed)
    fresh = not Path(options.out).exists()
    manifest = prepare_folder(experiment.name, options, config)
    t0 = time.perf_counter()
    run = None
    try:
        with (nullcontext(progress) if progress is not None else make_progress(options.quiet)) as prog:
            run = Run(experiment.name, options, Path(options.out), engine, prog, manifest)
            outcome: Outcome = experiment.run(run, config)
    except BaseException:
        # A folder this call made and no stage finished in: nothing to resume, so nothing is left behind (a
        # corrected run would otherwise be refused as "exists").
        if fresh and (run is None or not run.records):
            shutil.rmtree(options.out, ignore_errors=True)
        raise
    results = {"experiment": experiment.name, "seed": options.seed, "quick": options.quick,
               "verdicts": outcome.verdicts, **outcome.results}
    write_json(run.folder / "results.json", results)
    write_text_atomic(run.folder / "report.md", outcome.report)
    wall = round(time.perf_counter() - t0, 1)
    # One entry per invocation (a resumed run keeps the timings of the runs before it).
    history = []
    if options.resume and (run.folder / RUN_FILE).is_file():
        try:  # the earlier runs' timings, if the file is one of ours; else they are dropped, not trusted
            runs = parse_json(read_text(run.folder / RUN_FILE, UsageError, max_bytes=MAX_JSON_BYTES)).get("runs", [])
            history = [r for r in runs if isinstance(r, dict)] if isinstance(runs, list) else []
        except (ValueError, AttributeError, UsageError):
            history = []
    history.append({"wall_s": wall, "resume": options.resume, "jobs": engine.jobs, "engine": options.engine,
                    "cpus": os.cpu_count(), "stages": [asdict(r) for r in run.records]})
    write_json(run.folder / RUN_FILE, {"experiment": experiment.name, "wall_s": wall, "runs": history})
    return {"experiment": experiment.name, "folder": str(run.folder), "verdicts": outcome.verdicts, "wall_s": wall,
            "reused": [r.name for r in run.records if r.reused]}
