"""Atomic, locked changes to a dataset folder.

A change (add sessions, remove sessions) is one transaction:

1. under an exclusive `fcntl.flock` on ``<dataset>/.lock``,
2. a journal ``.txn/txn.json`` lists every path the change will add and every path it will remove, and hard
   links of the current tables are kept in ``.txn/backup/`` — both written *before* anything in the dataset
   changes,
3. partitions are renamed into place (removed ones renamed into ``.txn/trash/``), the tables rewritten to
   temp files and renamed over the old ones, `dataset.json` last,
4. the journal is deleted.

If the process dies anywhere in 2–3, the next writer (or `open_dataset`) finds the journal and rolls back,
so the dataset is exactly as it was. All renames stay inside the dataset folder (one file system).
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from sensorimotor import __version__
from sensorimotor.datasets import format as fmt
from sensorimotor.datasets.stats import compute_stats
from sensorimotor.errors import DatasetError

TABLE_FILES = (fmt.SESSIONS_FILE, fmt.SEGMENTS_FILE, fmt.STATS_FILE, fmt.INFO_FILE)


@contextmanager
def locked(root: Path, *, blocking: bool = True) -> Iterator[bool]:
    """Hold the dataset's exclusive lock; yields False (without the lock) if not `blocking` and it is taken."""
    root = Path(root)
    with open(root / fmt.LOCK_FILE, "a+") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        try:
            rollback(root)
            yield True
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def rollback(root: Path) -> bool:
    """Undo an interrupted transaction (call with the lock held). Returns True if there was one."""
    txn = Path(root) / fmt.TXN_DIR
    if not txn.exists():
        return False
    journal = txn / "txn.json"
    if journal.is_file():
        plan = json.loads(journal.read_text())
        for rel in plan["added"]:
            p = Path(root) / rel
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
        for rel, trash in plan["removed"]:
            src = txn / trash
            if src.exists():
                dst = Path(root) / rel
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, dst)
        for name in TABLE_FILES:
            backup = txn / "backup" / name
            if backup.exists():
                os.replace(backup, Path(root) / name)
            elif name in plan.get("created_tables", []):
                (Path(root) / name).unlink(missing_ok=True)
    shutil.rmtree(txn)
    return True


def read_table(root: Path, name: str, schema: pa.Schema) -> pa.Table:
    """A dataset table, or an empty one with `schema` if the file does not exist yet."""
    path = Path(root) / name
    if not path.exists():
        return schema.empty_table()
    return pq.read_table(path, schema=schema)


def _write_parquet_atomic(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    pq.write_table(table, tmp, compression="zstd")
    os.replace(tmp, path)


@dataclass
class Change:
    """One transaction's content.

    Attributes:
        sessions: the complete new sessions table.
        segments: the complete new segments table.
        add: (staged path, path relative to the dataset) pairs to rename into place.
        remove: paths relative to the dataset to remove.
    """

    sessions: pa.Table
    segments: pa.Table
    add: list[tuple[Path, str]] = field(default_factory=list)
    remove: list[str] = field(default_factory=list)


def ensure_dataset(root: Path) -> None:
    """Create an empty dataset folder at `root` if there is none (dataset.json is written by `apply`)."""
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise DatasetError(f"dataset path {str(root)!r} exists and is not a folder")
    if root.is_dir() and (root / fmt.INFO_FILE).exists():
        fmt.read_info(root)  # refuses another format version before anything is written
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
    for _, rel in change.add:
        if (root / rel).exists():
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
    fmt.write_json_atomic(txn / "txn.json", plan)
    try:
        for rel, trash in removed:
            os.replace(root / rel, txn / trash)
        for src, rel in change.add:
            dst = root / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
        if fail_after_moves:
            raise DatasetError("simulated failure in the middle of a commit")
        info = write_tables(root, change.sessions, change.segments)
    except BaseException:
        rollback(root)
        raise
    shutil.rmtree(txn)
    return info


def write_tables(root: Path, sessions: pa.Table, segments: pa.Table) -> fmt.DatasetInfo:
    """Recompute stats and counts from the partitions on disk and (re)write every table, dataset.json last."""
    root = Path(root)
    sessions = sessions.sort_by("session").cast(fmt.SESSIONS_SCHEMA)
    segments = segments.sort_by([("session", "ascending"), ("segment", "ascending")]).cast(fmt.SEGMENTS_SCHEMA)
    ids = sessions.column("session").to_pylist()
    frame_files = [fmt.partition_dir(root, fmt.FRAMES_DIR, s) / fmt.PART_FILE for s in ids]
    marker_files = [fmt.partition_dir(root, fmt.MARKERS_DIR, s) / fmt.PART_FILE for s in ids]
    stats = compute_stats(frame_files, marker_files)
    n_markers = sum(pq.ParquetFile(p).metadata.num_rows for p in marker_files)
    fps_values = sorted(set(v for v in sessions.column("fps").to_pylist() if v is not None))
    info = fmt.DatasetInfo(
        fps=fps_values[0] if len(fps_values) == 1 else None,
        counts={"sessions": len(ids), "frames": int(pc.sum(sessions.column("frames")).as_py() or 0),
                "markers": n_markers, "segments": segments.num_rows},
        created_with=f"sensorimotor {__version__}", commit=uuid.uuid4().hex)
    _write_parquet_atomic(sessions, root / fmt.SESSIONS_FILE)
    _write_parquet_atomic(segments, root / fmt.SEGMENTS_FILE)
    fmt.write_json_atomic(root / fmt.STATS_FILE, stats)
    fmt.write_json_atomic(root / fmt.INFO_FILE, info.to_json())
    return info
