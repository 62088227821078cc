"""`stats.json`: per feature and dimension min, max, mean, std, count and approximate quantiles.

Computed by DuckDB straight from the Parquet files (streaming, bounded memory). Quantiles are DuckDB's
`approx_quantile` (a t-digest): its rank error on our data is well under the 1% that DESIGN §5 allows,
which `validate` checks against the data.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import duckdb

from sensorimotor.datasets import format as fmt

STAT_KEYS = ("min", "max", "mean", "std", "count", *fmt.QUANTILE_KEYS)


def _clean(v: Any) -> Any:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return None
    return v


def _aggregates(expr: str) -> list[str]:
    q = ", ".join(str(p) for p in fmt.QUANTILES)
    return [f"min({expr})", f"max({expr})", f"avg({expr})", f"stddev_pop({expr})", f"count({expr})",
            f"approx_quantile({expr}, [{q}])"]


def compute_stats(frame_files: list[Path], marker_files: list[Path],
                  info: fmt.DatasetInfo) -> dict[str, dict[str, list[Any]]]:
    """Stats of the frames' joint vectors and of the detected markers' xyz.

    Args:
        frame_files: every frames Parquet file of the dataset.
        marker_files: every markers Parquet file.
        info: the dataset's info (its robots' columns; files without a robot's columns read them as nulls).

    Returns:
        {feature: {stat: list (one value per dimension)}}; values are None where a dimension has no data.
    """
    out: dict[str, dict[str, list[Any]]] = {}
    con = duckdb.connect()
    try:
        import pyarrow.parquet as pq

        # Only the columns some file holds (a robot whose sessions were all removed has none left).
        present = {name for p in frame_files for name in pq.read_schema(p).names}
        joint_columns = tuple(c for c in info.joint_columns if c in present)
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
