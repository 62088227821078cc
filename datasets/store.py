"""Atomic, locked changes to a dataset folder.

A change (add sessions, remove sessions) is one transaction:

1. under an exclusive `fcntl.flock` on ``<dataset>/.lock``,
2. a journal ``.txn/txn.json`` lists every path the change will add and every path it will remove, and hard
   links of the current tables are kept in ``.txn/backup/`` — both written *before* anything in the dataset
   changes,
3. partitions are renamed into place (removed ones renamed into ``.txn/trash/``), the tables rewritten to
   temp files and renamed over the old ones, `dataset.json` last,
4. the journal file is deleted (the commit point), then the rest of ``.txn/``.

If the process dies anywhere in 2–3, the next writer (or `open_dataset`) finds the journal and rolls back,
so the dataset is exactly as it was (`journal`: every entry is checked before anything is undone). All
renames stay inside the dataset folder (one file system). Every path a change touches matches the patterns
of what a change writes and resolves inside the dataset.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import re
import shutil
import socket
import stat
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from sensorimotor import __version__
from sensorimotor.datasets import format as fmt
from sensorimotor.datasets import journal
from sensorimotor.datasets.journal import TABLE_FILES, pending, read_journal, rollback
from sensorimotor.datasets.stats import compute_stats
from sensorimotor.errors import DatasetError
from sensorimotor.loads import parse_json
from sensorimotor.paths import inside, write_via_temp

__all__ = ["TABLE_FILES", "Change", "apply", "clean_staging", "ensure_dataset", "lock_holder", "locked", "pending",
           "read_journal", "read_table", "rollback", "staging", "write_tables"]


def _default_on_wait(message: str) -> None:
    sys.stderr.write(message + "\n")
    sys.stderr.flush()


_KINDS = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISDIR, "a folder"))


def _open_no_follow(path: Path, flags: int) -> int:
    """os.open of a regular file that refuses a symbolic link at `path` (a planted link must not redirect our
    writes) and anything else that is not a regular file (O_NONBLOCK: opening a FIFO does not wait)."""
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0), 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise DatasetError(f"{str(path)!r} is a symbolic link: refusing to follow it") from None
        raise DatasetError(f"{str(path)!r} cannot be opened: {exc.strerror or exc}") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
        raise DatasetError(f"{str(path)!r} is {kind}, not a lock file of ours: remove it")
    return fd


def lock_holder(root: Path) -> str:
    """Who holds (or last held) the lock, from what the holder wrote into the lock file: "pid N on HOST"."""
    try:
        fd = _open_no_follow(Path(root) / fmt.LOCK_FILE, os.O_RDONLY)
    except DatasetError:
        return "another process"
    try:
        data = parse_json(os.read(fd, 4096) or b"{}")
    except ValueError:
        data = None
    finally:
        os.close(fd)
    if not isinstance(data, dict) or not isinstance(data.get("pid"), int) or isinstance(data["pid"], bool):
        return "another process"
    host, since = data.get("host"), data.get("since")
    where = f" on host {host!r}" if isinstance(host, str) and 0 < len(host) <= 255 else ""
    when = f" since {since!r}" if isinstance(since, str) and len(since) <= 40 else ""
    return f"pid {data['pid']}{where}{when}"


@contextmanager
def locked(root: Path, *, blocking: bool = True,
           on_wait: Callable[[str], None] | None = None) -> Iterator[bool]:
    """Hold the dataset's exclusive lock; yields False (without the lock) if not `blocking` and it is taken.

    While waiting, `on_wait` (default: a line on stderr) is told once who holds the lock. The holder writes
    its pid, host and start time into the lock file. Taking the lock rolls back an interrupted change and
    removes the staging folders of killed converts.
    """
    root = Path(root)
    fd = _open_no_follow(root / fmt.LOCK_FILE, os.O_RDWR | os.O_CREAT)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not blocking:
                yield False
                return
            (on_wait or _default_on_wait)(f"waiting for the lock on dataset {str(root)!r}: held by "
                                          f"{lock_holder(root)}")
            fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                      "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}).encode(), 0)
            rollback(root)
            clean_staging(root)
            yield True
        finally:
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


# --- staging folders of converts ---------------------------------------------------------------------------
_STAGING_ENTRY = re.compile(r"^([0-9a-f]{32})(\.lock|\.lock\.tmp)?$")


@contextmanager
def staging(root: Path) -> Iterator[Path]:
    """A new ``.staging/<uuid>/`` folder for one convert, removed afterwards.

    While it lives, the convert holds a lock on ``.staging/<uuid>.lock`` (created as ``<uuid>.lock.tmp``,
    locked, then renamed, so the ``.lock`` name is never seen unlocked); `clean_staging` tells a killed
    convert's leftovers from a running one's by that lock.
    """
    base = Path(root) / fmt.STAGING_DIR
    if base.is_symlink() or (base.exists() and not base.is_dir()):
        raise DatasetError(f"{str(base)!r} is not a folder: refusing to stage files through it")
    for _ in range(100):  # a cleaner may remove .staging/ or our unlocked temp lock in between: start again
        name = uuid.uuid4().hex
        try:
            base.mkdir(exist_ok=True)
        except FileExistsError:  # another convert's `rmdir` between mkdir's EEXIST and its is_dir check
            continue
        try:
            fd = os.open(base / f"{name}.lock.tmp", os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
        except FileNotFoundError:
            continue
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            os.rename(base / f"{name}.lock.tmp", base / f"{name}.lock")
            break
        except FileNotFoundError:
            os.close(fd)
    else:
        raise DatasetError(f"cannot create a staging folder in {str(base)!r}")
    folder = base / name
    try:
        folder.mkdir()
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)
        (base / f"{name}.lock").unlink(missing_ok=True)
        os.close(fd)
        try:
            base.rmdir()
        except OSError:
            pass


def _held(lock: Path) -> bool:
    """True when a live process holds the flock on `lock` (a regular file)."""
    try:
        fd = os.open(lock, os.O_RDWR | os.O_NOFOLLOW)
    except OSError:
        return lock.is_symlink()  # never touch what a link points to
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def clean_staging(root: Path) -> list[str]:
    """Remove what killed converts left in ``.staging/``; returns the uuids removed.

    Only entries of our own pattern (``<32 hex>``, ``<32 hex>.lock``, ``<32 hex>.lock.tmp``; folders that
    are real folders, not links) whose lock no live process holds are removed; anything else is left alone.
    """
    base = Path(root) / fmt.STAGING_DIR
    if base.is_symlink() or not base.is_dir():
        return []
    groups: dict[str, list[Path]] = {}
    for entry in base.iterdir():
        m = _STAGING_ENTRY.fullmatch(entry.name)
        if m:
            groups.setdefault(m.group(1), []).append(entry)
    removed = []
    for name, entries in sorted(groups.items()):
        locks = [e for e in entries if e.name != name]
        if any(_held(lock) for lock in locks):
            continue  # a running convert
        folder = base / name
        if folder.is_dir() and not folder.is_symlink():
            shutil.rmtree(folder, ignore_errors=True)
        elif os.path.lexists(folder):
            continue  # not a folder of ours
        for lock in locks:
            lock.unlink(missing_ok=True)
        removed.append(name)
    try:
        base.rmdir()
    except OSError:
        pass
    return removed


#: table file -> (its key in dataset.json's counts, bytes one row may take uncompressed): what a table may
#: cost is known from its footer before it is loaded (a 259 KB file of 1 M identical rows once took 3 GB).
TABLE_BOUNDS = {fmt.SESSIONS_FILE: ("sessions", 1 << 20), fmt.SEGMENTS_FILE: ("segments", 64 << 10)}


def read_table(root: Path, name: str, schema: pa.Schema, *, counts: dict[str, int] | None = None) -> pa.Table:
    """A dataset table, or an empty one with `schema` if the file does not exist yet.

    Before the table is loaded, its footer's row count must equal dataset.json's count for it (`counts`, else
    read from dataset.json when there is one) and its declared uncompressed size must be within
    `TABLE_BOUNDS`; the sessions table's ids (read alone first) must be unique.

    Raises:
        DatasetError: unreadable, a count or size that does not match, duplicated session ids, nulls.
    """
    path = inside(root, name, "table")
    if not path.exists():
        return schema.empty_table()
    try:
        _check_footer(root, name, path, counts)
        table = pq.read_table(path, schema=schema)
    except (pa.ArrowException, OSError) as exc:
        raise DatasetError(f"{str(path)!r} cannot be read: {' '.join(str(exc).split())}") from None
    for f in schema:  # reading with a schema does not enforce it: a hand-written file may hold nulls
        if not f.nullable and table.column(f.name).null_count:
            raise DatasetError(f"{str(path)!r}: column {f.name!r} has null values, which the format does not allow")
    if name == fmt.SESSIONS_FILE:
        fmt.check_sessions(table, path)
    return table


def _write_parquet_atomic(table: pa.Table, path: Path) -> None:
    # A fresh, unguessable temp name (O_EXCL): a planted link beside the table cannot redirect the write.
    write_via_temp(path, lambda tmp: pq.write_table(table, tmp, compression="zstd"))


def _check_footer(root: Path, name: str, path: Path, counts: dict[str, int] | None) -> None:
    if name not in TABLE_BOUNDS:
        return
    key, row_bytes = TABLE_BOUNDS[name]
    if counts is None and (Path(root) / fmt.INFO_FILE).is_file():
        counts = fmt.read_info(root).counts
    meta = pq.ParquetFile(path).metadata
    rows = meta.num_rows
    expected = (counts or {}).get(key)
    if expected is not None and rows != expected:
        raise DatasetError(f"{str(path)!r} holds {rows:,} rows but {fmt.INFO_FILE} counts {expected:,} {key}: "
                           "the dataset is damaged (run `sensorimotor dataset validate`)")
    size = sum(meta.row_group(i).total_byte_size for i in range(meta.num_row_groups))
    if size > (rows + 1) * row_bytes:
        raise DatasetError(f"{str(path)!r} declares {size:,} bytes uncompressed for {rows:,} rows, more than "
                           f"{row_bytes:,} bytes a row: the dataset is damaged")
    if name == fmt.SESSIONS_FILE and rows:
        ids = pq.read_table(path, columns=["session"]).column("session")
        if pc.count_distinct(ids, mode="all").as_py() != rows:
            counted = pc.value_counts(ids)
            dup = next(v for v in counted.to_pylist() if v["counts"] > 1)
            raise DatasetError(f"{str(path)!r}: session id {repr(dup['values'])[:80]} appears {dup['counts']:,} "
                               "times: the dataset is damaged (each session is one row)")


@dataclass
class Change:
    """One transaction's content.

    Attributes:
        sessions: the complete new sessions table.
        segments: the complete new segments table.
        robots: the dataset's robots after the change (dataset.json's `robots`; only ever grows).
        add: (staged path, path relative to the dataset) pairs to rename into place.
        remove: paths relative to the dataset to remove.
    """

    sessions: pa.Table
    segments: pa.Table
    robots: fmt.Robots
    add: list[tuple[Path, str]] = field(default_factory=list)
    remove: list[str] = field(default_factory=list)


def ensure_dataset(root: Path) -> None:
    """Create an empty dataset folder at `root` if there is none (dataset.json is written by `apply`)."""
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise DatasetError(f"dataset path {str(root)!r} exists and is not a folder")
    if root.is_dir() and (root / fmt.INFO_FILE).exists():
        # refuses another format version (an earlier one opens read-only) before anything is written
        fmt.check_writable(root, fmt.read_info(root))
        return
    if root.is_dir() and any(p.name not in (fmt.LOCK_FILE, fmt.STAGING_DIR, fmt.TXN_DIR) for p in root.iterdir()):
        # Never scatter dataset files into an unrelated folder.
        raise DatasetError(f"{str(root)!r} exists and is not a sensorimotor dataset (no {fmt.INFO_FILE}); "
                           "give a new or empty folder")
    root.mkdir(parents=True, exist_ok=True)


def apply(root: Path, change: Change, *, fail_after_moves: bool = False) -> fmt.DatasetInfo:
    """Apply `change` atomically (the caller holds the lock). Returns the new dataset info.

    `fail_after_moves` raises in the middle of the transaction; tests use it to check the rollback.
    """
    root = Path(root)
    txn = root / fmt.TXN_DIR
    for rel in [r for _, r in change.add] + change.remove:
        if not (journal.PARTITION.fullmatch(rel) or journal.MODEL.fullmatch(rel)):
            raise DatasetError(f"refusing to change {rel!r} in dataset {str(root)!r}: a change writes only "
                               "frames/session=<id>, markers/session=<id> and models/<sha256>.xml")
        inside(root, rel, "dataset path", DatasetError)
    for _, rel in change.add:
        if os.path.lexists(root / rel):
            raise DatasetError(f"{root / rel} already exists in the dataset")
    txn.mkdir()
    (txn / "backup").mkdir()
    (txn / "trash").mkdir()
    existing = [name for name in TABLE_FILES if (root / name).exists()]
    for name in existing:
        os.link(root / name, txn / "backup" / name)
    removed = [(rel, f"trash/{i}") for i, rel in enumerate(change.remove) if (root / rel).exists()]
    added = [rel for _, rel in change.add]
    plan = {"added": added, "removed": removed,
            "created_tables": [n for n in TABLE_FILES if n not in existing]}
    fmt.write_json_atomic(txn / journal.JOURNAL, plan)
    journal.fsync_dir(txn)
    try:
        for rel, trash in removed:
            os.replace(root / rel, txn / trash)
        for src, rel in change.add:
            dst = root / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
        if fail_after_moves:
            raise DatasetError("simulated failure in the middle of a commit")
        info = write_tables(root, change.sessions, change.segments, change.robots)
    except BaseException:
        rollback(root)
        raise
    journal.remove_journal(txn)  # the commit point
    return info


def dataset_robots(root: Path) -> fmt.Robots:
    """The robots of the (current-format) dataset at `root`, none before its first commit."""
    if not (Path(root) / fmt.INFO_FILE).exists():
        return {}
    info = fmt.read_info(root)
    fmt.check_writable(root, info)
    return info.robots


def write_tables(root: Path, sessions: pa.Table, segments: pa.Table, robots: fmt.Robots) -> fmt.DatasetInfo:
    """Recompute stats and counts from the partitions on disk and (re)write every table, dataset.json last.

    `robots` are the dataset's robots: every session's robots must be among them.
    """
    root = Path(root)
    sessions = sessions.sort_by("session").cast(fmt.SESSIONS_SCHEMA)
    fmt.check_sessions(sessions, root / fmt.SESSIONS_FILE)  # never write a table that could not be read back
    segments = segments.sort_by([("session", "ascending"), ("segment", "ascending")]).cast(fmt.SEGMENTS_SCHEMA)
    ids = sessions.column("session").to_pylist()
    frame_files = [fmt.partition_dir(root, fmt.FRAMES_DIR, s) / fmt.PART_FILE for s in ids]
    marker_files = [fmt.partition_dir(root, fmt.MARKERS_DIR, s) / fmt.PART_FILE for s in ids]
    for sid, names in zip(ids, sessions.column("robots").to_pylist()):
        unknown = [r for r in names or [] if r not in robots]
        if unknown:
            raise DatasetError(f"session {sid} has robot(s) {', '.join(unknown)} that the dataset does not name")
    info = fmt.DatasetInfo.create(robots)
    stats = compute_stats(frame_files, marker_files, info)
    n_markers = sum(pq.ParquetFile(p).metadata.num_rows for p in marker_files)
    fps_values = sorted(set(v for v in sessions.column("fps").to_pylist() if v is not None))
    info = fmt.DatasetInfo.create(
        robots, fps=fps_values[0] if len(fps_values) == 1 else None,
        counts={"sessions": len(ids), "frames": int(pc.sum(sessions.column("frames")).as_py() or 0),
                "markers": n_markers, "segments": segments.num_rows},
        created_with=f"sensorimotor {__version__}", commit=uuid.uuid4().hex)
    # Attention sessions' saliency table: its features and the ego-spheres' node directions (`attention`).
    from sensorimotor.datasets.attention import describe

    att_features, info.egospheres, n_attention = describe(
        [fmt.partition_dir(root, fmt.ATTENTION_DIR, s) / fmt.PART_FILE for s in ids])
    info.features.update(att_features)
    if n_attention:
        info.counts["attention"] = n_attention
    _write_parquet_atomic(sessions, root / fmt.SESSIONS_FILE)
    _write_parquet_atomic(segments, root / fmt.SEGMENTS_FILE)
    fmt.write_json_atomic(root / fmt.STATS_FILE, stats)
    fmt.write_json_atomic(root / fmt.INFO_FILE, info.to_json())
    return info
