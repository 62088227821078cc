"""Running a campaign: sessions in parallel through an engine, a `campaign.json` manifest, resume (DESIGN §9).

The campaign folder holds `campaign.json` and `sessions/<name>.mcap`. A session is recorded into a temporary
file beside its target (created exclusively) and renamed over it only when complete, so a file under its
final name is a finished session: a resumed campaign checks it (complete MCAP, same sha256 as the manifest
says when it says one) and skips it; a temporary file left by a killed run is deleted and its session redone
from scratch. With a dataset, each worker converts its session as soon as it is recorded (the dataset's lock
and journal serialise the commits), so a crash loses at most the sessions in flight.

The manifest is written by the parent only, atomically (`temp_beside` + rename), after every session.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterator
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from sensorimotor.campaign import SessionSpec
from sensorimotor.errors import ConfigError, SensorimotorError, UsageError
from sensorimotor.paths import check_component, inside, is_sha256, temp_beside

MANIFEST = "campaign.json"
SESSIONS_DIR = "sessions"
FORMAT = 1


@dataclass(frozen=True)
class Job:
    """What one worker needs: the session, the campaign folder, the dataset (or None), the clock to stamp."""

    spec: SessionSpec
    root: str
    dataset: str | None = None
    expected_sha256: str | None = None
    source_date_epoch: str | None = None


@dataclass
class Outcome:
    """One session's result: status is "recorded", "skipped" (finished before) or "failed"."""

    name: str
    kind: str
    options: dict[str, Any]
    file: str
    status: str
    sha256: str | None = None
    frames: int = 0
    sim_time: float = 0.0
    wall_time: float = 0.0
    detections: int = 0
    dataset: str | None = None  # "added", "skipped" (already there) or the conversion's error
    error: str | None = None


def build_config(kind: str, options: dict[str, Any]) -> Any:
    """The recorder's config of a normalised session (`campaign.normalise`), validated."""
    o = dict(options)
    robot = {"robot_file": o.pop("robot_file", None), "effector_link": o.pop("effector", None),
             "camera_pos": tuple(o.pop("camera_pos")) if "camera_pos" in o else None,
             "camera_target": tuple(o.pop("camera_target")) if "camera_target" in o else None,
             "camera_fov": o.pop("camera_fov", None)}
    if kind == "babble":
        from sensorimotor.recorder.loop.session import BabbleConfig

        return BabbleConfig(**o, **robot).validate()
    if kind == "teach":
        from sensorimotor.recorder.behaviours.teaching import TeachConfig, TeachParams

        curved = o.pop("curved", None)
        teach = TeachParams() if curved is None else TeachParams(curved_fraction=float(curved))
        return TeachConfig(**o, teach=teach, **robot).validate()
    if kind == "trajectory":
        from sensorimotor.recorder.behaviours.trajectory import TrajectoryConfig

        return TrajectoryConfig(**o, **robot).validate()
    if kind == "attend":  # renders every attention iteration: needs an OpenGL context (MUJOCO_GL=egl)
        from sensorimotor.recorder.behaviours.attention import AttendConfig, AttendParams
        from sensorimotor.recorder.perception.egosphere import AttentionConfig

        attend = AttendParams(objects=o.pop("objects")) if "objects" in o else AttendParams()
        attention = AttentionConfig(depth=o.pop("depth")) if "depth" in o else AttentionConfig()
        return AttendConfig(**o, attend=attend, attention=attention, **robot).validate()
    from sensorimotor.recorder.behaviours.actions import check_action, check_episodes, check_objects

    check_action(o.get("action", "mixed")), check_objects(o.get("objects", 1))
    if kind == "demo":
        check_episodes(o.get("episodes", 10))
        from sensorimotor.recorder.behaviours.demonstration import DemoConfig

        return DemoConfig(**o).validate()
    from sensorimotor.recorder.behaviours.exploration import ExploreConfig

    return ExploreConfig(**o).validate()


def validate(specs: list[SessionSpec]) -> None:
    """Build every session's config before any is recorded, so a bad value is one line, not a failed session.

    Raises:
        ConfigError: the first invalid session, named with its options.
    """
    for s in specs:
        try:
            build_config(s.kind, s.options)
        except (UsageError, TypeError) as exc:
            raise ConfigError(f"session {s.kind} {json.dumps(s.options)}: {exc}") from None


def _stats(path: Path) -> tuple[bool, int, float, int]:
    """(complete and not interrupted, frames, simulated s, effector detections) of a session file."""
    from sensorimotor.recorder.log.inspect import inspect_file

    r = inspect_file(path)
    end = r.session_end or {}
    ok = r.complete and end.get("interrupted") is False
    return ok, int(r.frames), float(r.duration_s), int(r.detections or 0)


def _land(out: Outcome, path: Path, dataset: str) -> None:
    """Convert the finished session into `dataset` (its lock serialises concurrent commits)."""
    from sensorimotor.datasets.convert import ConvertConfig, convert

    try:
        report = convert(ConvertConfig((path,), Path(dataset), jobs=1, engine="local"), on_wait=lambda m: None)
    except SensorimotorError as exc:
        out.dataset = f"failed: {exc}"
        return
    f = report.files[0]
    out.dataset = f.status if f.status != "failed" else f"failed: {f.reason}"


def run_session(job: Job) -> Outcome:
    """Worker: skip a finished session, else record it from scratch; then land it in the dataset.

    Failures come back as an `Outcome` with status "failed", never raised, so the other sessions go on.
    """
    spec, root = job.spec, Path(job.root)
    out = Outcome(spec.name, spec.kind, spec.options, spec.file, "failed")
    final = root / spec.file
    start = time.perf_counter()
    try:
        from sensorimotor.recorder.log.log_reader import file_sha256

        if final.is_file() and not final.is_symlink():
            sha = file_sha256(final)
            ok, frames, sim, det = _stats(final)
            if ok and job.expected_sha256 in (None, sha):
                out.status, out.sha256, out.frames, out.sim_time, out.detections = "skipped", sha, frames, sim, det
            else:
                final.unlink()  # damaged or changed since: redone from scratch
        if out.status != "skipped":
            for stale in final.parent.glob(f".{final.name}.tmp-*"):  # what a killed run left
                stale.unlink(missing_ok=True)
            cfg = build_config(spec.kind, spec.options)
            if job.source_date_epoch is not None:
                os.environ["SOURCE_DATE_EPOCH"] = job.source_date_epoch
            from sensorimotor.recorder.loop.frame_loop import record

            fd, tmp = temp_beside(final)
            os.close(fd)
            try:
                summary = record(cfg, tmp, progress_every=10**9)
                if summary.interrupted:
                    raise SensorimotorError("interrupted")
                os.replace(tmp, final)
            finally:
                tmp.unlink(missing_ok=True)
            out.status, out.sha256, out.frames = "recorded", file_sha256(final), summary.frames
            out.sim_time, out.detections = summary.duration, summary.detections
        if job.dataset is not None:
            _land(out, final, job.dataset)
    except SensorimotorError as exc:
        out.status, out.error = "failed", str(exc)
    except Exception as exc:  # one session's unexpected failure is reported, the campaign goes on
        out.status, out.error = "failed", f"{type(exc).__name__}: {exc}"
    out.wall_time = time.perf_counter() - start
    return out


def read_manifest(root: Path) -> dict[str, dict[str, Any]]:
    """name -> entry of `root/campaign.json` (empty when there is none). Entries are checked: names against
    `<kind>-<12 hex>`, files inside `sessions/`, hashes as 64 hex."""
    from sensorimotor.loads import read_json

    path = root / MANIFEST
    if not path.exists():
        return {}
    doc = read_json(path, ConfigError, what="campaign manifest")
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("sessions"), list):
        raise ConfigError(f"campaign manifest {str(path)!r} is not a format-{FORMAT} campaign.json")
    entries = {}
    for e in doc["sessions"]:
        name = e.get("name") if isinstance(e, dict) else None
        check_component(name, "session name in campaign.json", ConfigError)
        if e.get("file") != f"{SESSIONS_DIR}/{name}.mcap":
            raise ConfigError(f"campaign manifest {str(path)!r}: session {name!r} names the file {e.get('file')!r}")
        inside(root, e["file"], "session file", ConfigError)
        if e.get("sha256") is not None and not is_sha256(e["sha256"]):
            raise ConfigError(f"campaign manifest {str(path)!r}: session {name!r} has no valid sha256")
        entries[name] = e
    return entries


def write_manifest(root: Path, entries: dict[str, dict[str, Any]]) -> None:
    """Write `campaign.json` atomically (exclusive temp file beside it, renamed over it)."""
    path = root / MANIFEST
    fd, tmp = temp_beside(path)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump({"format": FORMAT, "sessions": list(entries.values())}, f, indent=1, sort_keys=True)
            f.write("\n")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def check_folder(root: Path) -> None:
    """Refuse `root` unless it is missing, empty or a campaign folder (nothing is created).

    Raises:
        UsageError: `root` exists and is neither empty nor a campaign folder.
    """
    root = Path(root)
    if root.is_symlink() or (root.exists() and not root.is_dir()):
        raise UsageError(f"campaign folder {str(root)!r} is not a folder")
    if root.is_dir() and not (root / MANIFEST).exists() and any(root.iterdir()):
        raise UsageError(f"{str(root)!r} exists and is not a campaign folder (no {MANIFEST}): give a new or "
                         "empty folder, or the folder of the campaign to resume")


def prepare(root: Path) -> dict[str, dict[str, Any]]:
    """Make or reopen the campaign folder `root` (`check_folder` first); returns its manifest entries."""
    root = Path(root)
    check_folder(root)
    root.mkdir(exist_ok=True)
    sessions = root / SESSIONS_DIR
    if sessions.is_symlink():
        raise UsageError(f"{str(sessions)!r} is a symbolic link: a campaign writes only into its own folder")
    sessions.mkdir(exist_ok=True)
    entries = read_manifest(root)
    if not (root / MANIFEST).exists():
        write_manifest(root, entries)  # from now on the folder is a campaign's
    return entries


@dataclass
class CampaignReport:
    """Every session's outcome in plan order, and the campaign's wall time (s)."""

    outcomes: list[Outcome] = field(default_factory=list)
    wall_time: float = 0.0

    def count(self, status: str) -> int:
        return sum(o.status == status for o in self.outcomes)


def run(specs: list[SessionSpec], root: Path, *, engine: Any, dataset: Path | None = None,
        on_outcome: Callable[[Outcome], None] | None = None) -> CampaignReport:
    """Record `specs` into the campaign folder `root` through `engine` (`sensorimotor.engine`).

    The manifest is rewritten after every session, so an interruption keeps what finished.
    """
    root = Path(root)
    entries = prepare(root)
    for s in specs:  # every planned session is in the manifest from the start, "pending" until it lands
        entries.setdefault(s.name, asdict(Outcome(s.name, s.kind, s.options, s.file, "pending")))
    write_manifest(root, entries)
    if dataset is not None:
        from sensorimotor.datasets import store

        store.ensure_dataset(Path(dataset))  # before the workers, so none of them races to create it
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    jobs = [Job(s, str(root), str(dataset) if dataset is not None else None,
                entries[s.name].get("sha256") if entries[s.name].get("status") != "failed" else None, epoch)
            for s in specs]
    report = CampaignReport()
    start = time.perf_counter()
    results: Iterator[Outcome] = engine.map(run_session, jobs)
    try:
        for o in results:
            _land_outcome(report, entries, root, o, on_outcome)
    except BrokenProcessPool:
        # A local worker was killed (the OS, a user): the pool is gone; the sessions not back yet are failed
        # here and redone from scratch by the next run (Ray retries such a task itself).
        for s in specs[len(report.outcomes):]:
            _land_outcome(report, entries, root, Outcome(s.name, s.kind, s.options, s.file, "failed",
                                                         error="a worker process died (killed?); run the "
                                                               "same command again to redo it"), on_outcome)
    report.wall_time = time.perf_counter() - start
    return report


def _land_outcome(report: CampaignReport, entries: dict[str, dict[str, Any]], root: Path, o: Outcome,
                  on_outcome: Callable[[Outcome], None] | None) -> None:
    report.outcomes.append(o)
    entries[o.name] = asdict(o)
    write_manifest(root, entries)
    if on_outcome:
        on_outcome(o)
