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
# The robots' rules live in `robots`; re-exported here, where every reader of the format looks for them.
from sensorimotor.datasets.robots import (JOINT_QUANTITIES, LEGACY_NAO_JOINTS, LEGACY_PUMA_JOINTS, MAX_JOINTS,
                                          MAX_ROBOTS, NAO, Robots, joint_columns, legacy_robots, order_robots,
                                          parse_robots, robot_columns, robot_entry, robot_prefix,  # noqa: F401
                                          union_robots)
from sensorimotor.recorder.log.schemas import MCAP_MAGIC
from sensorimotor.versions import check_version, version_tag

#: 1: the Nao's joints only; 2: every robot the code knew (Nao, PUMA) in columns of their own, in every file;
#: 3: the dataset's own robots, named in dataset.json, each file holding its session's robots' columns (a new robot
#: adds columns: earlier files read with nulls for them).
FORMAT_NAME = "sensorimotor-dataset"
FORMAT_NUMBER = 3
FORMAT_VERSION = version_tag(FORMAT_NAME, FORMAT_NUMBER)
#: The oldest format this code opens (read-only below `FORMAT_NUMBER`; `dataset upgrade` rewrites one).
OLDEST_NUMBER = 1

INFO_FILE = "dataset.json"
SESSIONS_FILE = "sessions.parquet"
SEGMENTS_FILE = "segments.parquet"
STATS_FILE = "stats.json"
FRAMES_DIR = "frames"
MARKERS_DIR = "markers"
#: Camera images, only for sessions recorded with images (`camera` module).
CAMERA_DIR = "camera"
#: Node saliencies of attention sessions only (`attention` module).
ATTENTION_DIR = "attention"
#: The per-session partitioned tables, and those only some sessions have (a missing partition reads empty).
PARTITION_DIRS = (FRAMES_DIR, MARKERS_DIR, CAMERA_DIR, ATTENTION_DIR)
OPTIONAL_DIRS = (CAMERA_DIR, ATTENTION_DIR)
MODELS_DIR = "models"
PARTITION_TEMPLATE = "session={session}"
PART_FILE = "part-0.parquet"
LOCK_FILE = ".lock"
TXN_DIR = ".txn"
STAGING_DIR = ".staging"

XYZ = ("x", "y", "z")
_UNITS = {"joint_position": "rad", "joint_velocity": "rad/s", "joint_effort": "N.m", "joint_command": "rad"}

_SESSION_ID = re.compile(r"^[a-z]{1,32}-[0-9a-f]{12}$")


def session_id(kind: str, sha256: str) -> str:
    """`<kind>-<first 12 hex digits of the source sha256>`, e.g. ``babble-3f2a9c01b7e4`` (never numeric)."""
    kind = re.sub(r"[^a-z]", "", kind.lower())[:32] or "session"
    return f"{kind}-{sha256[:12]}"


def is_session_id(text: object) -> bool:
    """True for `<kind>-<12 hex>` (the only ids a dataset holds; they become folder names)."""
    return isinstance(text, str) and bool(_SESSION_ID.fullmatch(text))


def _vec(n: int) -> pa.DataType:
    return pa.list_(pa.float64(), n)


#: The frames columns every file has. Each robot's joint vectors follow (`frames_schema`): the Nao's right after
#: `frame`, the others' at the end. `joint_command` is null during kinesthetic teaching (servos off). `sim_qpos`
#: holds every robot's joint positions in MJCF joint order (names in `sessions.sim_joints`) so replay can
#: recompute forward kinematics; the mocap/object columns are reserved (nullable) for the sessions that have them.
_FRAMES_HEAD = [pa.field("t", pa.int64(), nullable=False), pa.field("frame", pa.int64(), nullable=False)]
_FRAMES_BODY = [
    pa.field("sim_qpos", pa.list_(pa.float64())),
    pa.field("mocap_pos", pa.list_(pa.float64())),
    pa.field("mocap_quat", pa.list_(pa.float64())),
    pa.field("object_pos", pa.list_(pa.float64())),
    pa.field("segment", pa.int64()),
    pa.field("action", pa.string()),
    pa.field("target", pa.string()),
    pa.field("episode", pa.int64()),
]


def frames_schema(robots: Robots) -> pa.Schema:
    """The frames schema of a dataset (or one session's file) holding `robots`' joint vectors."""
    def cols(robot: str) -> list[pa.Field]:
        return [pa.field(c, _vec(len(robots[robot]["joints"]))) for c in robots[robot]["columns"]]

    nao = cols(NAO) if NAO in robots else []
    return pa.schema([*_FRAMES_HEAD, *nao, *_FRAMES_BODY, *(f for r in robots if r != NAO for f in cols(r))])


#: The frames schema of formats 2 (every file) and 1.
FRAMES_SCHEMA_V2 = frames_schema(legacy_robots(2))
FRAMES_SCHEMA_V1 = frames_schema(legacy_robots(1))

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

#: One row per camera image: the compressed bytes as logged on /camera/image (`camera` module).
CAMERA_SCHEMA = pa.schema([
    pa.field("t", pa.int64(), nullable=False),
    pa.field("frame", pa.int64(), nullable=False),
    pa.field("format", pa.string(), nullable=False),
    pa.field("width", pa.int32()),
    pa.field("height", pa.int32()),
    pa.field("data", pa.binary(), nullable=False),
])

#: One row per attention iteration: `/attention/saliency` as logged (`attention` module): the attended node (-1:
#: none), the blob count and the listed nodes' reported saliency (nodes index dataset.json's `egospheres`).
ATTENTION_SCHEMA = pa.schema([
    pa.field("t", pa.int64(), nullable=False),
    pa.field("frame", pa.int64(), nullable=False),
    pa.field("depth", pa.int32(), nullable=False),
    pa.field("attended", pa.int32(), nullable=False),
    pa.field("blobs", pa.int32(), nullable=False),
    pa.field("nodes", pa.list_(pa.int32()), nullable=False),
    pa.field("saliency", pa.list_(pa.float64()), nullable=False),
])

SESSIONS_SCHEMA = pa.schema([
    pa.field("session", pa.string(), nullable=False),
    pa.field("kind", pa.string(), nullable=False),
    pa.field("behaviour", pa.string()),
    pa.field("strategy", pa.string()),  # the babbling strategy (= behaviour for babble sessions), else null
    pa.field("params", pa.string()),  # JSON
    pa.field("arm", pa.string()),
    pa.field("robot", pa.string()),
    # The robots whose joint vectors the session's frames hold (format 3; derived when reading 1 and 2).
    pa.field("robots", pa.list_(pa.string())),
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


def declared_features(robots: Robots) -> dict[str, Feature]:
    """The features a dataset holding `robots` declares (a fresh dict per call)."""
    joints = {col: Feature("float64", (len(e["joints"]),), tuple(e["joints"]), _UNITS[q], None)
              for e in robots.values() for q, col in zip(JOINT_QUANTITIES, e["columns"])}
    return {
        "t": Feature("int64", (1,), None, "ns", None),
        "frame": Feature("int64", (1,), None, None, None),
        **joints,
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


QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS = ("q01", "q10", "q50", "q90", "q99")


@dataclass
class DatasetInfo:
    """The content of `dataset.json`.

    Attributes:
        robots: robot -> {"joints": names, "columns": joint-vector columns}: which columns hold which robot's
            joints (the Nao first, then by name); the frames columns come from here, not from the code.
        version: the format version number it was read as (datasets of earlier versions open read-only).
        egospheres: depth (str) -> {"nodes": N, "frame", "directions": (N, 3) unit vectors} of the attention
            sessions' ego-spheres (`attention` module; absent without attention sessions).
    """

    format_version: str = FORMAT_VERSION
    features: dict[str, Feature] = field(default_factory=dict)
    fps: float | None = None
    counts: dict[str, int] = field(default_factory=lambda: {"sessions": 0, "frames": 0, "markers": 0,
                                                            "segments": 0})
    created_with: str = ""
    commit: str = ""
    robots: Robots = field(default_factory=dict)
    version: int = FORMAT_NUMBER
    egospheres: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def create(cls, robots: Robots, **kwargs: Any) -> DatasetInfo:
        """A current-format info for a dataset holding `robots` (features declared from them)."""
        robots = order_robots(robots)
        return cls(features=declared_features(robots), robots=robots, **kwargs)

    @property
    def frames_schema(self) -> pa.Schema:
        """The schema every frames file reads as (a file without a robot's columns reads them as nulls)."""
        if self.version == 1:
            return FRAMES_SCHEMA_V1
        return frames_schema(self.robots)

    @property
    def joint_columns(self) -> tuple[str, ...]:
        return joint_columns(self.robots)

    def to_json(self) -> dict[str, Any]:
        out = {"format_version": self.format_version,
               "features": {k: v.to_json() for k, v in self.features.items()},
               "robots": self.robots, "fps": self.fps, "counts": dict(self.counts),
               "created_with": self.created_with, "commit": self.commit}
        if self.egospheres:  # only with attention sessions: other datasets' dataset.json stays as it was
            out["egospheres"] = self.egospheres
        return out

    @classmethod
    def from_json(cls, d: dict[str, Any], version: int = FORMAT_NUMBER) -> DatasetInfo:
        """Parse dataset.json's content (of format `version`); raises DatasetError naming the first bad field."""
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
        if version == 1:
            robots = legacy_robots(1)  # format 1 named no robots: its frames hold the Nao's joints only
        else:
            robots = parse_robots(d.get("robots"))
        egospheres: dict[str, Any] = {}
        if d.get("egospheres") is not None:
            from sensorimotor.datasets.attention import parse_egospheres

            egospheres = parse_egospheres(d["egospheres"], INFO_FILE)
        return cls(format_version=d["format_version"],
                   features={str(k): Feature.from_json(v, str(k)) for k, v in features.items()},
                   fps=fps, counts=dict(counts), created_with=d.get("created_with", ""), commit=d.get("commit", ""),
                   robots=robots, version=version, egospheres=egospheres)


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
    version = check_version(found, name=FORMAT_NAME, current=FORMAT_NUMBER, oldest=OLDEST_NUMBER,
                            what=f"dataset {str(root)!r}", error=FormatVersionError)
    try:
        return DatasetInfo.from_json(data, version)
    except DatasetError as exc:
        raise DatasetError(f"dataset {str(root)!r}: {exc}") from None


def check_writable(root: Path, info: DatasetInfo) -> None:
    """Refuse to change a dataset of an earlier format (it opens read-only): one line saying how to upgrade it."""
    if info.version != FORMAT_NUMBER:
        raise FormatVersionError(f"dataset {str(root)!r} has format version {info.format_version}, which this version "
                                 f"of sensorimotor ({FORMAT_VERSION}) opens read-only: rewrite it with `sensorimotor "
                                 f"dataset upgrade {root} -o NEW` to change it")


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
