"""Dataset surgery: remove sessions, merge two datasets. Both atomic."""

from __future__ import annotations

import os
import shutil
import uuid
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc

from sensorimotor.datasets import format as fmt
from sensorimotor.datasets import store
from sensorimotor.datasets.dataset import open_dataset
from sensorimotor.errors import DatasetError, OutputExistsError, UsageError


def remove_sessions(path: str | Path, sessions: list[str]) -> list[str]:
    """Remove `sessions` (ids) from the dataset at `path`, in one locked transaction.

    Returns:
        the ids removed.

    Raises:
        UsageError: an id is not in the dataset (the message lists the dataset's ids).
    """
    root = Path(path)
    open_dataset(root)
    with store.locked(root):
        table = store.read_table(root, fmt.SESSIONS_FILE, fmt.SESSIONS_SCHEMA)
        segments = store.read_table(root, fmt.SEGMENTS_FILE, fmt.SEGMENTS_SCHEMA)
        ids = table.column("session").to_pylist()
        unknown = [s for s in sessions if s not in ids]
        if unknown:
            raise UsageError(f"unknown session(s) {', '.join(unknown)}: the dataset has {', '.join(ids) or 'none'}")
        drop = pa.array(sorted(set(sessions)))
        keep_mask = pc.invert(pc.is_in(table.column("session"), value_set=drop))
        kept = table.filter(keep_mask)
        change = store.Change(kept, segments.filter(pc.invert(pc.is_in(segments.column("session"), value_set=drop))))
        for sid in drop.to_pylist():
            for t in (fmt.FRAMES_DIR, fmt.MARKERS_DIR):
                change.remove.append(f"{t}/{fmt.PARTITION_TEMPLATE.format(session=sid)}")
        still_used = set(kept.column("mjcf_sha256").to_pylist())
        for sha in set(table.column("mjcf_sha256").to_pylist()) - still_used - {None}:
            change.remove.append(f"{fmt.MODELS_DIR}/{sha}.xml")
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
        DatasetError: the declared features of `a` and `b` differ (the differing names are listed).
        OutputExistsError: `out` exists and not `force`.
    """
    da, db = open_dataset(a), open_dataset(b)
    fa = {k: v.to_json() for k, v in da.features.items()}
    fb = {k: v.to_json() for k, v in db.features.items()}
    if fa != fb:
        diff = sorted(k for k in set(fa) | set(fb) if fa.get(k) != fb.get(k))
        raise DatasetError(f"cannot merge {str(a)!r} and {str(b)!r}: their features differ ({', '.join(diff)})")
    out = Path(out)
    if out.exists() and not force:
        raise OutputExistsError(f"output dataset {str(out)!r} exists: pass --force to overwrite it")
    tmp = out.parent / f".{out.name}.tmp-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    try:
        seen = set(da.sessions.column("source_sha256").to_pylist())
        mask_b = pc.invert(pc.is_in(db.sessions.column("source_sha256"), value_set=pa.array(sorted(seen))))
        sess_b = db.sessions.filter(mask_b)
        ids_b = set(sess_b.column("session").to_pylist())
        clash = ids_b & set(da.session_ids)
        if clash:
            raise DatasetError(f"session id(s) {', '.join(sorted(clash))} are in both datasets with different content")
        segs_b = db.segments.filter(pc.is_in(db.segments.column("session"), value_set=pa.array(sorted(ids_b),
                                                                                             pa.string())))
        for ds, ids in ((da, da.session_ids), (db, sorted(ids_b))):
            for sid in ids:
                for t in (fmt.FRAMES_DIR, fmt.MARKERS_DIR):
                    src = fmt.partition_dir(ds.root, t, sid) / fmt.PART_FILE
                    _link_or_copy(src, fmt.partition_dir(tmp, t, sid) / fmt.PART_FILE)
            models = ds.root / fmt.MODELS_DIR
            if models.is_dir():
                for m in models.glob("*.xml"):
                    if not (tmp / fmt.MODELS_DIR / m.name).exists():
                        _link_or_copy(m, tmp / fmt.MODELS_DIR / m.name)
        info = store.write_tables(tmp, pa.concat_tables([da.sessions, sess_b]),
                                  pa.concat_tables([da.segments, segs_b]))
        if out.exists():
            trash = out.parent / f".{out.name}.old-{uuid.uuid4().hex[:8]}"
            os.replace(out, trash)
            os.replace(tmp, out)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.replace(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return info
