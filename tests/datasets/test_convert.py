"""Conversion of real recordings: counts, idempotency, readers, atomicity, concurrency."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import duckdb
import numpy as np
import polars as pl
import pyarrow.parquet as pq
import pytest
from logfactory import write_log
from mcap.reader import make_reader
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.datasets import ConvertConfig, convert, open_dataset, validate_dataset
from sensorimotor.datasets import format as fmt
from sensorimotor.datasets import store
from sensorimotor.datasets.dataset import fsl_to_numpy
from sensorimotor.errors import DatasetError, FormatVersionError
from sensorimotor.recorder.log import schemas as log


def _mcap_count(path: Path, topic: str) -> int:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    ids = [c.id for c in summary.channels.values() if c.topic == topic]
    return sum(summary.statistics.channel_message_counts.get(i, 0) for i in ids)


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != fmt.LOCK_FILE}


def test_frame_counts_equal_mcap_counts(dataset_path: Path, recordings: dict[str, Path]) -> None:
    ds = open_dataset(dataset_path)
    assert len(ds.session_ids) == 2
    for row in ds.sessions.to_pylist():
        src = recordings[row["arm"]]
        n = _mcap_count(src, log.TOPIC_JOINT_STATES)
        assert n == 75  # 3 s at 25 fps
        assert row["frames"] == n == ds.frames(row["session"]).num_rows
        n_markers = len(row["markers"])
        assert ds.markers(row["session"]).num_rows == n * n_markers
        assert row["session"] == f"babble-{row['source_sha256'][:12]}"
        assert row["effector"] == f"hand_{row['arm']}" and row["recovered"] is False
    assert ds.info.counts["frames"] == 150
    assert sorted((dataset_path / fmt.MODELS_DIR).iterdir())[0].suffix == ".xml"


def test_values_match_the_log(dataset_path: Path, recordings: dict[str, Path]) -> None:
    from mcap_protobuf.decoder import DecoderFactory

    ds = open_dataset(dataset_path)
    row = [r for r in ds.sessions.to_pylist() if r["arm"] == "left"][0]
    q = fsl_to_numpy(ds.frames(row["session"]).column("joint_position"), 10)
    with open(recordings["left"], "rb") as f:
        msgs = [m for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()])
                .iter_decoded_messages(topics=[log.TOPIC_JOINT_STATES])]
    expected = np.array([[j.position for j in m.joints] for m in msgs])
    assert np.array_equal(q, expected)


def test_second_convert_adds_nothing(dataset_path: Path, recordings: dict[str, Path], tmp_path: Path) -> None:
    root = tmp_path / "ds"
    shutil.copytree(dataset_path, root)
    before = _snapshot(root)
    report = convert(ConvertConfig(tuple(recordings.values()), root))
    assert [f.status for f in report.files] == ["skipped", "skipped"]
    assert _snapshot(root) == before


def test_validate_passes(dataset_path: Path) -> None:
    assert validate_dataset(dataset_path) == []


def test_duckdb_and_polars_read_the_glob(dataset_path: Path) -> None:
    glob = str(dataset_path / "frames" / "*" / "*.parquet")
    n_duck = duckdb.sql(f"SELECT count(*) FROM read_parquet('{glob}', hive_partitioning=true)").fetchall()[0][0]
    per = duckdb.sql(f"SELECT session, count(*) FROM read_parquet('{glob}', hive_partitioning=true) "
                     "GROUP BY session ORDER BY session").fetchall()
    df = pl.scan_parquet(glob, hive_partitioning=True).collect()
    assert n_duck == df.height == 150
    assert sorted(df["session"].unique().to_list()) == [s for s, _ in per]
    # the partition key is not repeated inside the files
    file = next((dataset_path / "frames").glob("*/*.parquet"))
    assert "session" not in pq.read_schema(file).names
    mglob = str(dataset_path / "markers" / "*" / "*.parquet")
    assert pl.scan_parquet(mglob, hive_partitioning=True).collect().height == \
        duckdb.sql(f"SELECT count(*) FROM read_parquet('{mglob}', hive_partitioning=true)").fetchall()[0][0]


def test_info_json(dataset_path: Path) -> None:
    res = CliRunner().invoke(app, ["dataset", "info", str(dataset_path), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["counts"]["sessions"] == 2 and data["counts"]["frames"] == 150
    assert sorted(s["frames"] for s in data["sessions"]) == [75, 75]
    assert data["format_version"] == fmt.FORMAT_VERSION
    assert data["fingerprint"] == open_dataset(dataset_path).fingerprint


def test_stats_have_quantiles(dataset_path: Path) -> None:
    stats = json.loads((dataset_path / fmt.STATS_FILE).read_text())
    s = stats["joint_position"]
    assert set(s) == {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}
    assert s["count"] == [150] * 10
    q = fsl_to_numpy(pl.scan_parquet(str(dataset_path / "frames/*/*.parquet")).collect()
                     .to_arrow().column("joint_position"), 10)
    assert np.allclose(s["mean"], q.mean(0)) and np.allclose(s["min"], q.min(0))
    for dim in range(10):  # approximate quantiles: rank error <= 1%
        for key, p in zip(fmt.QUANTILE_KEYS, fmt.QUANTILES):
            rank = np.mean(q[:, dim] <= s[key][dim])
            assert rank >= p - 0.01 - 1 / 150


def test_format_version_mismatch(dataset_path: Path, tmp_path: Path) -> None:
    root = tmp_path / "ds"
    shutil.copytree(dataset_path, root)
    info = json.loads((root / fmt.INFO_FILE).read_text())
    info["format_version"] = "sensorimotor-dataset/99"
    (root / fmt.INFO_FILE).write_text(json.dumps(info))
    with pytest.raises(FormatVersionError, match="found|sensorimotor-dataset/99") as exc:
        open_dataset(root)
    assert "sensorimotor-dataset/99" in str(exc.value) and fmt.FORMAT_VERSION in str(exc.value)


def test_failed_commit_rolls_back(dataset_path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = tmp_path / "ds"
    shutil.copytree(dataset_path, root)
    before = _snapshot(root)
    write_log(tmp_path / "new.mcap", n=30)
    real_apply = store.apply
    monkeypatch.setattr(store, "apply", lambda r, c: real_apply(r, c, fail_after_moves=True))
    with pytest.raises(DatasetError, match="simulated failure"):
        convert(ConvertConfig((tmp_path / "new.mcap",), root))
    assert _snapshot(root) == before
    assert validate_dataset(root) == []


def test_interrupted_commit_is_rolled_back_on_open(dataset_path: Path, tmp_path: Path) -> None:
    """A writer killed mid-commit leaves a journal; the next open undoes it."""
    root = tmp_path / "ds"
    shutil.copytree(dataset_path, root)
    before = _snapshot(root)
    sid = open_dataset(root).session_ids[0]
    # What a crash after moving a partition out (remove) and before rewriting the tables leaves:
    txn = root / fmt.TXN_DIR
    (txn / "trash").mkdir(parents=True)
    (txn / "backup").mkdir()
    rel = f"frames/session={sid}"
    fmt.write_json_atomic(txn / "txn.json", {"added": [], "removed": [[rel, "trash/0"]], "created_tables": []})
    (root / rel).rename(txn / "trash/0")
    open_dataset(root)
    assert not txn.exists()
    assert _snapshot(root) == before


_CONVERT = ("import sys; from pathlib import Path; from sensorimotor.datasets import ConvertConfig, convert; "
            "r = convert(ConvertConfig((Path(sys.argv[1]),), Path(sys.argv[2]))); print(len(r.added))")


def test_two_converters_at_once(tmp_path: Path) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    write_log(a, n=200, seed=1)
    write_log(b, n=200, seed=2, arm="right")
    root = tmp_path / "ds"
    procs = [subprocess.Popen([sys.executable, "-c", _CONVERT, str(f), str(root)], stdout=subprocess.PIPE,
                              text=True) for f in (a, b)]
    outs = [p.communicate(timeout=120)[0].strip() for p in procs]
    assert [p.returncode for p in procs] == [0, 0] and outs == ["1", "1"]
    ds = open_dataset(root)
    assert len(ds.session_ids) == 2 and ds.info.counts["frames"] == 400
    assert validate_dataset(root) == []


def test_parallel_jobs_same_result(tmp_path: Path) -> None:
    files = []
    for i in range(3):
        files.append(tmp_path / f"{i}.mcap")
        write_log(files[-1], n=40, seed=i)
    r1 = convert(ConvertConfig(tuple(files), tmp_path / "one", jobs=1))
    r2 = convert(ConvertConfig(tuple(files), tmp_path / "two", jobs=2))
    assert [f.session for f in r1.files] == [f.session for f in r2.files]
    assert open_dataset(tmp_path / "one").fingerprint == open_dataset(tmp_path / "two").fingerprint
    for sid in open_dataset(tmp_path / "one").session_ids:
        assert open_dataset(tmp_path / "one").frames(sid).equals(open_dataset(tmp_path / "two").frames(sid))


def test_folder_input_and_small_row_groups(tmp_path: Path) -> None:
    folder = tmp_path / "logs"
    folder.mkdir()
    write_log(folder / "x.mcap", n=100, seed=3)
    convert(ConvertConfig((folder,), tmp_path / "ds", batch_frames=16))
    ds = open_dataset(tmp_path / "ds")
    file = fmt.partition_dir(ds.root, "frames", ds.session_ids[0]) / fmt.PART_FILE
    assert pq.ParquetFile(file).metadata.num_row_groups == 7  # streamed in row groups of 16 frames
    assert ds.frames(ds.session_ids[0]).column("frame").to_pylist() == list(range(100))
