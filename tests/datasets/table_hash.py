"""Content hashes of a staged session, table by table: each table's rows as sorted reprs (row order and Parquet
chunking do not count, every value does: NaN, -0.0, nulls), hashed. Used to compare conversions of one file by
two code paths or two versions of the converter (tests/data/sessions/hashes.json)."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any


def rows_hash(rows: list[dict[str, Any]]) -> str:
    return hashlib.sha256("\n".join(sorted(repr(sorted(r.items())) for r in rows)).encode()).hexdigest()


def staged_hashes(staged: Any) -> dict[str, str]:
    """{"frames", "markers", "segments", "session"} -> hash of a `StagedSession` (`ingest_file`'s result)."""
    import pyarrow.parquet as pq

    root = Path(staged.staging)
    out = {}
    for table in ("frames", "markers"):
        files = sorted(root.glob(f"{table}/session=*/*.parquet"))
        assert len(files) == 1, files
        out[table] = rows_hash(pq.read_table(files[0]).to_pylist())
    out["segments"] = rows_hash(staged.segments)
    # the file's name and size are the same file's; the rest of the row is what the converter read
    out["session"] = rows_hash([staged.row])
    return out
