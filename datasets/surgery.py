"""Dataset surgery: remove sessions, merge two datasets. Both atomic."""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Callable
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc

from sensorimotor.datasets import format as fmt
from sensorimotor.datasets import store
from sensorimotor.datasets.dataset import open_dataset
from sensorimotor.errors import DatasetError, UsageError
from sensorimotor.paths import check_replace, replace_folder, temp_dir_beside


def remove_sessions(path: str | Path, sessions: list[str], *,
                    on_wait: Callable[[str], None] | None = None) -> list[str]:
    """Remove `sessions` (ids) from the dataset at `path`, in one locked transaction.

    `on_wait` is told who holds the dataset's lock if it has to wait for it (default: stderr).

    Returns:
        the ids removed.

    Raises:
        UsageError: an id is not in the dataset (the message lists the dataset's ids).
    """
    root = Path(path)
    open_dataset(root)
    with store.locked(root, on_wait=on_wait):
        table = store.read_table(root, fmt.SESSIONS_FILE, fmt.SESSIONS_SCHEMA)
        segments = store.read_table(root, fmt.SEGMENTS_FILE, fmt.SEGMENTS_SCHEMA)
        ids = table.column("session").to_pylist()
        unknown = [s for s in sessions if s not in ids]
        if unknown:
            raise UsageError(f"unknown session(s) {', '.join(unknown)}: the dataset has {', '.join(ids) or 'none'}")
        drop = pa.array(sorted(set(sessions)))
        keep_mask = pc.invert(pc.is_in(table.column("session"), value_set=drop))
        kept = table.filter(keep_mask)
        # The robots stay: the columns a dataset once had are part of its schema.
        change = store.Change(kept, segments.filter(pc.invert(pc.is_in(segments.column("session"), value_set=drop))),
                              store.dataset_robots(root))
        # Ids and hashes were checked when the table was read (store.read_table); apply checks every path again.
        for sid in drop.to_pylist():
            for t in fmt.PARTITION_DIRS:  # a missing partition is skipped
                change.remove.append(f"{t}/{fmt.partition_dir(root, t, sid).name}")
        still_used = set(kept.column("mjcf_sha256").to_pylist())
        for sha in sorted(set(table.column("mjcf_sha256").to_pylist()) - still_used - {None}):
            change.remove.append(f"{fmt.MODELS_DIR}/{fmt.model_file(root, sha).name}")
        store.apply(root, change)
    return drop.to_pylist()


def _link_or_copy(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)  # Parquet files are never modified in place, so sharing the inode is safe
    except OSError:
        shutil.copy2(src, dst)


def merge_datasets(a: str | Path, b: str | Path, out: str | Path, *, force: bool = False) -> fmt.DatasetInfo:
    """Write the union of datasets `a` and `b` to a new dataset `out`.

    Sessions present in both (same source sha256) are taken once. Built in a temp folder beside `out`
    and renamed into place, so `out` is either absent/unchanged or complete.

    Raises:
        DatasetError: a robot of `a` and one of `b` share a name but not their joints; an input of an earlier
            format (upgrade it first).
        OutputExistsError: `out` exists and not `force`.
        UsageError: `force` and `out` is not a dataset, is an input, a parent of one or the working folder.
    """
    da, db = open_dataset(a), open_dataset(b)
    for ds in (da, db):
        fmt.check_writable(ds.root, ds.info)  # an earlier format's files are not this format's: upgrade it first
    # The robots of both (one name, one robot): a robot only one of them has adds its columns.
    robots = fmt.union_robots(da.info.robots, db.info.robots, f"merging {str(b)!r} into {str(a)!r}")
    out = check_replace(out, force=force, kind="dataset", is_kind=fmt.is_dataset_folder, inputs=[a, b],
                        folder=True)
    real = out.resolve()  # "-o ." or "-o x/..": the folder's own name and parent
    tmp = temp_dir_beside(real)  # created exclusively: nothing planted at a guessed name is written into
    try:
        seen = set(da.sessions.column("source_sha256").to_pylist())
        mask_b = pc.invert(pc.is_in(db.sessions.column("source_sha256"), value_set=pa.array(sorted(seen), pa.string())))
        sess_b = db.sessions.filter(mask_b)
        ids_b = set(sess_b.column("session").to_pylist())
        clash = ids_b & set(da.session_ids)
        if clash:
            raise DatasetError(f"session id(s) {', '.join(sorted(clash))} are in both datasets with different content")
        segs_b = db.segments.filter(pc.is_in(db.segments.column("session"), value_set=pa.array(sorted(ids_b),
                                                                                             pa.string())))
        for ds, ids in ((da, da.session_ids), (db, sorted(ids_b))):
            for sid in ids:
                for t in fmt.PARTITION_DIRS:
                    src = ds.part_file(t, sid)
                    if t not in fmt.OPTIONAL_DIRS or (src.is_file() and not src.is_symlink()):
                        _link_or_copy(src, fmt.partition_dir(tmp, t, sid) / fmt.PART_FILE)
                # Only the models the sessions name, and only regular files inside the input dataset.
                model = ds.model_file(sid)
                if model is not None and model.is_file() and not model.is_symlink() \
                        and not (tmp / fmt.MODELS_DIR / model.name).exists():
                    _link_or_copy(model, tmp / fmt.MODELS_DIR / model.name)
        info = store.write_tables(tmp, pa.concat_tables([da.sessions, sess_b]),
                                  pa.concat_tables([da.segments, segs_b]), robots)
        replace_folder(tmp, real)  # atomic: the old folder or the new one, never neither
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return info
