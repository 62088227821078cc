"""`stats.json`: per feature and dimension min, max, mean, std, count and approximate quantiles.

A dataset of up to `IN_MEMORY_VALUES` numbers per column (2.3 hours of a 10-joint robot at 25 fps) whose numbers
are all finite and none null inside a vector gets its stats from numpy, one column at a time read from the Parquet
files in batches into one array (memory bounded by that number: 16 MiB), a dimension at a time: exact quantiles
(linear interpolation), in about half DuckDB's CPU time (its t-digest is most of its time). Any other dataset is
read by DuckDB straight from the files (streaming, bounded memory): quantiles are its `approx_quantile` (a
t-digest), whose rank error on our data is well under the 1% that DESIGN §5 allows. `validate` accepts the stats
of either way (a dataset written before the numpy way has DuckDB's).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from sensorimotor.datasets import format as fmt

STAT_KEYS = ("min", "max", "mean", "std", "count", *fmt.QUANTILE_KEYS)
#: the most numbers of one column (rows x dimensions) whose stats are computed in memory (8 bytes each: 16 MiB,
#: 2.3 hours of a 10-joint robot at 25 fps); a bigger dataset is streamed by DuckDB
IN_MEMORY_VALUES = 2 << 20


def _clean(v: Any) -> Any:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return None
    return v


def _aggregates(expr: str) -> list[str]:
    q = ", ".join(str(p) for p in fmt.QUANTILES)
    return [f"min({expr})", f"max({expr})", f"avg({expr})", f"stddev_pop({expr})", f"count({expr})",
            f"approx_quantile({expr}, [{q}])"]


def compute_stats(frame_files: list[Path], marker_files: list[Path], info: fmt.DatasetInfo, *,
                  method: str = "auto") -> dict[str, dict[str, list[Any]]]:
    """Stats of the frames' joint vectors and of the detected markers' xyz.

    Args:
        frame_files: every frames Parquet file of the dataset.
        marker_files: every markers Parquet file.
        info: the dataset's info (its robots' columns; files without a robot's columns read them as nulls).
        method: "auto" (numpy where the data is for it, else DuckDB) or "duckdb".

    Returns:
        {feature: {stat: list (one value per dimension)}}; values are None where a dimension has no data.
    """
    import pyarrow.parquet as pq

    # Only the columns some file holds (a robot whose sessions were all removed has none left).
    present = {name for p in frame_files for name in pq.read_schema(p).names}
    joint_columns = tuple(c for c in info.joint_columns if c in present)
    fast = _in_memory(frame_files, marker_files, joint_columns, info) if method == "auto" else None
    if fast is not None:
        return fast
    import duckdb

    out: dict[str, dict[str, list[Any]]] = {}
    con = duckdb.connect()
    try:
        jobs = [(joint_columns, frame_files, "TRUE"), (("xyz",), marker_files, "detected")]
        for columns, files, where in jobs:
            if not files:
                continue
            exprs: list[str] = []
            layout: list[tuple[str, int]] = []
            for col in columns:
                name = col if col in joint_columns else f"markers.{col}"
                n = info.features[name].shape[0]
                layout.append((name, n))
                for i in range(1, n + 1):
                    exprs += _aggregates(f'"{col}"[{i}]')
            # union_by_name: a file written before a robot joined the dataset has no columns of it (nulls)
            row = con.execute(f"SELECT {', '.join(exprs)} FROM read_parquet(?, union_by_name = true) WHERE {where}",
                              [[str(p) for p in files]]).fetchone()
            assert row is not None
            k = 0
            for name, n in layout:
                stats: dict[str, list[Any]] = {key: [] for key in STAT_KEYS}
                for _ in range(n):
                    mn, mx, mean, std, count, qs = row[k:k + 6]
                    k += 6
                    for key, value in zip(("min", "max", "mean", "std", "count"), (mn, mx, mean, std, count)):
                        stats[key].append(_clean(value))
                    for key, value in zip(fmt.QUANTILE_KEYS, qs or [None] * len(fmt.QUANTILES)):
                        stats[key].append(_clean(value))
                out[name] = stats
    finally:
        con.close()
    return out


def _in_memory(frame_files: list[Path], marker_files: list[Path], joint_columns: tuple[str, ...],
               info: fmt.DatasetInfo) -> dict[str, dict[str, list[Any]]] | None:
    """`compute_stats` with numpy, or None when the data is not for it (too many numbers in a column, a null inside
    a vector, a value that is not finite, a column of another type): DuckDB then."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    rows = sum(pq.ParquetFile(p).metadata.num_rows for p in frame_files)
    marker_rows = sum(pq.ParquetFile(p).metadata.num_rows for p in marker_files)
    jobs = [(col, frame_files, None, col) for col in joint_columns] + \
        ([("xyz", marker_files, "detected", "markers.xyz")] if marker_files else [])
    out: dict[str, dict[str, list[Any]]] = {}
    for col, files, where, name in jobs:
        n_dims = info.features[name].shape[0]
        if (rows if where is None else marker_rows) * n_dims > IN_MEMORY_VALUES:
            return None
        data = np.empty((rows if where is None else marker_rows, n_dims))  # filled a batch of rows at a time
        count = 0
        for p in files:
            f = pq.ParquetFile(p)
            if col not in f.schema_arrow.names:
                continue  # a file written before a robot joined the dataset: nulls
            for batch in f.iter_batches(batch_size=1 << 16, columns=[col] if where is None else [col, where]):
                arr = batch.column(0)
                if not pa.types.is_fixed_size_list(arr.type) or arr.type.list_size != n_dims \
                        or not pa.types.is_float64(arr.type.value_type):
                    return None
                values = arr.values.slice(arr.offset * n_dims, len(arr) * n_dims)  # (null rows' values included)
                if values.null_count:
                    return None
                keep = arr.is_valid()
                if where is not None:  # markers: the detected ones (a null flag is not detected)
                    keep = pc.and_(keep, pc.fill_null(batch.column(1), False))
                v = values.to_numpy(zero_copy_only=False).reshape(-1, n_dims)
                keep_np = keep.to_numpy(zero_copy_only=False)
                if not keep_np.all():
                    v = v[keep_np]
                if count + len(v) > len(data):  # (more rows than the footers said)
                    return None
                data[count:count + len(v)] = v
                count += len(v)
        data = data[:count]
        stats: dict[str, list[Any]] = {key: [None] * n_dims for key in STAT_KEYS}
        for i in range(n_dims if count else 0):  # one dimension at a time: temporaries of one column's rows
            x = np.ascontiguousarray(data[:, i])
            if not np.isfinite(x).all():
                return None
            with np.errstate(over="ignore", invalid="ignore"):
                mean = x.mean()
                values = [x.min(), x.max(), mean, np.sqrt(np.square(x - mean).mean()),
                          *np.quantile(x, fmt.QUANTILES)]
            if not np.isfinite(values).all():  # (a sum that overflows: values near the float64 limit)
                return None
            for key, v in zip(("min", "max", "mean", "std", *fmt.QUANTILE_KEYS), values):
                stats[key][i] = float(v)
        stats["count"] = [count] * n_dims
        out[name] = stats
    return out
