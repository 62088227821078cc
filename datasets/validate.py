"""`validate_dataset`: check a dataset against its format; returns every problem found, one line each.

Checks: no pending or unreadable change journal (reported alone: its symptoms are not problems of the
dataset); format version and well-typed dataset.json, declaring the format's features; table schemas
(a file that cannot be read is one problem, never a traceback); session ids and model hashes that can be
names of ours; partitions and tables that are real files inside the dataset (no link leading elsewhere);
frames/markers partitions listed in sessions and vice versa; row counts; positive fps, non-negative
durations; strictly increasing `t` and `frame` per session; no NaN/Inf in the joint vectors (nor in a
detected marker's xyz, nor in xyz_true); segments inside their session; counts in dataset.json;
stats.json consistent with the data (count/min/max exact, mean/std to rounding, quantiles within 1%
of the value range of a fresh computation: numpy's exact ones, or DuckDB's t-digest for stats written that way).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from sensorimotor.datasets import format as fmt
from sensorimotor.datasets.journal import pending
from sensorimotor.datasets.stats import compute_stats
from sensorimotor.errors import DatasetError, SensorimotorError
from sensorimotor.loads import parse_json, read_text
from sensorimotor.paths import inside, is_sha256



def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _escapes(root: Path, rel: str) -> str | None:
    """A problem when `rel` is a link, or leads outside the dataset."""
    path = root / rel
    if path.is_symlink():
        try:
            inside(root, rel, "path")
        except SensorimotorError:
            return f"{path}: a symbolic link leading outside the dataset"
        return f"{path}: a symbolic link (a dataset's files are its own)"
    try:
        inside(root, rel, "path")
    except SensorimotorError:
        return f"{path}: leads outside the dataset (through a symbolic link on the way)"
    return None


def _schema_problem(path: Path, expected: pa.Schema) -> str | None:
    try:
        found = pq.read_schema(path).remove_metadata()
    except (pa.ArrowException, OSError) as exc:
        return f"{path}: cannot be read as Parquet ({_one_line(exc)})"
    if not found.equals(expected.remove_metadata()):
        return f"{path}: schema differs from the format's ({found} != {expected})".replace("\n", "; ")
    return None


def _partitions(root: Path, table: str) -> set[str]:
    folder = root / table
    if not folder.is_dir():
        return set()
    return {p.name.split("=", 1)[1] for p in folder.iterdir()
            if (p.is_dir() or p.is_symlink()) and p.name.startswith("session=")}


def _check_file(path: Path, table: str, expected_rows: int | None, frames_schema: pa.Schema,
                finite: tuple[str, ...]) -> list[str]:
    schema = frames_schema if table == fmt.FRAMES_DIR else fmt.MARKERS_SCHEMA
    if (p := _schema_problem(path, schema)) is not None:
        return [p]
    try:
        return _check_rows(path, table, expected_rows, finite)
    except (pa.ArrowException, OSError) as exc:  # damaged past the footer: one problem, never a traceback
        return [f"{path}: cannot be read ({_one_line(exc)})"]


def _check_rows(path: Path, table: str, expected_rows: int | None, finite: tuple[str, ...]) -> list[str]:
    problems: list[str] = []
    f = pq.ParquetFile(path)
    if expected_rows is not None and table == fmt.FRAMES_DIR and f.metadata.num_rows != expected_rows:
        problems.append(f"{path}: {f.metadata.num_rows} rows, sessions.parquet says {expected_rows} frames")
    last_t = last_frame = None
    for batch in f.iter_batches(batch_size=65536):
        t = batch.column("t").to_numpy()
        fr = batch.column("frame").to_numpy()
        seq_t, seq_f = t, fr
        if last_t is not None:
            seq_t, seq_f = np.concatenate([[last_t], seq_t]), np.concatenate([[last_frame], seq_f])
        # Frames: strictly increasing. Markers (several rows per frame): non-decreasing.
        strict = table == fmt.FRAMES_DIR
        dt, df = np.diff(seq_t), np.diff(seq_f)
        if len(dt) and ((np.any(dt <= 0) or np.any(df <= 0)) if strict else (np.any(dt < 0) or np.any(df < 0))):
            problems.append(f"{path}: timestamps or frame indices are not increasing")
            break
        if len(seq_t):
            last_t, last_frame = seq_t[-1], seq_f[-1]
        if table == fmt.FRAMES_DIR:
            for col in finite:
                arr = batch.column(col)
                values = pc.list_flatten(arr)
                if len(values) and not pc.all(pc.is_finite(values)).as_py():
                    problems.append(f"{path}: NaN or Inf in {col}")
        else:
            det = batch.column("detected")
            xyz = pc.list_flatten(batch.column("xyz").filter(det))
            if len(xyz) and not pc.all(pc.is_finite(xyz)).as_py():
                problems.append(f"{path}: NaN or Inf in xyz of a detected marker")
            xt = pc.list_flatten(batch.column("xyz_true"))
            if len(xt) and not pc.all(pc.is_finite(xt)).as_py():
                problems.append(f"{path}: NaN or Inf in xyz_true")
    return problems


def _close(a: object, b: object, rel: float) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(float(a), float(b), rel_tol=rel, abs_tol=1e-9)  # type: ignore[arg-type]


def _check_stats(root: Path, frame_files: list[Path], marker_files: list[Path], info: fmt.DatasetInfo) -> list[str]:
    path = root / fmt.STATS_FILE
    try:
        stored = parse_json(read_text(path, DatasetError))
    except (DatasetError, ValueError) as exc:
        return [f"{path}: cannot be read ({exc})"]
    fresh = compute_stats(frame_files, marker_files, info)
    problems = _stats_problems(path, stored, fresh)
    if problems:  # written by DuckDB's t-digest (before the numpy way)? Its quantiles are another approximation
        other = _stats_problems(path, stored, compute_stats(frame_files, marker_files, info, method="duckdb"))
        problems = other if len(other) < len(problems) else problems
    return problems


def _stats_problems(path: Path, stored: Any, fresh: dict[str, dict[str, list[Any]]]) -> list[str]:
    """What of `stored` (stats.json) does not match `fresh` (computed from the data)."""
    problems = []
    for feature, stats in fresh.items():
        if feature not in stored:
            problems.append(f"{path}: no stats for {feature}")
            continue
        s = stored[feature]
        for i in range(len(stats["count"])):
            name = f"{feature}[{i}]"
            if s["count"][i] != stats["count"][i] or s["min"][i] != stats["min"][i] or s["max"][i] != stats["max"][i]:
                problems.append(f"{path}: count/min/max of {name} do not match the data")
                continue
            if not (_close(s["mean"][i], stats["mean"][i], 1e-6) and _close(s["std"][i], stats["std"][i], 1e-6)):
                problems.append(f"{path}: mean/std of {name} do not match the data")
            span = (stats["max"][i] - stats["min"][i]) if stats["max"][i] is not None else 0.0
            for q in fmt.QUANTILE_KEYS:
                a, b = s[q][i], stats[q][i]
                if (a is None) != (b is None) or (a is not None and abs(a - b) > 0.01 * span + 1e-12):
                    problems.append(f"{path}: {q} of {name} does not match the data")
    return problems


def _check_features(root: Path, info: fmt.DatasetInfo) -> list[str]:
    declared = {k: v.to_json() for k, v in fmt.declared_features(info.robots).items()}
    found = {k: v.to_json() for k, v in info.features.items()}
    missing = sorted(set(declared) - set(found))
    differ = sorted(k for k in set(declared) & set(found) if declared[k] != found[k])
    problems = []
    if missing:
        problems.append(f"{root / fmt.INFO_FILE}: features {', '.join(missing)} of the format are not declared")
    if differ:
        problems.append(f"{root / fmt.INFO_FILE}: features {', '.join(differ)} differ from the format's")
    return problems


def _check_session_rows(root: Path, sessions: pa.Table) -> list[str]:
    problems = []
    for i, row in enumerate(sessions.to_pylist()):
        sid = row["session"]
        if not fmt.is_session_id(sid):
            problems.append(f"{root / fmt.SESSIONS_FILE} row {i}: session id {sid!r} is not <kind>-<12 hex digits>")
            continue
        if row["mjcf_sha256"] is not None and not is_sha256(row["mjcf_sha256"]):
            problems.append(f"session {sid}: mjcf_sha256 {row['mjcf_sha256']!r} is not 64 hex digits")
        fps, duration = row["fps"], row["duration"]
        if fps is not None and not (math.isfinite(fps) and fps > 0):
            problems.append(f"session {sid}: fps {fps!r} is not a positive frame rate")
        if duration is not None and not (math.isfinite(duration) and duration >= 0):
            problems.append(f"session {sid}: duration {duration!r} is not a non-negative number of seconds")
        if row["frames"] < 0:
            problems.append(f"session {sid}: frames {row['frames']} is negative")
    return problems


def _check_attention(root: Path, info: fmt.DatasetInfo, ids: list[str]) -> list[str]:
    """The attention partitions: listed sessions, the format's schema, a depth dataset.json describes, nodes
    inside that sphere."""
    if (p := _escapes(root, fmt.ATTENTION_DIR)) is not None:
        return [p]
    problems = []
    for sid in sorted(_partitions(root, fmt.ATTENTION_DIR)):
        rel = f"{fmt.ATTENTION_DIR}/{fmt.PARTITION_TEMPLATE.format(session=sid)}"
        if sid not in ids:
            problems.append(f"{rel}: partition not listed in {fmt.SESSIONS_FILE}")
            continue
        if (p := _escapes(root, rel)) is not None or (p := _escapes(root, f"{rel}/{fmt.PART_FILE}")) is not None:
            problems.append(p)
            continue
        file = root / rel / fmt.PART_FILE
        if (p := _schema_problem(file, fmt.ATTENTION_SCHEMA)) is not None:
            problems.append(p)
            continue
        t = pq.read_table(file, columns=["depth", "nodes"])
        for depth in sorted(set(t.column("depth").to_pylist())):
            sphere = info.egospheres.get(str(depth))
            if sphere is None:
                problems.append(f"{file}: ego-sphere depth {depth} is not described in {fmt.INFO_FILE} egospheres")
                continue
            nodes = pc.list_flatten(t.filter(pc.equal(t.column("depth"), depth)).column("nodes"))
            if len(nodes) and (pc.min(nodes).as_py() < 0 or pc.max(nodes).as_py() >= sphere["nodes"]):
                problems.append(f"{file}: nodes outside 0..{sphere['nodes'] - 1} of the depth-{depth} sphere")
    return problems


def validate_dataset(path: str | Path) -> list[str]:
    """Every problem of the dataset at `path`, one line each (an empty list when it is valid)."""
    root = Path(path)
    if (journal := pending(root)) is not None:
        return [journal]
    try:
        info = fmt.read_info(root)
    except SensorimotorError as exc:
        return [str(exc)]
    problems: list[str] = _check_features(root, info)
    sessions_schema = fmt.SESSIONS_SCHEMA
    if info.version < 3:  # formats 1 and 2 have no `robots` column
        sessions_schema = sessions_schema.remove(sessions_schema.get_field_index("robots"))
    for name, schema in ((fmt.SESSIONS_FILE, sessions_schema), (fmt.SEGMENTS_FILE, fmt.SEGMENTS_SCHEMA)):
        if (p := _escapes(root, name)) is not None:
            problems.append(p)
        elif not (root / name).is_file():
            problems.append(f"{root / name}: missing")
        elif (p := _schema_problem(root / name, schema)) is not None:
            problems.append(p)
    if problems:
        return problems
    try:
        sessions = pq.read_table(root / fmt.SESSIONS_FILE)
        segments = pq.read_table(root / fmt.SEGMENTS_FILE)
    except (pa.ArrowException, OSError) as exc:
        return [f"{root}: a table cannot be read ({_one_line(exc)})"]
    problems += _check_session_rows(root, sessions)
    if problems:
        return problems
    ids = sessions.column("session").to_pylist()
    frames_of = dict(zip(ids, sessions.column("frames").to_pylist()))
    # Format 3: each frames file holds its session's robots' columns; 1 and 2: one schema for every file.
    robots_of: dict[str, fmt.Robots] = {}
    for sid, names in zip(ids, sessions.column("robots").to_pylist() if info.version >= 3 else [None] * len(ids)):
        unknown = [r for r in names or [] if r not in info.robots]
        if unknown:
            problems.append(f"session {sid}: robot(s) {', '.join(unknown)} not named in {fmt.INFO_FILE}")
        robots_of[sid] = {r: info.robots[r] for r in info.robots if r in (names or [])}
    if problems:
        return problems
    if len(set(ids)) != len(ids):
        problems.append(f"{root / fmt.SESSIONS_FILE}: duplicate session ids")
    for table in (fmt.FRAMES_DIR, fmt.MARKERS_DIR):
        if (p := _escapes(root, table)) is not None:
            problems.append(p)
            continue
        parts = _partitions(root, table)
        for sid in sorted(parts - set(ids)):
            problems.append(f"{table}/session={sid!r}: partition not listed in {fmt.SESSIONS_FILE}")
        for sid in sorted(set(ids) - parts):
            problems.append(f"session {sid}: no {table} partition")
        for sid in sorted(parts & set(ids)):
            rel = f"{table}/{fmt.PARTITION_TEMPLATE.format(session=sid)}"
            if (p := _escapes(root, rel)) is not None or (p := _escapes(root, f"{rel}/{fmt.PART_FILE}")) is not None:
                problems.append(p)
                continue
            file = root / rel / fmt.PART_FILE
            if not file.is_file():
                problems.append(f"{file}: missing")
                continue
            if info.version >= 3:
                schema = fmt.frames_schema(robots_of[sid])
                finite = fmt.joint_columns(robots_of[sid])
            else:
                schema, finite = info.frames_schema, info.joint_columns
            problems += _check_file(file, table, frames_of.get(sid), schema, finite)
    problems += _check_attention(root, info, ids)
    for row in segments.to_pylist():
        n = frames_of.get(row["session"])
        if n is None:
            problems.append(f"segment {row['segment']} of unknown session {row['session']!r}")
        elif not 0 <= row["start_frame"] <= row["end_frame"]:
            problems.append(f"segment {row['segment']} of {row['session']}: start_frame > end_frame")
    for row in sessions.to_pylist():
        if row["mjcf_sha256"]:
            rel = f"{fmt.MODELS_DIR}/{row['mjcf_sha256']}.xml"
            if (p := _escapes(root, rel)) is not None:
                problems.append(p)
            elif not (root / rel).is_file():
                problems.append(f"session {row['session']}: model {row['mjcf_sha256']}.xml missing from models/")
    if info.counts.get("sessions") != len(ids) or info.counts.get("frames") != sum(frames_of.values()):
        problems.append(f"{root / fmt.INFO_FILE}: counts {info.counts} do not match sessions.parquet")
    if not problems:
        frame_files = [fmt.partition_dir(root, fmt.FRAMES_DIR, s) / fmt.PART_FILE for s in ids]
        marker_files = [fmt.partition_dir(root, fmt.MARKERS_DIR, s) / fmt.PART_FILE for s in ids]
        try:
            problems += _check_stats(root, frame_files, marker_files, info)
        except Exception as exc:  # noqa: BLE001 - any shape of a hand-edited stats.json is one problem, not a traceback
            problems.append(f"{root / fmt.STATS_FILE}: cannot be checked ({_one_line(exc)})")
    return problems
