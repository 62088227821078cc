"""The log's contract: topic names, schema names, metadata keys and the project's own protobuf messages.

This module imports neither MuJoCo nor Rerun, so `datasets/` can read logs with it alone.
The project messages are built from a descriptor written here (no protoc step) and embedded into
every MCAP file by `mcap-protobuf-support`, like the Foxglove well-known schemas.
"""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf import timestamp_pb2

from sensorimotor.errors import InputFileError
from sensorimotor.recorder.robots import ARM_JOINT_SUFFIXES, HEAD_JOINTS, NAO_JOINTS, PUMA_JOINTS  # noqa: F401
from sensorimotor.recorder.robots import ROBOTS as _ROBOTS

# -- topics ---------------------------------------------------------------------------------------
TOPIC_ROBOT_DESCRIPTION = "/robot_description"
TOPIC_TF = "/tf"
TOPIC_JOINT_STATES = "/robot/joint_states"
TOPIC_JOINT_COMMAND = "/robot/joint_command"
TOPIC_MARKERS = "/vision/markers"
TOPIC_MARKER_POSES = "/vision/markers/poses"
TOPIC_EVENTS = "/session/events"
TOPIC_LOG = "/log"
TOPIC_CAMERA_IMAGE = "/camera/image"
TOPIC_CAMERA_CALIBRATION = "/camera/calibration"

# -- joints ---------------------------------------------------------------------------------------
# The robots and their joints are defined once, in `robots` (the registry of `RobotSpec`s); the joint
# vectors of the log follow each spec's joint order; their names are re-exported here for the log's readers.

#: Compatibility for `datasets/` (until it reads robots and joints from each session's metadata): the built-in
#: robots' joints, derived from the registry. A session's world holds one or more robots; `/robot/joint_states`
#: carries their joints concatenated, and the session metadata names them (`robots`).
ROBOT_JOINTS = MappingProxyType({name: spec.joint_names for name, spec in _ROBOTS.items()})

#: Topics with exactly one message per frame.
PER_FRAME_TOPICS = (TOPIC_TF, TOPIC_JOINT_STATES, TOPIC_JOINT_COMMAND, TOPIC_MARKERS, TOPIC_MARKER_POSES)
#: Topics a file must have to be one of our session logs (inspect, convert and replay alike).
REQUIRED_TOPICS = (TOPIC_TF, TOPIC_JOINT_STATES, TOPIC_MARKERS)

# -- schema names ---------------------------------------------------------------------------------
SCHEMA_FRAME_TRANSFORMS = "foxglove.FrameTransforms"
SCHEMA_JOINT_STATES = "foxglove.JointStates"
SCHEMA_POSES_IN_FRAME = "foxglove.PosesInFrame"
SCHEMA_LOG = "foxglove.Log"
SCHEMA_MARKERS = "sensorimotor.MarkerObservations"
SCHEMA_EVENT = "sensorimotor.SegmentEvent"
SCHEMA_ROS_STRING = "std_msgs/msg/String"
ROS_STRING_MSGDEF = "string data\n"

#: Topic -> schema name, as every session file has them.
TOPIC_SCHEMAS = {
    TOPIC_ROBOT_DESCRIPTION: SCHEMA_ROS_STRING,
    TOPIC_TF: SCHEMA_FRAME_TRANSFORMS,
    TOPIC_JOINT_STATES: SCHEMA_JOINT_STATES,
    TOPIC_JOINT_COMMAND: SCHEMA_JOINT_STATES,
    TOPIC_MARKERS: SCHEMA_MARKERS,
    TOPIC_MARKER_POSES: SCHEMA_POSES_IN_FRAME,
    TOPIC_EVENTS: SCHEMA_EVENT,
    TOPIC_LOG: SCHEMA_LOG,
}

# -- metadata and attachments ---------------------------------------------------------------------
METADATA_SESSION = "session"
METADATA_SESSION_END = "session_end"
#: Keys of the `session` record (all values are strings; JSON where structured).
SESSION_KEYS = (
    "kind", "behaviour", "params", "arm", "robot", "effector", "tool", "seed", "fps", "timestep",
    "duration_requested", "package_version", "mjcf_sha256", "wall_clock_start", "markers", "joints",
    "vision", "robots", "format",
)
SESSION_END_KEYS = ("interrupted", "frames", "duration_recorded", "detections")
ATTACHMENT_MJCF = "model.xml"
MJCF_MEDIA_TYPE = "application/xml"
LOG_FORMAT_NAME = "sensorimotor-log"
#: 1: the Nao alone; 2: `robots` (robot -> its joints), several robots' joints in one joint vector.
LOG_FORMAT_VERSION = 2
LOG_FORMAT = f"{LOG_FORMAT_NAME}/{LOG_FORMAT_VERSION}"

MCAP_MAGIC = b"\x89MCAP0\r\n"


def check_mcap_file(path: Path | str) -> Path:
    """Fail early, with the reason, on a missing, empty or non-MCAP file (raises `InputFileError`)."""
    path = Path(path)
    if path.is_dir():
        raise InputFileError(f"{path}: is a folder, not an MCAP session file")
    if not path.is_file():
        raise InputFileError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise InputFileError(f"{path}: empty file (0 bytes)")
    with open(path, "rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise InputFileError(f"{path}: not an MCAP file (bad magic bytes)")
    return path


#: Frame ids.
FRAME_WORLD = "world"
FRAME_TORSO = "torso"


# -- project protobuf messages ----------------------------------------------------------------------
def _build_pool_classes() -> dict[str, type]:
    fdp = descriptor_pb2.FileDescriptorProto(
        name="sensorimotor/messages.proto", package="sensorimotor", syntax="proto3",
        dependency=["google/protobuf/timestamp.proto"],
    )
    F = descriptor_pb2.FieldDescriptorProto

    def add(msg: descriptor_pb2.DescriptorProto, name: str, number: int, ftype: int,
            label: int = F.LABEL_OPTIONAL, type_name: str | None = None) -> None:
        f = msg.field.add(name=name, number=number, type=ftype, label=label)
        if type_name:
            f.type_name = type_name

    obs = fdp.message_type.add(name="MarkerObservation")
    add(obs, "id", 1, F.TYPE_STRING)
    add(obs, "detected", 2, F.TYPE_BOOL)
    for i, n in enumerate(("u", "v", "x", "y", "z", "x_true", "y_true", "z_true"), start=3):
        add(obs, n, i, F.TYPE_DOUBLE)
    add(obs, "in_image", 11, F.TYPE_BOOL)

    obss = fdp.message_type.add(name="MarkerObservations")
    add(obss, "timestamp", 1, F.TYPE_MESSAGE, type_name=".google.protobuf.Timestamp")
    add(obss, "frame_id", 2, F.TYPE_STRING)
    add(obss, "frame", 3, F.TYPE_INT64)
    add(obss, "markers", 4, F.TYPE_MESSAGE, label=F.LABEL_REPEATED, type_name=".sensorimotor.MarkerObservation")

    ev = fdp.message_type.add(name="SegmentEvent")
    add(ev, "timestamp", 1, F.TYPE_MESSAGE, type_name=".google.protobuf.Timestamp")
    add(ev, "frame", 2, F.TYPE_INT64)
    add(ev, "event", 3, F.TYPE_STRING)  # "start" | "end"
    add(ev, "action", 4, F.TYPE_STRING)
    add(ev, "target", 5, F.TYPE_STRING)
    add(ev, "episode", 6, F.TYPE_INT64)

    pool = descriptor_pool.Default()
    # The timestamp file must be in the pool before ours refers to it.
    _ = timestamp_pb2.Timestamp
    try:
        fd = pool.FindFileByName(fdp.name)
    except KeyError:
        fd = pool.Add(fdp)
        fd = pool.FindFileByName(fdp.name)
    return {name: message_factory.GetMessageClass(fd.message_types_by_name[name])
            for name in ("MarkerObservation", "MarkerObservations", "SegmentEvent")}


_CLASSES = _build_pool_classes()
MarkerObservation = _CLASSES["MarkerObservation"]
MarkerObservations = _CLASSES["MarkerObservations"]
SegmentEvent = _CLASSES["SegmentEvent"]
