"""Export to LeRobot dataset v3.0 (docs/lerobot.md), one episode per session.

Columns: `observation.state` = the Nao's measured joint positions (10, rad), `observation.velocity` (rad/s),
`observation.effort` (N.m), `action` = the joint command in force (rad; the measured position where a
session has no command, i.e. kinesthetic teaching); the same four for every other robot in the sessions, named
`observation.<robot>.state`, `.velocity`, `.effort` and `action.<robot>` (a PUMA trajectory: `observation.puma.state`
(6, rad) …); plus LeRobot's DEFAULT_FEATURES `timestamp`
(= frame_index / fps, synthesised as LeRobot does), `frame_index`, `episode_index`, `index`, `task_index`.
Our own richer tables stay in the dataset; the real log times are in `frames.t`.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from sensorimotor.datasets import format as fmt
from sensorimotor.datasets.dataset import fsl_to_numpy, open_dataset
from sensorimotor.errors import UsageError
from sensorimotor.loads import parse_json
from sensorimotor.paths import check_replace, temp_dir_beside
from sensorimotor.recorder.schemas import ROBOT_JOINTS

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_FILE_SIZE_MB = 100
VIDEO_FILE_SIZE_MB = 200
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}

VECTOR_FEATURES = {"observation.state": "joint_position", "observation.velocity": "joint_velocity",
                   "observation.effort": "joint_effort", "action": "joint_command"}
SCALAR_FEATURES = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64",
                   "task_index": "int64"}


def _vectors(robots: tuple[str, ...]) -> dict[str, tuple[str, tuple[str, ...]]]:
    """LeRobot feature -> (frames column, joint names) of the vector features, the Nao's first."""
    out = {}
    for robot in robots:
        for feature, column in VECTOR_FEATURES.items():
            if robot != "nao":
                head, _, tail = feature.partition(".")
                feature = f"{head}.{robot}" + (f".{tail}" if tail else "")
            out[feature] = (fmt.robot_prefix(robot) + column, tuple(ROBOT_JOINTS[robot]))
    return out


def _features(vectors: dict[str, tuple[str, tuple[str, ...]]]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {k: {"dtype": "float32", "shape": [len(names)], "names": list(names)}
                                      for k, (_, names) in vectors.items()}
    out.update({k: {"dtype": v, "shape": [1], "names": None} for k, v in SCALAR_FEATURES.items()})
    return out


def _data_schema(vectors: dict[str, tuple[str, tuple[str, ...]]]) -> pa.Schema:
    fields = [pa.field(k, pa.list_(pa.float32(), len(names))) for k, (_, names) in vectors.items()]
    fields += [pa.field(k, pa.float32() if v == "float32" else pa.int64()) for k, v in SCALAR_FEATURES.items()]
    return pa.schema(fields)


def _robots(rows: list[dict[str, Any]]) -> tuple[str, ...]:
    """The robots of the sessions (the Nao first), the same in every one: LeRobot has one feature set."""
    found: dict[tuple[str, ...], str] = {}
    for r in rows:
        robots = tuple(sorted(set((r.get("robot") or "nao").split("+")) | {"nao"}, key=lambda x: (x != "nao", x)))
        unknown = [x for x in robots if x not in ROBOT_JOINTS]
        if unknown:
            raise UsageError(f"session {r['session']} has an unknown robot {unknown[0]!r}: known robots are "
                             + ", ".join(ROBOT_JOINTS))
        found.setdefault(robots, r["session"])
    if len(found) > 1:
        kinds = "; ".join(f"{'+'.join(k)} (e.g. {v})" for k, v in found.items())
        raise UsageError(f"the sessions have different robots ({kinds}): a LeRobot dataset has one feature set, "
                         "so export them from separate datasets")
    return next(iter(found), ("nao",))


def _stats(x: np.ndarray) -> dict[str, np.ndarray]:
    """LeRobot stats of (n, d) values: per dimension min, max, mean, std, count, quantiles."""
    x = x.astype(np.float64).reshape(len(x), -1)
    out = {"min": x.min(0), "max": x.max(0), "mean": x.mean(0), "std": x.std(0), "count": np.array([len(x)])}
    qs = np.quantile(x, list(QUANTILES.values()), axis=0)
    out.update({k: qs[i] for i, k in enumerate(QUANTILES)})
    return out


def _aggregate(per_episode: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Combine episode stats like LeRobot's `aggregate_stats` (quantiles: count-weighted means)."""
    counts = np.array([s["count"][0] for s in per_episode], np.float64)
    w = counts / counts.sum()
    means = np.stack([s["mean"] for s in per_episode])
    mean = (w[:, None] * means).sum(0)
    var = (w[:, None] * (np.stack([s["std"] for s in per_episode]) ** 2 + (means - mean) ** 2)).sum(0)
    out = {"min": np.min([s["min"] for s in per_episode], 0), "max": np.max([s["max"] for s in per_episode], 0),
           "mean": mean, "std": np.sqrt(var), "count": np.array([int(counts.sum())])}
    for k in QUANTILES:
        out[k] = (w[:, None] * np.stack([s[k] for s in per_episode])).sum(0)
    return out


def _jsonable(stats: dict[str, np.ndarray]) -> dict[str, list]:
    return {k: v.tolist() for k, v in stats.items()}


def _task(row: dict[str, Any]) -> str:
    parts = [row["kind"], row["behaviour"] or "", f"{row['arm']} arm" if row["arm"] else ""]
    return " ".join(p for p in parts if p)


def _pandas_index_metadata(index: str, column: str) -> bytes:
    # tasks.parquet is a pandas DataFrame indexed by the task string; this metadata makes
    # pandas.read_parquet restore that index without pandas being needed here.
    return json.dumps({
        "index_columns": [index], "column_indexes": [],
        "columns": [{"name": column, "field_name": column, "pandas_type": "int64", "numpy_type": "int64",
                     "metadata": None},
                    {"name": index, "field_name": index, "pandas_type": "unicode", "numpy_type": "object",
                     "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.3",
    }).encode()


def export_lerobot(dataset: str | Path, out: str | Path, *, fps: int = 25, force: bool = False) -> dict[str, Any]:
    """Write the dataset as a LeRobot v3.0 folder at `out`; returns the info.json content.

    Raises:
        UsageError: a session's fps differs from `fps` (no implicit resampling), or has no joint data.
        OutputExistsError: `out` exists and not `force`.
        UsageError: `force` and `out` is not a LeRobot folder, is the input, a parent of it or the working folder.
    """
    ds = open_dataset(dataset)
    out = check_replace(out, force=force, kind="LeRobot folder", is_kind=is_lerobot_folder, inputs=[dataset],
                        folder=True)
    if fps <= 0:
        raise UsageError(f"invalid --fps {fps}: it must be a positive integer")
    rows = ds.sessions.to_pylist()
    for r in rows:
        if r["fps"] is not None and abs(r["fps"] - fps) > 1e-9:
            raise UsageError(f"session {r['session']} was recorded at {r['fps']:g} fps, not --fps {fps}: "
                             "export sessions of one rate (LeRobot has one dataset-wide fps)")
    real = out.resolve()  # "-o ." or "-o x/..": the folder's own name and parent
    tmp = temp_dir_beside(real)  # created exclusively: nothing planted at a guessed name is written into
    try:
        info = _write(ds, rows, tmp, fps)
        if real.exists():
            trash = real.parent / f".{real.name}.old-{uuid.uuid4().hex[:8]}"
            os.replace(real, trash)
            os.replace(tmp, real)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.replace(tmp, real)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return info


def is_lerobot_folder(path: Path) -> bool:
    """True for a folder with a LeRobot ``meta/info.json`` (one with a codebase_version): what --force replaces."""
    info = Path(path) / INFO_PATH
    if not info.is_file() or info.stat().st_size > 16 << 20:
        return False
    try:
        data = parse_json(info.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and isinstance(data.get("codebase_version"), str)


def _write(ds: Any, rows: list[dict[str, Any]], root: Path, fps: int) -> dict[str, Any]:
    tasks: dict[str, int] = {}
    robots = _robots(rows)
    vectors = _vectors(robots)
    schema = _data_schema(vectors)
    width = sum(len(names) for _, names in vectors.values())
    budget_rows = max(1, DATA_FILE_SIZE_MB * 1024 * 1024 // (4 * width + 8 * 4 + 4))
    file_index, rows_in_file, writer = 0, 0, None
    episodes: list[dict[str, Any]] = []
    ep_stats: list[dict[str, dict[str, np.ndarray]]] = []
    index = 0
    try:
        for ep, row in enumerate(rows):
            f = ds.frames(row["session"], ["frame", *(c for c, _ in vectors.values())]).sort_by("frame")
            n = f.num_rows
            vec = {k: fsl_to_numpy(f.column(c), len(names)) for k, (c, names) in vectors.items()}
            for state in (k for k in vec if k.endswith(".state")):
                if np.isnan(vec[state]).any():
                    raise UsageError(f"session {row['session']} has frames without joint states ({state}): it "
                                     "cannot be exported")
                act = vec["action" + state[len("observation"):-len(".state")]]
                missing = np.isnan(act).any(axis=1)
                act[missing] = vec[state][missing]  # no command (servos off): the measured position
            task = _task(row)
            task_index = tasks.setdefault(task, len(tasks))
            frame_index = np.arange(n, dtype=np.int64)
            cols: dict[str, np.ndarray] = {k: v.astype(np.float32) for k, v in vec.items()}
            cols.update({"timestamp": (frame_index / fps).astype(np.float32), "frame_index": frame_index,
                         "episode_index": np.full(n, ep, np.int64), "index": index + frame_index,
                         "task_index": np.full(n, task_index, np.int64)})
            arrays = [pa.FixedSizeListArray.from_arrays(pa.array(cols[k].reshape(-1)), len(names))
                      for k, (_, names) in vectors.items()]
            arrays += [pa.array(cols[k]) for k in SCALAR_FEATURES]
            if writer is not None and rows_in_file + n > budget_rows and rows_in_file:
                writer.close()
                writer, file_index, rows_in_file = None, file_index + 1, 0
            if writer is None:
                path = root / DATA_PATH.format(chunk_index=file_index // CHUNKS_SIZE, file_index=file_index % CHUNKS_SIZE)
                path.parent.mkdir(parents=True, exist_ok=True)
                writer = pq.ParquetWriter(path, schema, compression="zstd")
            writer.write_table(pa.Table.from_arrays(arrays, schema=schema))
            rows_in_file += n
            stats = {k: _stats(cols[k]) for k in [*vectors, *SCALAR_FEATURES]}
            ep_stats.append(stats)
            episode = {"episode_index": ep, "tasks": [task], "length": n, "dataset_from_index": index,
                       "dataset_to_index": index + n, "data/chunk_index": file_index // CHUNKS_SIZE,
                       "data/file_index": file_index % CHUNKS_SIZE, "meta/episodes/chunk_index": 0,
                       "meta/episodes/file_index": 0}
            for feat, st in stats.items():
                for key, value in st.items():
                    episode[f"stats/{feat}/{key}"] = value.tolist()
            episodes.append(episode)
            index += n
    finally:
        if writer is not None:
            writer.close()
    meta = root / "meta"
    (meta / "episodes" / "chunk-000").mkdir(parents=True, exist_ok=True)
    if episodes:
        pq.write_table(pa.Table.from_pylist(episodes), root / EPISODES_PATH.format(chunk_index=0, file_index=0))
    task_table = pa.table({"task_index": pa.array(list(tasks.values()), pa.int64()),
                           "task": pa.array(list(tasks.keys()), pa.string())})
    task_table = task_table.replace_schema_metadata({b"pandas": _pandas_index_metadata("task", "task_index")})
    pq.write_table(task_table, root / TASKS_PATH)
    global_stats = {feat: _jsonable(_aggregate([s[feat] for s in ep_stats])) for feat in ep_stats[0]} if ep_stats else {}
    fmt.write_json_atomic(root / STATS_PATH, global_stats)
    info = {"codebase_version": CODEBASE_VERSION, "robot_type": "+".join(robots), "total_episodes": len(episodes),
            "total_frames": index, "total_tasks": len(tasks), "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": DATA_FILE_SIZE_MB, "video_files_size_in_mb": VIDEO_FILE_SIZE_MB, "fps": int(fps),
            "splits": {"train": f"0:{len(episodes)}"}, "data_path": DATA_PATH, "video_path": None,
            "features": _features(vectors)}
    fmt.write_json_atomic(root / INFO_PATH, info)
    return info
