"""The dataset's `attention` table: an attention session's `/attention/saliency`, one row per attention iteration.

`attention/session=<id>/part-0.parquet` holds (t ns, frame, depth, attended node or -1, blobs, nodes = the node
indices listed, saliency = their reported saliency in [0, 1]) exactly as logged (the recorder lists the nodes
above 1e-3; a node not listed reports 0). Only attention sessions have a partition: older datasets and other
sessions read as an empty table.

`dataset.json` describes the table (features `attention.*`) and, under `egospheres`, each ego-sphere depth its
sessions use: the node count and the node directions, (N, 3) unit vectors with the world's axes (the Nao's
torso), centred at the session's `params.egosphere_centre` (the neck, `params.neck`, or a robot file's scene
camera; the sphere does not turn with the head). Node `i` of the table is row `i` of its depth's directions.

The messages are data (DESIGN §11): each is bounded by its sphere's node count before it is parsed, and every
index, value and the depth are checked; a bad message is one line (InputFileError).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from sensorimotor.datasets.format import ATTENTION_DIR, ATTENTION_SCHEMA, Feature  # noqa: F401 - re-exported
from sensorimotor.datasets.row_buffer import RowBuffer, read_side_table
from sensorimotor.errors import DatasetError, InputFileError

#: The recorder's topic (`recorder.behaviours.attention.TOPIC_SALIENCY`; not imported: that module loads MuJoCo).
TOPIC = "/attention/saliency"
#: Deepest ego-sphere a dataset keeps (`recorder.perception.egosphere.MAX_DEPTH`: 163,842 nodes).
MAX_DEPTH = 7

#: The table's declared features (dataset.json), present once the dataset holds an attention session.
FEATURES = {
    "attention.depth": Feature("int32", (1,), None, None, None, ATTENTION_DIR),
    "attention.attended": Feature("int32", (1,), None, None, "egosphere", ATTENTION_DIR),
    "attention.blobs": Feature("int32", (1,), None, None, None, ATTENTION_DIR),
    "attention.nodes": Feature("int32", (-1,), None, None, "egosphere", ATTENTION_DIR),
    "attention.saliency": Feature("float64", (-1,), None, None, None, ATTENTION_DIR),
}


def n_nodes(depth: int) -> int:
    """Nodes of the icosahedron subdivided `depth` times: 10·4^depth + 2."""
    return 10 * 4**depth + 2


def _limit(depth: int) -> int:
    return 256 + 32 * n_nodes(depth)  # bytes: every node with an index and a value, and the header


class AttentionWriter:
    """Streams a session's `/attention/saliency` messages into `folder/attention.parquet` (created at the first),
    `batch` rows per row group."""

    def __init__(self, folder: Path, source: str, batch: int = 256):
        self._rows = RowBuffer(Path(folder) / "attention.parquet", ATTENTION_SCHEMA, batch, compression="zstd")
        self.path = self._rows.path
        self.source = source
        self.n_rows = 0
        self.depth: int | None = None

    def message(self, t: int, data: bytes) -> None:
        """One message (its JSON bytes, as the log reader gives a JSON topic) logged at `t` ns."""
        from sensorimotor.loads import parse_json

        where = f"{self.source}: a {TOPIC} message at {t} ns"
        if not isinstance(data, (bytes, bytearray)) or len(data) > _limit(MAX_DEPTH if self.depth is None
                                                                          else self.depth):
            raise InputFileError(f"{where} is not JSON of at most {_limit(self.depth or MAX_DEPTH):,} bytes")
        try:
            m = parse_json(bytes(data), max_depth=3)
            depth, frame, attended, blobs = (int(m[k]) for k in ("depth", "frame", "attended", "blobs"))
            idx = np.asarray(m["nodes"], dtype=np.int64).reshape(-1)
            val = np.asarray(m["saliency"], dtype=np.float64).reshape(-1)
        except (ValueError, KeyError, TypeError, OverflowError):
            raise InputFileError(f"{where} is malformed (expected depth, frame, attended, blobs, nodes and "
                                 "saliency)") from None
        if not 0 <= depth <= MAX_DEPTH or (self.depth is not None and depth != self.depth):
            raise InputFileError(f"{where} has ego-sphere depth {depth}: use one depth of 0 to {MAX_DEPTH} per "
                                 f"session (earlier messages: {self.depth})")
        n = n_nodes(depth)
        if len(data) > _limit(depth):
            raise InputFileError(f"{where} is {len(data):,} bytes, more than a depth-{depth} sphere needs")
        if (len(idx) != len(val) or (len(idx) and (idx.min() < 0 or idx.max() >= n))
                or not np.all((val >= 0) & (val <= 1)) or not -1 <= attended < n or frame < 0 or blobs < 0):
            raise InputFileError(f"{where} has nodes outside 0..{n - 1}, saliency outside [0, 1] or a negative "
                                 "frame or blob count")
        self.depth = depth
        self._rows.append((t, frame, depth, attended, blobs, idx.tolist(), val.tolist()))
        self.n_rows += 1

    def close(self) -> None:
        self._rows.close()


def read_attention(path: Path) -> pa.Table:
    """An attention partition file (an empty table when `path` does not exist)."""
    return read_side_table(path, ATTENTION_SCHEMA)


def egosphere_entry(depth: int) -> dict[str, Any]:
    """dataset.json's description of a depth-`depth` ego-sphere: node count, frame, directions (7 decimals)."""
    from sensorimotor.recorder.perception.egosphere import icosphere

    nodes = icosphere(depth)[0]
    return {"nodes": len(nodes),
            "frame": "world axes (the Nao's torso), centred at the session's params.egosphere_centre",
            "directions": np.round(nodes, 7).tolist()}


def describe(files: list[Path]) -> tuple[dict[str, Feature], dict[str, Any], int]:
    """What dataset.json says of the attention partitions `files` (those that exist): the features, the
    ego-spheres by depth (str) and the row count; nothing when there are none."""
    depths: set[int] = set()
    rows = 0
    for f in files:
        if not Path(f).is_file():
            continue
        t = pq.read_table(f, columns=["depth"])
        rows += t.num_rows
        depths.update(int(d) for d in set(t.column("depth").to_pylist()) if d is not None)
    if rows == 0:
        return {}, {}, 0
    bad = sorted(d for d in depths if not 0 <= d <= MAX_DEPTH)
    if bad:
        raise DatasetError(f"an attention partition has ego-sphere depth {bad[0]}: use 0 to {MAX_DEPTH}")
    return dict(FEATURES), {str(d): egosphere_entry(d) for d in sorted(depths)}, rows


def parse_egospheres(value: Any, where: str) -> dict[str, Any]:
    """Check dataset.json's `egospheres` (absent: none); raises DatasetError naming the first bad part."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise DatasetError(f"{where}: egospheres must be an object of depth -> sphere, got {type(value).__name__}")
    out = {}
    for key, sphere in value.items():
        if not (isinstance(key, str) and key.isdigit() and int(key) <= MAX_DEPTH):
            raise DatasetError(f"{where}: egosphere depth {key[:20]!r} is not 0 to {MAX_DEPTH}")
        n = n_nodes(int(key))
        dirs = sphere.get("directions") if isinstance(sphere, dict) else None
        try:
            arr = np.asarray(dirs, dtype=np.float64)
        except (ValueError, TypeError):
            arr = np.zeros((0,))
        if arr.shape != (n, 3) or not np.all(np.isfinite(arr)) or not np.allclose(np.linalg.norm(arr, axis=1), 1,
                                                                                     atol=1e-5):
            raise DatasetError(f"{where}: egosphere {key} must hold {n} unit directions (x, y, z)")
        out[key] = {**sphere, "nodes": n}
    return out
