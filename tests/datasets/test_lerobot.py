"""LeRobot v3.0 export checked against the layout of docs/lerobot.md, and opened by Rerun's LeRobot loader."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from sensorimotor.datasets import export_lerobot, open_dataset
from sensorimotor.errors import OutputExistsError

STATS = {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}


@pytest.fixture(scope="module")
def exported(dataset_path: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("lr") / "lerobot"
    export_lerobot(dataset_path, out, fps=25)
    return out


def test_layout_and_info(exported: Path, dataset_path: Path) -> None:
    info = json.loads((exported / "meta/info.json").read_text())
    for key in ("codebase_version", "fps", "features", "total_episodes", "total_frames", "total_tasks",
                "chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "data_path", "video_path",
                "robot_type", "splits"):
        assert key in info, key
    assert info["codebase_version"] == "v3.0" and info["fps"] == 25 and isinstance(info["fps"], int)
    assert info["total_episodes"] == 2 and info["total_frames"] == 150 and info["splits"] == {"train": "0:2"}
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] is None
    for name in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert info["features"][name]["shape"] == [1]
    assert info["features"]["observation.state"]["names"][0] == "HeadYaw"
    assert (exported / "meta/episodes/chunk-000/file-000.parquet").is_file()
    assert (exported / "meta/tasks.parquet").is_file() and (exported / "data/chunk-000/file-000.parquet").is_file()


def test_data_episodes_tasks_stats(exported: Path, dataset_path: Path) -> None:
    info = json.loads((exported / "meta/info.json").read_text())
    data = pq.read_table(exported / "data/chunk-000/file-000.parquet")
    assert set(data.column_names) == set(info["features"])
    ep = data.column("episode_index").to_numpy()
    fi = data.column("frame_index").to_numpy()
    assert np.array_equal(data.column("index").to_numpy(), np.arange(150))
    assert np.allclose(data.column("timestamp").to_numpy(), fi / 25, atol=1e-6)
    episodes = pq.read_table(exported / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [e["episode_index"] for e in episodes] == [0, 1]  # contiguous
    for e in episodes:
        rows = np.flatnonzero(ep == e["episode_index"])
        assert e["length"] == len(rows) == 75
        assert (e["dataset_from_index"], e["dataset_to_index"]) == (rows[0], rows[-1] + 1)
        assert np.array_equal(fi[rows], np.arange(75))
        assert e["data/chunk_index"] == 0 and e["data/file_index"] == 0 and len(e["tasks"]) == 1
        for stat in STATS:
            assert f"stats/observation.state/{stat}" in e
    state = np.stack(data.column("observation.state").to_numpy(zero_copy_only=False))
    ds = open_dataset(dataset_path)
    first = ds.frames(ds.session_ids[0]).column("joint_position").to_pylist()
    assert np.allclose(state[:75], np.array(first, np.float32))
    tasks = pq.read_table(exported / "meta/tasks.parquet")
    assert set(tasks.column_names) == {"task", "task_index"}
    assert tasks.column("task").to_pylist()[0].startswith("babble rw")
    stats = json.loads((exported / "meta/stats.json").read_text())
    assert set(stats["observation.state"]) == STATS and stats["observation.state"]["count"] == [150]
    assert np.allclose(stats["observation.state"]["mean"], state.mean(0), atol=1e-5)


def test_refuses_to_overwrite(exported: Path, dataset_path: Path) -> None:
    with pytest.raises(OutputExistsError, match="--force"):
        export_lerobot(dataset_path, exported)


def test_rerun_lerobot_loader_opens_it(exported: Path, tmp_path: Path) -> None:
    rrd = tmp_path / "lr.rrd"
    script = ("import sys, rerun as rr; rec = rr.RecordingStream('lr'); rec.save(sys.argv[2]); "
              "rr.log_file_from_path(sys.argv[1], recording=rec); rec.flush()")
    subprocess.run([sys.executable, "-c", script, str(exported), str(rrd)], check=True, timeout=120)
    rerun = Path(sys.executable).parent / "rerun"
    out = subprocess.run([str(rerun), "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=120,
                         env={"CI": "true", "PATH": ""}).stdout
    rows = [line for line in out.splitlines() if "/observation.state" in line and "Scalars" in line]
    assert len(rows) == 2 and all("with 75 rows" in line for line in rows), out[-2000:]
    assert any("/action" in line for line in out.splitlines())


@pytest.fixture(scope="module")
def puma_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from sensorimotor.datasets.convert import ConvertConfig, convert
    from sensorimotor.recorder.frame_loop import record
    from sensorimotor.recorder.trajectory import TrajectoryConfig

    tmp = tmp_path_factory.mktemp("puma")
    record(TrajectoryConfig(robot="puma", cycles=1, seed=2), tmp / "puma.mcap")
    convert(ConvertConfig((tmp / "puma.mcap",), tmp / "ds"))
    return tmp / "ds"


def test_a_second_robot_is_exported_in_its_own_features(puma_dataset: Path, tmp_path: Path) -> None:
    from sensorimotor.recorder.schemas import PUMA_JOINTS

    info = export_lerobot(puma_dataset, tmp_path / "lr")
    assert info["robot_type"] == "nao+puma"
    assert info["features"]["observation.puma.state"] == {"dtype": "float32", "shape": [6],
                                                          "names": list(PUMA_JOINTS)}
    assert {"observation.puma.velocity", "observation.puma.effort", "action.puma"} <= set(info["features"])
    data = pq.read_table(tmp_path / "lr/data/chunk-000/file-000.parquet")
    ds = open_dataset(puma_dataset)
    frames = ds.frames(ds.sessions.column("session")[0].as_py(), ["frame", "puma_joint_position"]).sort_by("frame")
    expected = np.array(frames.column("puma_joint_position").to_pylist(), np.float32)
    got = np.array(data.column("observation.puma.state").to_pylist(), np.float32)
    assert got.shape == (frames.num_rows, 6) and np.array_equal(got, expected) and np.ptp(got[:, 0]) > 0.01


def test_sessions_with_different_robots_are_refused_in_one_line(puma_dataset: Path, dataset_path: Path,
                                                                 tmp_path: Path) -> None:
    from sensorimotor.datasets import merge_datasets
    from sensorimotor.errors import UsageError

    both = tmp_path / "both"
    merge_datasets(dataset_path, puma_dataset, both)
    with pytest.raises(UsageError, match=r"^the sessions have different robots \(nao \(e\.g\. .+\); nao\+puma "
                                         r"\(e\.g\. trajectory-[0-9a-f]{12}\)\): a LeRobot dataset has one feature "
                                         r"set, so export them from separate datasets$"):
        export_lerobot(both, tmp_path / "lr")
    assert not (tmp_path / "lr").exists()
