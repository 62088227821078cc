"""The on-disk dataset format (DESIGN §5): paths, table schemas, declared features, `dataset.json`.

Every file of a table has the schema given here, whatever the session kind (a superset with nulls), so a
plain hive-partitioned glob such as ``frames/*/*.parquet`` reads the whole table. The partition key
`session` lives only in the folder names (``frames/session=<id>/``), never inside the files.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from sensorimotor.errors import DatasetError, FormatVersionError
from sensorimotor.loads import parse_json
from sensorimotor.paths import is_sha256, write_text_atomic
from sensorimotor.recorder.schemas import MCAP_MAGIC, NAO_JOINTS, ROBOT_JOINTS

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

_SESSION_ID = re.compile(r"^[a-z]{1,32}-[0-9a-f]{12}$")


def session_id(kind: str, sha256: str) -> str:
    """`<kind>-<first 12 hex digits of the source sha256>`, e.g. ``babble-3f2a9c01b7e4`` (never numeric)."""
    kind = re.sub(r"[^a-z]", "", kind.lower()) or "session"
    return f"{kind}-{sha256[:12]}"


def is_session_id(text: object) -> bool:
    """True for `<kind>-<12 hex>` (the only ids a dataset holds; they become folder names)."""
    return isinstance(text, str) and bool(_SESSION_ID.fullmatch(text))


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
    def from_json(cls, d: Any, name: str = "?") -> Feature:
        """Parse one feature of dataset.json; raises DatasetError naming the feature and the bad field."""
        where = f"feature {name!r}"
        if not isinstance(d, dict):
            raise DatasetError(f"{where} is {type(d).__name__}, expected an object with dtype and shape")
        for key in ("dtype", "shape"):
            if key not in d:
                raise DatasetError(f"{where} has no {key!r}")
        shape, names = d["shape"], d.get("names")
        if not isinstance(d["dtype"], str):
            raise DatasetError(f"{where}: dtype must be a string, got {d['dtype']!r}")
        if not isinstance(shape, list) or not 1 <= len(shape) <= 8 or not all(_is_int(n) and n >= -1 for n in shape):
            raise DatasetError(f"{where}: shape must be a list of 1 to 8 integers >= -1, got {shape!r}")
        if names is not None and (not isinstance(names, list) or not all(isinstance(n, str) for n in names)):
            raise DatasetError(f"{where}: names must be a list of strings or null, got {names!r}")
        for key in ("unit", "frame", "table"):
            if d.get(key) is not None and not isinstance(d[key], str):
                raise DatasetError(f"{where}: {key} must be a string or null, got {d[key]!r}")
        return cls(dtype=d["dtype"], shape=tuple(shape), names=tuple(names) if names is not None else None,
                   unit=d.get("unit"), frame=d.get("frame"), table=d.get("table") or "frames")


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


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
        """Parse dataset.json's content; raises DatasetError naming the first bad field."""
        features = d.get("features")
        if not isinstance(features, dict) or not features:
            raise DatasetError(f"{INFO_FILE} has no features (expected an object of declared columns, got "
                               f"{_short(features)})")
        counts = d.get("counts", {})
        if not isinstance(counts, dict) or not all(isinstance(k, str) and _is_int(v) and v >= 0
                                                   for k, v in counts.items()):
            raise DatasetError(f"{INFO_FILE}: counts must map names to integers >= 0, got {_short(counts)}")
        fps = d.get("fps")
        if fps is not None and (isinstance(fps, bool) or not isinstance(fps, (int, float))
                                or not math.isfinite(fps) or fps <= 0):
            raise DatasetError(f"{INFO_FILE}: fps must be a positive number or null, got {_short(fps)}")
        for key in ("created_with", "commit"):
            if not isinstance(d.get(key, ""), str):
                raise DatasetError(f"{INFO_FILE}: {key} must be a string, got {_short(d[key])}")
        return cls(format_version=d["format_version"],
                   features={str(k): Feature.from_json(v, str(k)) for k, v in features.items()},
                   fps=fps, counts=dict(counts), created_with=d.get("created_with", ""), commit=d.get("commit", ""),
                   robots=_robots(d.get("robots")))


def robots_json() -> dict[str, dict[str, list[str]]]:
    """`dataset.json`'s `robots`: every known robot's joint names and the columns that hold them."""
    return {robot: {"joints": list(ROBOT_JOINTS[robot]), "columns": list(cols)}
            for robot, cols in ROBOT_COLUMNS.items()}


def _robots(value: Any) -> dict[str, dict[str, list[str]]]:
    """The `robots` of a dataset.json: this version's own (the columns are the format's, not the file's)."""
    expected = robots_json()
    if value is not None and value != expected:
        raise DatasetError(f"{INFO_FILE}: robots must be {_short(expected)}, got {_short(value)}")
    return expected


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def not_a_dataset_folder(root: Path) -> str:
    """Why `root`, which is not a folder, is no dataset: what it is instead, and what was expected."""
    if not root.exists():
        return f"dataset {str(root)!r} does not exist"
    try:
        with open(root, "rb") as f:
            log = f.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        log = False
    if log:
        return (f"{str(root)!r} is an MCAP session log, not a dataset folder: convert it first "
                f"(sensorimotor convert {root} -o DATASET)")
    return f"{str(root)!r} is a file, not a dataset folder"


def read_info(root: Path) -> DatasetInfo:
    """Read and check `dataset.json`.

    Raises:
        DatasetError: not a dataset (no or unreadable dataset.json).
        FormatVersionError: written by another format version.
    """
    path = Path(root) / INFO_FILE
    if not Path(root).is_dir():
        raise DatasetError(not_a_dataset_folder(Path(root)))
    if not path.is_file():
        raise DatasetError(f"{str(root)!r} is not a sensorimotor dataset: {INFO_FILE} not found")
    if path.is_symlink():
        raise DatasetError(f"{str(path)!r} is a symbolic link: a dataset's files are its own")
    if path.stat().st_size > MAX_INFO_BYTES:
        raise DatasetError(f"{str(path)!r} is {path.stat().st_size} bytes: more than a dataset.json holds "
                           f"({MAX_INFO_BYTES})")
    try:
        data = parse_json(path.read_text())
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{str(path)!r} cannot be read: {exc}") from None
    found = data.get("format_version") if isinstance(data, dict) else None
    if found != FORMAT_VERSION:
        raise FormatVersionError(f"dataset {str(root)!r} has format_version {_short(found)}; this version of "
                                 f"sensorimotor supports {FORMAT_VERSION!r}")
    try:
        return DatasetInfo.from_json(data)
    except DatasetError as exc:
        raise DatasetError(f"dataset {str(root)!r}: {exc}") from None


MAX_INFO_BYTES = 16 << 20


def is_dataset_folder(path: Path) -> bool:
    """True for a folder with a dataset.json of ours (any format version): what `--force` may replace."""
    info = Path(path) / INFO_FILE
    if not Path(path).is_dir() or not info.is_file() or info.stat().st_size > MAX_INFO_BYTES:
        return False
    try:
        data = parse_json(info.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and str(data.get("format_version", "")).startswith("sensorimotor-dataset/")


def check_sessions(table: pa.Table, source: Path | str) -> None:
    """Refuse a sessions table whose ids or model hashes could not be folder/file names of ours.

    Raises:
        DatasetError: the first bad value, its row and what it must look like.
    """
    for i, sid in enumerate(table.column("session").to_pylist()):
        if not is_session_id(sid):
            raise DatasetError(f"{str(source)!r} row {i}: session id {_short(sid)} is not <kind>-<12 hex digits> "
                               "(e.g. babble-3f2a9c01b7e4)")
    if "mjcf_sha256" in table.column_names:
        for i, sha in enumerate(table.column("mjcf_sha256").to_pylist()):
            if sha is not None and not is_sha256(sha):
                raise DatasetError(f"{str(source)!r} row {i}: mjcf_sha256 {_short(sha)} is not 64 hex digits")
    # Numbers other code divides by, sums or writes to JSON.
    for name, ok, want in (("fps", lambda v: math.isfinite(v) and v > 0, "a positive frame rate"),
                           ("duration", lambda v: math.isfinite(v) and v >= 0, "a non-negative number of seconds"),
                           ("frames", lambda v: v >= 0, "a non-negative count")):
        if name in table.column_names:
            for i, v in enumerate(table.column(name).to_pylist()):
                if v is not None and not ok(v):
                    raise DatasetError(f"{str(source)!r} row {i}: {name} {v!r} is not {want}")


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON (indented, no NaN) atomically through `paths.write_text_atomic` (O_EXCL temp file, rename)."""
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n")


def partition_dir(root: Path, table: str, session: str) -> Path:
    """``<root>/<table>/session=<id>``; the id is checked first (it is a folder name)."""
    if not is_session_id(session):
        raise DatasetError(f"session id {_short(session)} is not <kind>-<12 hex digits>: it cannot be a folder name")
    return Path(root) / table / PARTITION_TEMPLATE.format(session=session)


def model_file(root: Path, sha256: str) -> Path:
    """``<root>/models/<sha256>.xml``; the hash is checked first (it is a file name)."""
    if not is_sha256(sha256):
        raise DatasetError(f"mjcf_sha256 {_short(sha256)} is not 64 hex digits: it cannot be a file name")
    return Path(root) / MODELS_DIR / f"{sha256}.xml"
