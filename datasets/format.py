"""The on-disk dataset format (DESIGN §5): paths, table schemas, declared features, `dataset.json`.

Every file of a table has the schema given here, whatever the session kind (a superset with nulls), so a
plain hive-partitioned glob such as ``frames/*/*.parquet`` reads the whole table. The partition key
`session` lives only in the folder names (``frames/session=<id>/``), never inside the files.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from sensorimotor.errors import DatasetError, FormatVersionError
from sensorimotor.recorder.schemas import NAO_JOINTS, ROBOT_JOINTS

#: 1: the Nao's joints only; 2: every known robot's joints in columns of their own (`ROBOT_COLUMNS`).
FORMAT_VERSION = "sensorimotor-dataset/2"

INFO_FILE = "dataset.json"
SESSIONS_FILE = "sessions.parquet"
SEGMENTS_FILE = "segments.parquet"
STATS_FILE = "stats.json"
FRAMES_DIR = "frames"
MARKERS_DIR = "markers"
MODELS_DIR = "models"
PARTITION_TEMPLATE = "session={session}"
PART_FILE = "part-0.parquet"
LOCK_FILE = ".lock"
TXN_DIR = ".txn"
STAGING_DIR = ".staging"

#: Joint vectors follow the log's joint order (`recorder.schemas.NAO_JOINTS`).
N_JOINTS = len(NAO_JOINTS)
XYZ = ("x", "y", "z")
JOINT_QUANTITIES = ("joint_position", "joint_velocity", "joint_effort", "joint_command")
_UNITS = {"joint_position": "rad", "joint_velocity": "rad/s", "joint_effort": "N.m", "joint_command": "rad"}


def robot_prefix(robot: str) -> str:
    """Column prefix of a robot's joint vectors: none for the Nao (the robot that learns), `<robot>_` otherwise."""
    return "" if robot == "nao" else f"{robot}_"


#: robot -> (column -> quantity) for every robot the project knows (`schemas.ROBOT_JOINTS`): every frames file
#: has every robot's columns, null where the session has no such robot, so one schema fits every file.
ROBOT_COLUMNS = {robot: {robot_prefix(robot) + q: q for q in JOINT_QUANTITIES} for robot in ROBOT_JOINTS}
#: Every joint-vector column of the frames table.
JOINT_COLUMNS = tuple(c for cols in ROBOT_COLUMNS.values() for c in cols)

_SESSION_ID = re.compile(r"^[a-z]+-[0-9a-f]{12}$")


def session_id(kind: str, sha256: str) -> str:
    """`<kind>-<first 12 hex digits of the source sha256>`, e.g. ``babble-3f2a9c01b7e4`` (never numeric)."""
    kind = re.sub(r"[^a-z]", "", kind.lower()) or "session"
    return f"{kind}-{sha256[:12]}"


def is_session_id(text: str) -> bool:
    return bool(_SESSION_ID.match(text))


def _vec(n: int) -> pa.DataType:
    return pa.list_(pa.float64(), n)


#: One row per frame. Each robot's joint vectors are null where the session has no such robot (the PUMA's in a
#: Nao-only session); `joint_command` is null during kinesthetic teaching (servos off). `sim_qpos` holds every
#: robot's joint positions in MJCF joint order (names in `sessions.sim_joints`) so replay can recompute forward
#: kinematics; the mocap/object columns are reserved (nullable) for the sessions that have them.
FRAMES_SCHEMA = pa.schema([
    pa.field("t", pa.int64(), nullable=False),
    pa.field("frame", pa.int64(), nullable=False),
    pa.field("joint_position", _vec(N_JOINTS)),
    pa.field("joint_velocity", _vec(N_JOINTS)),
    pa.field("joint_effort", _vec(N_JOINTS)),
    pa.field("joint_command", _vec(N_JOINTS)),
    pa.field("sim_qpos", pa.list_(pa.float64())),
    pa.field("mocap_pos", pa.list_(pa.float64())),
    pa.field("mocap_quat", pa.list_(pa.float64())),
    pa.field("object_pos", pa.list_(pa.float64())),
    pa.field("segment", pa.int64()),
    pa.field("action", pa.string()),
    pa.field("target", pa.string()),
    pa.field("episode", pa.int64()),
    *(pa.field(col, _vec(len(ROBOT_JOINTS[robot]))) for robot, cols in ROBOT_COLUMNS.items() if robot != "nao"
      for col in cols),
])

#: One row per frame and marker. xyz is NaN when the marker is not detected; u, v are NaN when it is
#: not in the image.
MARKERS_SCHEMA = pa.schema([
    pa.field("t", pa.int64(), nullable=False),
    pa.field("frame", pa.int64(), nullable=False),
    pa.field("marker", pa.string(), nullable=False),
    pa.field("detected", pa.bool_(), nullable=False),
    pa.field("in_image", pa.bool_(), nullable=False),
    pa.field("u", pa.float64()),
    pa.field("v", pa.float64()),
    pa.field("xyz", _vec(3)),
    pa.field("xyz_true", _vec(3)),
])

SESSIONS_SCHEMA = pa.schema([
    pa.field("session", pa.string(), nullable=False),
    pa.field("kind", pa.string(), nullable=False),
    pa.field("behaviour", pa.string()),
    pa.field("strategy", pa.string()),  # the babbling strategy (= behaviour for babble sessions), else null
    pa.field("params", pa.string()),  # JSON
    pa.field("arm", pa.string()),
    pa.field("robot", pa.string()),
    pa.field("effector", pa.string()),
    pa.field("tool", pa.bool_()),
    pa.field("seed", pa.int64()),
    pa.field("fps", pa.float64()),
    pa.field("timestep", pa.float64()),
    pa.field("duration", pa.float64()),  # s, recorded (last frame time + 1/fps)
    pa.field("duration_requested", pa.float64()),
    pa.field("frames", pa.int64(), nullable=False),
    pa.field("detections", pa.int64()),
    pa.field("markers", pa.list_(pa.string())),
    pa.field("sim_joints", pa.list_(pa.string())),
    pa.field("mjcf_sha256", pa.string()),
    pa.field("package_version", pa.string()),
    pa.field("wall_clock_start", pa.string()),
    pa.field("vision", pa.string()),  # JSON
    pa.field("source_file", pa.string(), nullable=False),
    pa.field("source_sha256", pa.string(), nullable=False),
    pa.field("source_bytes", pa.int64()),
    pa.field("interrupted", pa.bool_()),
    pa.field("recovered", pa.bool_(), nullable=False),
    pa.field("frames_salvaged", pa.int64()),
])

#: Labelled segments; `start_frame` inclusive, `end_frame` exclusive (the frame of the "end" event, or
#: the session's frame count when a segment is still open at the end).
SEGMENTS_SCHEMA = pa.schema([
    pa.field("session", pa.string(), nullable=False),
    pa.field("segment", pa.int64(), nullable=False),
    pa.field("start_frame", pa.int64(), nullable=False),
    pa.field("end_frame", pa.int64(), nullable=False),
    pa.field("action", pa.string()),
    pa.field("target", pa.string()),
    pa.field("episode", pa.int64()),
])


@dataclass(frozen=True)
class Feature:
    """A declared column: dtype, shape, per-dimension names, unit and frame of reference."""

    dtype: str
    shape: tuple[int, ...]
    names: tuple[str, ...] | None = None
    unit: str | None = None
    frame: str | None = None
    table: str = "frames"

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["shape"] = list(self.shape)
        d["names"] = list(self.names) if self.names is not None else None
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Feature:
        return cls(dtype=d["dtype"], shape=tuple(d["shape"]),
                   names=tuple(d["names"]) if d.get("names") is not None else None,
                   unit=d.get("unit"), frame=d.get("frame"), table=d.get("table", "frames"))


def _declared_features() -> dict[str, Feature]:
    joints = {col: Feature("float64", (len(ROBOT_JOINTS[robot]),), ROBOT_JOINTS[robot], _UNITS[q], None)
              for robot, cols in ROBOT_COLUMNS.items() for col, q in cols.items()}
    return {
        "t": Feature("int64", (1,), None, "ns", None),
        "frame": Feature("int64", (1,), None, None, None),
        **{c: joints[c] for c in ROBOT_COLUMNS["nao"]},
        **{c: f for c, f in joints.items() if c not in ROBOT_COLUMNS["nao"]},
        "sim_qpos": Feature("float64", (-1,), None, "rad", "mjcf"),
        "mocap_pos": Feature("float64", (-1,), None, "m", "world"),
        "mocap_quat": Feature("float64", (-1,), None, None, "world"),
        "object_pos": Feature("float64", (-1,), None, "m", "torso"),
        "markers.detected": Feature("bool", (1,), None, None, None, "markers"),
        "markers.in_image": Feature("bool", (1,), None, None, None, "markers"),
        "markers.u": Feature("float64", (1,), None, "px", "image", "markers"),
        "markers.v": Feature("float64", (1,), None, "px", "image", "markers"),
        "markers.xyz": Feature("float64", (3,), XYZ, "m", "torso", "markers"),
        "markers.xyz_true": Feature("float64", (3,), XYZ, "m", "torso", "markers"),
    }


#: The features every dataset of this format version declares (read-only: build a fresh dict per call).
def declared_features() -> dict[str, Feature]:
    return _declared_features()


#: Frame columns summarised in stats.json (per dimension).
STATS_COLUMNS = JOINT_COLUMNS
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS = ("q01", "q10", "q50", "q90", "q99")


@dataclass
class DatasetInfo:
    """The content of `dataset.json`."""

    format_version: str = FORMAT_VERSION
    features: dict[str, Feature] = field(default_factory=declared_features)
    fps: float | None = None
    counts: dict[str, int] = field(default_factory=lambda: {"sessions": 0, "frames": 0, "markers": 0,
                                                            "segments": 0})
    created_with: str = ""
    commit: str = ""
    #: robot -> {"joints": names, "columns": joint-vector columns}: which columns hold which robot's joints.
    robots: dict[str, dict[str, list[str]]] = field(default_factory=lambda: robots_json())

    def to_json(self) -> dict[str, Any]:
        return {"format_version": self.format_version,
                "features": {k: v.to_json() for k, v in self.features.items()},
                "robots": self.robots, "fps": self.fps, "counts": dict(self.counts),
                "created_with": self.created_with, "commit": self.commit}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> DatasetInfo:
        return cls(format_version=d["format_version"],
                   features={k: Feature.from_json(v) for k, v in d.get("features", {}).items()},
                   fps=d.get("fps"), counts=dict(d.get("counts", {})), created_with=d.get("created_with", ""),
                   commit=d.get("commit", ""), robots=d.get("robots") or robots_json())


def robots_json() -> dict[str, dict[str, list[str]]]:
    """`dataset.json`'s `robots`: every known robot's joint names and the columns that hold them."""
    return {robot: {"joints": list(ROBOT_JOINTS[robot]), "columns": list(cols)} for robot, cols in ROBOT_COLUMNS.items()}


def read_info(root: Path) -> DatasetInfo:
    """Read and check `dataset.json`.

    Raises:
        DatasetError: not a dataset (no or unreadable dataset.json).
        FormatVersionError: written by another format version.
    """
    path = Path(root) / INFO_FILE
    if not path.is_file():
        raise DatasetError(f"{str(root)!r} is not a sensorimotor dataset: {INFO_FILE} not found")
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{str(path)!r} cannot be read: {exc}") from exc
    found = data.get("format_version") if isinstance(data, dict) else None
    if found != FORMAT_VERSION:
        raise FormatVersionError(f"dataset {str(root)!r} has format_version {found!r}; this version of "
                                 f"sensorimotor supports {FORMAT_VERSION!r}")
    return DatasetInfo.from_json(data)


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON to a temp file beside `path`, fsync, then rename over it."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2, sort_keys=False, allow_nan=False)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def partition_dir(root: Path, table: str, session: str) -> Path:
    return Path(root) / table / PARTITION_TEMPLATE.format(session=session)
