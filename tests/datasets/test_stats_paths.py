"""`stats.json` computed in memory with numpy (datasets up to `stats.IN_MEMORY_VALUES` numbers per column) against
DuckDB's pass over the files (every other dataset), on the same converted sessions: the same counts, minima and
maxima, means and standard deviations to rounding, quantiles within the 1% rank error DESIGN §5 allows (checked
against the data itself); data numpy should not take (a value that is not finite) goes to DuckDB; `validate`
accepts the stats of either way."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from sensorimotor.datasets import ConvertConfig, convert
from sensorimotor.datasets import format as fmt
from sensorimotor.datasets import stats as st
from sensorimotor.datasets.validate import validate_dataset

DATA = Path(__file__).parent.parent / "data" / "sessions"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("stats") / "ds"
    convert(ConvertConfig((DATA / "babble.mcap", DATA / "trajectory.mcap", DATA / "demo.mcap"), root))
    return root


def files(root: Path) -> tuple[list[Path], list[Path], fmt.DatasetInfo]:
    return (sorted(root.glob("frames/session=*/*.parquet")), sorted(root.glob("markers/session=*/*.parquet")),
            fmt.read_info(root))


def column(paths: list[Path], col: str, where: str | None = None) -> np.ndarray:
    """(rows, dims) of a vector column over the files (null rows out; markers: the detected ones), row by row."""
    out = []
    for p in paths:
        t = pq.read_table(p)
        if col not in t.column_names:
            continue
        flags = t.column(where).to_pylist() if where else [True] * t.num_rows
        out += [v for v, ok in zip(t.column(col).to_pylist(), flags) if v is not None and ok]
    return np.array(out, float)


def test_numpy_and_duckdb_give_the_same_stats(dataset: Path) -> None:
    frames, markers, info = files(dataset)
    mine = st.compute_stats(frames, markers, info)
    duck = st.compute_stats(frames, markers, info, method="duckdb")
    assert set(mine) == set(duck) and "markers.xyz" in mine and "joint_position" in mine
    for feature, s in mine.items():
        d = duck[feature]
        assert s["count"] == d["count"] and s["min"] == d["min"] and s["max"] == d["max"], feature
        assert np.allclose(s["mean"], d["mean"], rtol=1e-9, atol=1e-12)
        assert np.allclose(s["std"], d["std"], rtol=1e-6, atol=1e-12)
        data = column(frames, feature) if feature != "markers.xyz" else column(markers, "xyz", "detected")
        assert len(data) == s["count"][0] > 0
        for key, p in zip(fmt.QUANTILE_KEYS, fmt.QUANTILES):  # rank error <= 1%, both ways
            for got in (s, d):
                rank = (data <= np.array(got[key])).mean(axis=0)
                assert (rank >= p - 0.01 - 1 / len(data)).all(), (feature, key)
        assert np.allclose(s["q50"], np.median(data, axis=0))  # numpy's: exact


def test_over_the_bound_or_not_finite_goes_to_duckdb(dataset: Path, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    frames, markers, info = files(dataset)
    t = pq.read_table(frames[0])
    values = t.column("joint_position").combine_chunks()
    flat = values.values.to_numpy().copy()
    flat[3] = np.nan
    bad = pa.FixedSizeListArray.from_arrays(pa.array(flat), values.type.list_size)
    path = tmp_path / "nan.parquet"
    pq.write_table(t.set_column(t.column_names.index("joint_position"), "joint_position", bad), path)
    assert st._in_memory([path, *frames[1:]], markers, tuple(info.joint_columns), info) is None
    flat[3] = 1.7e308  # finite, but the sums overflow: DuckDB's aggregates then
    flat[4] = 1.7e308
    bad = pa.FixedSizeListArray.from_arrays(pa.array(flat), values.type.list_size)
    pq.write_table(t.set_column(t.column_names.index("joint_position"), "joint_position", bad), path)
    assert st._in_memory([path, *frames[1:]], markers, tuple(info.joint_columns), info) is None
    assert st._in_memory(frames, markers, tuple(info.joint_columns), info) is not None
    monkeypatch.setattr(st, "IN_MEMORY_VALUES", 10)
    assert st._in_memory(frames, markers, tuple(info.joint_columns), info) is None


def test_validate_accepts_stats_of_either_way_and_not_others(dataset: Path, tmp_path: Path) -> None:
    root = tmp_path / "ds"
    shutil.copytree(dataset, root)
    frames, markers, info = files(root)
    assert validate_dataset(root) == []
    (root / fmt.STATS_FILE).write_text(json.dumps(st.compute_stats(frames, markers, info, method="duckdb")))
    assert validate_dataset(root) == []
    stats = json.loads((root / fmt.STATS_FILE).read_text())
    s = stats["joint_position"]
    s["q50"][0] = s["max"][0]  # a median at the maximum: neither way's
    (root / fmt.STATS_FILE).write_text(json.dumps(stats))
    assert any("q50 of joint_position[0]" in p for p in validate_dataset(root))
