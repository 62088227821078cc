"""The topic mapping of a foreign log (ROS 2 bag, Foxglove MCAP): which topics and fields stand for our log's parts.

A TOML file (DESIGN §5 "Foreign logs"); every key is checked, an unknown one is refused in one line naming it
and the valid keys. Example::

    [joint_states]
    topic = "/joint_states"          # sensor_msgs/msg/JointState, foxglove.JointStates or JSON
    [transforms]
    topics = ["/tf", "/tf_static"]   # tf2_msgs/msg/TFMessage or foxglove.FrameTransforms
    [effector]
    frame = "tool0"                  # a tf frame whose position in `base` is the hand
    base = "base_link"
    [robot]
    name = "arm"
    urdf = "arm.urdf"                # relative to the mapping file, or description_topic = "/robot_description"
    [objects]                        # optional
    frames = ["cup"]                 # tf frames: each a marker (position in `base`, default effector.base)
    [segments]                       # optional, one of:
    topic = "/label"                 # std_msgs/msg/String: "action" or "action:target" in force until the next
    # csv = "labels.csv"             # start,end,action[,target][,episode]; s from the session's first frame
    [time]
    source = "header"                # "header" (message stamps) or "log" (log time)
    [resample]
    fps = 0                          # 0: the joint states' median rate
    gap = 0.05                       # s: a frame whose nearest sample is further is a gap
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sensorimotor.errors import ConfigError

#: section -> its keys (the valid keys named in every refusal)
SECTIONS: dict[str, tuple[str, ...]] = {
    "joint_states": ("topic", "joints"),
    "joint_commands": ("topic",),
    "transforms": ("topics",),
    "effector": ("frame", "base", "pose_topic", "link"),
    "objects": ("frames", "base"),
    "segments": ("topic", "csv"),
    "robot": ("name", "urdf", "description_topic"),
    "time": ("source",),
    "resample": ("fps", "gap"),
    "session": ("kind", "behaviour", "arm"),
}
TIME_SOURCES = ("header", "log")
MAX_MAPPING_BYTES = 64 << 10
_NAME_OK = "abcdefghijklmnopqrstuvwxyz0123456789_"


@dataclass(frozen=True)
class Mapping:
    """A parsed, checked mapping. Times in s, rates in Hz; paths resolved against the mapping's folder."""

    joint_states: str
    joints: tuple[str, ...] = ()  # () = every joint the URDF moves
    joint_commands: str | None = None
    transforms: tuple[str, ...] = ("/tf", "/tf_static")
    effector_frame: str | None = None
    effector_base: str | None = None
    effector_pose_topic: str | None = None
    effector_link: str | None = None  # a URDF link: its position in `effector_base` by forward kinematics
    objects: tuple[str, ...] = ()  # tf frames of objects: each a marker of the session, placed in `objects_base`
    objects_base: str | None = None
    segments_topic: str | None = None  # std_msgs/msg/String: the label in force from each message on
    segments_csv: Path | None = None  # start,end,action[,target][,episode]: s from the session's first frame
    robot: str = "robot"
    urdf: Path | None = None
    description_topic: str | None = None
    time_source: str = "header"
    fps: float = 0.0
    gap: float = 0.05
    kind: str = "rosbag"
    behaviour: str | None = None
    arm: str | None = None
    text: str = field(default="", repr=False)  # the file's text: part of the session's content hash

    @property
    def topics(self) -> tuple[str, ...]:
        """Every topic the mapping reads."""
        out = [self.joint_states, *self.transforms]
        out += [t for t in (self.joint_commands, self.effector_pose_topic, self.description_topic,
                            self.segments_topic) if t]
        return tuple(dict.fromkeys(out))


def _str(where: str, value: Any) -> str:
    if not isinstance(value, str) or not value or len(value) > 256:
        raise ConfigError(f"mapping key {where} must be a non-empty string of at most 256 characters, not "
                          f"{str(value)[:60]!r}")
    return value


def _strs(where: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or len(value) > 1024:
        raise ConfigError(f"mapping key {where} must be a list of strings, not {str(value)[:60]!r}")
    return tuple(_str(where, v) for v in value)


def _num(where: str, value: Any, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
        raise ConfigError(f"mapping key {where} must be a number in [{low:g}, {high:g}], not {str(value)[:60]!r}")
    return float(value)


def parse_mapping(text: str, folder: Path = Path(".")) -> Mapping:
    """The mapping of TOML `text` (paths relative to `folder`).

    Raises:
        ConfigError: not TOML, an unknown section or key (named, with the valid ones), a bad value.
    """
    import tomllib

    if len(text.encode()) > MAX_MAPPING_BYTES:
        raise ConfigError(f"mapping is {len(text.encode()):,} bytes, over the limit of {MAX_MAPPING_BYTES:,}")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"mapping is not valid TOML ({exc})") from None
    for section, body in data.items():
        if section not in SECTIONS:
            raise ConfigError(f"mapping section {section!r} does not exist; valid sections: {', '.join(SECTIONS)}")
        if not isinstance(body, dict):
            raise ConfigError(f"mapping section {section!r} must be a table ([{section}])")
        for key, value in body.items():
            if key not in SECTIONS[section]:
                raise ConfigError(f"mapping key {section}.{key} does not exist; valid keys of [{section}]: "
                                  f"{', '.join(SECTIONS[section])}")
            if isinstance(value, dict):
                raise ConfigError(f"mapping key {section}.{key} must not be a table (nesting refused)")
    get = lambda s, k: data.get(s, {}).get(k)  # noqa: E731
    if get("joint_states", "topic") is None:
        raise ConfigError("mapping lacks joint_states.topic (the topic of the measured joint states)")
    kw: dict[str, Any] = {"joint_states": _str("joint_states.topic", get("joint_states", "topic")), "text": text}
    if get("joint_states", "joints") is not None:
        kw["joints"] = _strs("joint_states.joints", get("joint_states", "joints"))
    if get("joint_commands", "topic") is not None:
        kw["joint_commands"] = _str("joint_commands.topic", get("joint_commands", "topic"))
    if get("transforms", "topics") is not None:
        kw["transforms"] = _strs("transforms.topics", get("transforms", "topics"))
    for key in ("frame", "base", "pose_topic", "link"):
        if get("effector", key) is not None:
            kw[f"effector_{key}"] = _str(f"effector.{key}", get("effector", key))
    if kw.get("effector_link") is not None and kw.get("effector_base") is None:
        raise ConfigError("mapping key effector.link needs effector.base (the URDF link its position is taken in)")
    if kw.get("effector_link") is None and kw.get("effector_pose_topic") is None and \
            (kw.get("effector_frame") is None) != (kw.get("effector_base") is None):
        raise ConfigError("mapping keys effector.frame and effector.base go together (the hand frame and the base "
                          "frame its position is taken in)")
    if get("objects", "frames") is not None:
        kw["objects"] = _strs("objects.frames", get("objects", "frames"))
        base = get("objects", "base")
        kw["objects_base"] = _str("objects.base", base) if base is not None else kw.get("effector_base")
        if kw["objects_base"] is None:
            raise ConfigError("mapping key objects.frames needs objects.base (or effector.base): the frame the "
                              "objects' positions are taken in")
        clash = [o for o in kw["objects"] if o in (kw.get("effector_frame"), kw.get("effector_link"), "effector")]
        if clash or len(set(kw["objects"])) != len(kw["objects"]):
            raise ConfigError(f"mapping key objects.frames names {(clash or kw['objects'])[0]!r} twice (or as the "
                              "effector): each object is one marker")
    if get("segments", "topic") is not None and get("segments", "csv") is not None:
        raise ConfigError("mapping keys segments.topic and segments.csv exclude each other: the labels come from "
                          "one of them")
    if get("segments", "topic") is not None:
        kw["segments_topic"] = _str("segments.topic", get("segments", "topic"))
    if get("segments", "csv") is not None:
        kw["segments_csv"] = Path(folder) / _str("segments.csv", get("segments", "csv"))
    if get("robot", "name") is not None:
        name = _str("robot.name", get("robot", "name"))
        if len(name) > 32 or any(c not in _NAME_OK for c in name):
            raise ConfigError(f"mapping key robot.name {name!r} must be at most 32 of a-z, 0-9 and _")
        kw["robot"] = name
    if get("robot", "urdf") is not None:
        kw["urdf"] = Path(folder) / _str("robot.urdf", get("robot", "urdf"))
    if get("robot", "description_topic") is not None:
        kw["description_topic"] = _str("robot.description_topic", get("robot", "description_topic"))
    if kw.get("urdf") is None and kw.get("description_topic") is None:
        raise ConfigError("mapping names no robot description: set robot.urdf (a file) or robot.description_topic "
                          "(e.g. \"/robot_description\")")
    if get("time", "source") is not None:
        src = get("time", "source")
        if src not in TIME_SOURCES:
            raise ConfigError(f"mapping key time.source {str(src)[:40]!r} is not one of {', '.join(TIME_SOURCES)}")
        kw["time_source"] = src
    if get("resample", "fps") is not None:
        kw["fps"] = _num("resample.fps", get("resample", "fps"), 0, 10000)
    if get("resample", "gap") is not None:
        kw["gap"] = _num("resample.gap", get("resample", "gap"), 1e-4, 60)
    if get("session", "kind") is not None:
        kind = _str("session.kind", get("session", "kind"))
        if not (kind.isascii() and kind.isalpha() and kind.islower() and len(kind) <= 32):
            raise ConfigError(f"mapping key session.kind {kind[:40]!r} must be 1-32 lowercase letters a-z")
        kw["kind"] = kind
    for key in ("behaviour", "arm"):
        if get("session", key) is not None:
            kw[key] = _str(f"session.{key}", get("session", key))
    return Mapping(**kw)


def load_mapping(path: Path) -> Mapping:
    """`parse_mapping` of a file (bounded before it is read)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"mapping {str(path)!r} is not a file")
    if path.stat().st_size > MAX_MAPPING_BYTES:
        raise ConfigError(f"mapping {str(path)!r} is {path.stat().st_size:,} bytes, over the limit of "
                          f"{MAX_MAPPING_BYTES:,}")
    try:
        text = path.read_text("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"mapping {str(path)!r} is not UTF-8 text") from None
    return parse_mapping(text, path.parent)
