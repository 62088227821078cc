"""The session's metadata records (DESIGN §4), typed: `SessionMeta` (record `session`) and `SessionEnd`
(record `session_end`), each with `encode` (to MCAP's str -> str map) and `decode` (from a file: every field
validated, the log format version checked).

Files are data from other people (DESIGN §11): `decode` accepts only values of the documented shape (a
64-hex sha256, positive finite rates, names of a strict pattern, JSON of the right type) and raises
`InputFileError` with one line naming the file, the field and the value otherwise. A file written by a newer
log format is refused with a line naming both versions.

No MuJoCo here: `datasets/` and `replay/` read logs with this module alone.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from sensorimotor.errors import InputFileError
from sensorimotor.loads import TooDeep, parse_json
from sensorimotor.recorder.schemas import LOG_FORMAT, LOG_FORMAT_NAME, LOG_FORMAT_VERSION, ROBOT_JOINTS
from sensorimotor.seeds import SEED_MAX, seed_ok

_FORMAT = re.compile(r"^sensorimotor-log/([0-9]{1,6})\Z")
_KIND = re.compile(r"^[a-z]{1,32}\Z")  # the session id rule `<kind>-<12 hex>` needs letters only
_LABEL = re.compile(r"^[a-z0-9][a-z0-9_+-]{0,63}\Z")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]{0,63}\Z")  # markers, joints, robots
_SHA256 = re.compile(r"^[0-9a-f]{64}\Z")
_TEXT_MAX = 256
ARMS = ("left", "right")


class _Field:
    """Decodes and validates one value of a record; raises with the file, the field and the value."""

    def __init__(self, source: str, record_name: str, name: str):
        self.source, self.record_name, self.name = source, record_name, name

    def fail(self, value: Any, why: str) -> InputFileError:
        shown = value if not isinstance(value, str) or len(value) <= 80 else value[:77] + "..."
        return InputFileError(f"{self.source}: {self.record_name} metadata field {self.name!r} = {shown!r} "
                              f"is invalid: {why}")


def _get(source: str, record: Mapping[str, str], name: str, *, required: bool = True,
         record_name: str = "session") -> tuple[_Field, str | None]:
    f = _Field(source, record_name, name)
    value = record.get(name)
    if value is None:
        if required:
            raise InputFileError(f"{source}: {record_name} metadata lacks the field {name!r}")
        return f, None
    if not isinstance(value, str):
        raise f.fail(value, "not a string")
    return f, value


def _positive(f: _Field, text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise f.fail(text, "not a number") from None
    if not (math.isfinite(x) and x > 0):
        raise f.fail(text, "it must be a positive finite number")
    return x


#: The largest integer a log field may hold: a dataset stores seeds and counts as int64.
MAX_INT = 2**63 - 1


def _nonneg_int(f: _Field, text: str, *, bounded: bool = True) -> int:
    if not re.fullmatch(r"[0-9]{1,19}", text):
        raise f.fail(text, "it must be a non-negative integer")
    if bounded and int(text) > MAX_INT:
        raise f.fail(text, f"it must be a non-negative integer of at most {MAX_INT} (int64)")
    return int(text)


def _bool(f: _Field, text: str) -> bool:
    if text not in ("true", "false"):
        raise f.fail(text, "it must be true or false")
    return text == "true"


def _json(f: _Field, text: str, kind: type) -> Any:
    if len(text) > 1 << 20:
        raise f.fail(text, "longer than 1 MiB")
    try:
        value = parse_json(text)
    except TooDeep as exc:
        raise f.fail(text, str(exc)) from None
    except ValueError:
        raise f.fail(text, "not JSON") from None
    if not isinstance(value, kind):
        raise f.fail(text, f"it must be a JSON {'object' if kind is dict else 'list'}")
    return value


def _names(f: _Field, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) and _NAME.match(v) for v in value):
        raise f.fail(json.dumps(value), "it must be a list of names (letters, digits, _ . -)")
    if len(set(value)) != len(value):
        raise f.fail(json.dumps(value), "a name appears twice")
    return tuple(value)


def _text(f: _Field, text: str) -> str:
    if len(text) > _TEXT_MAX or not text.isprintable():
        raise f.fail(text, f"it must be printable text of at most {_TEXT_MAX} characters")
    return text


def check_format(source: str, text: str | None) -> int:
    """The version number of a log format string; refuses a missing, foreign or newer format."""
    if text is None:
        raise InputFileError(f"{source}: session metadata lacks the field 'format' (the log format version)")
    m = _FORMAT.match(text)
    if not m:
        raise InputFileError(f"{source}: unknown log format {text!r}: this version of sensorimotor reads "
                             f"{LOG_FORMAT_NAME}/1 to {LOG_FORMAT!r}")
    version = int(m.group(1))
    if version > LOG_FORMAT_VERSION or version < 1:
        raise InputFileError(f"{source}: log format {text!r} is newer than this version of sensorimotor reads "
                             f"({LOG_FORMAT!r}); upgrade sensorimotor to read it")
    return version


@dataclass(frozen=True)
class SessionMeta:
    """The `session` record, written at the start of every session file.

    Attributes:
        kind: session kind (a registry key of the recorder's behaviours: "babble", "teach", "trajectory", ...).
        behaviour: the behaviour's label within its kind (e.g. the babbling strategy "rw").
        params: every parameter of the behaviour, gaze and tool (JSON object).
        arm: "left" / "right" the Nao arm the session is about, or None.
        robot: the robot whose effector the session follows ("nao", "puma").
        effector: the marker id of the session's effector (DESIGN §3).
        tool: whether the extension tool is on the left hand.
        seed: seed of the session's one random generator.
        fps: frames per simulated second; timestep: physics step (s).
        duration_requested: simulated seconds asked for (None when the behaviour decides, e.g. by cycles).
        package_version, mjcf_sha256 (64 hex of the MJCF attachment), wall_clock_start (ISO 8601).
        markers: marker ids of `/vision/markers`, in message order.
        joints: joint names of `/robot/joint_states`, in message order (every robot's, concatenated).
        robots: robot -> its joints (in `joints` order); every joint belongs to one robot.
        vision: the vision parameters and camera intrinsics (JSON object).
        format: the log format, ``sensorimotor-log/<version>``.
    """

    kind: str
    behaviour: str
    params: dict[str, Any]
    arm: str | None
    robot: str
    effector: str
    tool: bool
    seed: int
    fps: float
    timestep: float
    duration_requested: float | None
    package_version: str
    mjcf_sha256: str
    wall_clock_start: str
    markers: tuple[str, ...]
    joints: tuple[str, ...]
    robots: dict[str, tuple[str, ...]]
    vision: dict[str, Any] = field(default_factory=dict)
    format: str = LOG_FORMAT

    def encode(self) -> dict[str, str]:
        """The record as MCAP metadata (every value a string; JSON where structured)."""
        fps = int(self.fps) if float(self.fps).is_integer() else self.fps
        return {
            "kind": self.kind, "behaviour": self.behaviour, "params": json.dumps(self.params, sort_keys=True),
            "arm": self.arm or "", "robot": self.robot, "effector": self.effector,
            "tool": "true" if self.tool else "false", "seed": str(self.seed), "fps": str(fps),
            "timestep": repr(float(self.timestep)),
            "duration_requested": "" if self.duration_requested is None else repr(float(self.duration_requested)),
            "package_version": self.package_version, "mjcf_sha256": self.mjcf_sha256,
            "wall_clock_start": self.wall_clock_start, "markers": json.dumps(list(self.markers)),
            "joints": json.dumps(list(self.joints)),
            "robots": json.dumps({r: list(j) for r, j in self.robots.items()}),
            "vision": json.dumps(self.vision, sort_keys=True), "format": self.format,
        }

    def to_json(self) -> dict[str, Any]:
        """Typed values for reports (`inspect --json`)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out.update(markers=list(self.markers), joints=list(self.joints),
                   robots={r: list(j) for r, j in self.robots.items()})
        return out

    def joint_index(self, robot: str) -> list[int]:
        """Positions of `robot`'s joints in `joints`."""
        return [self.joints.index(j) for j in self.robots[robot]]

    @classmethod
    def decode(cls, record: Mapping[str, str], *, source: str) -> SessionMeta:
        """The record from a file, every field validated.

        Raises:
            InputFileError: a missing or invalid field, or a log format this version cannot read.
        """
        version = check_format(source, record.get("format"))
        f, kind = _get(source, record, "kind")
        if not _KIND.match(kind):
            raise f.fail(kind, "it must be 1 to 32 lowercase letters")
        f, behaviour = _get(source, record, "behaviour")
        if behaviour and not _LABEL.match(behaviour):
            raise f.fail(behaviour, "it must be a lowercase label (letters, digits, _ + -)")
        f, text = _get(source, record, "params")
        params = _json(f, text, dict) if text else {}
        f, arm = _get(source, record, "arm")
        if arm and arm not in ARMS:
            raise f.fail(arm, f"choose one of {', '.join(ARMS)} (or empty)")
        f, robot = _get(source, record, "robot")
        if not _NAME.match(robot):
            raise f.fail(robot, "it must be a name (letters, digits, _ . -)")
        f, text = _get(source, record, "markers")
        markers = _names(f, _json(f, text, list))
        f, effector = _get(source, record, "effector")
        if not _NAME.match(effector) or (markers and effector not in markers):
            raise f.fail(effector, f"it must be one of the markers ({', '.join(markers) or 'none'})")
        f, text = _get(source, record, "tool")
        tool = _bool(f, text)
        f, text = _get(source, record, "seed")
        seed = _nonneg_int(f, text, bounded=False)  # `seed_ok` states the seed's own bound
        if not seed_ok(seed):  # the recorder's own rule: what it writes, this reads
            raise f.fail(text, f"it must be an integer from 0 to {SEED_MAX}")
        f, text = _get(source, record, "fps")
        fps = _positive(f, text)
        f, text = _get(source, record, "timestep")
        timestep = _positive(f, text)
        f, text = _get(source, record, "duration_requested", required=False)
        duration = _positive(f, text) if text else None
        f, text = _get(source, record, "package_version", required=False)
        package_version = _text(f, text or "")
        f, sha = _get(source, record, "mjcf_sha256")
        if not _SHA256.match(sha):
            raise f.fail(sha, "it must be 64 lowercase hex digits")
        f, start = _get(source, record, "wall_clock_start", required=False)
        if start:
            try:
                _dt.datetime.fromisoformat(_text(f, start))
            except ValueError:
                raise f.fail(start, "not an ISO 8601 date and time") from None
        f, text = _get(source, record, "joints")
        joints = _names(f, _json(f, text, list))
        f, text = _get(source, record, "robots", required=version >= 2)
        if text is None:  # format 1: the session's one robot owns every joint
            robots = {robot: joints}
        else:
            raw = _json(f, text, dict)
            robots = {}
            for name, js in raw.items():
                if not isinstance(name, str) or not _NAME.match(name):
                    raise f.fail(text, f"robot name {name!r} is not a name")
                robots[name] = _names(f, js)
            owned = [j for js in robots.values() for j in js]
            if sorted(owned) != sorted(joints):
                raise f.fail(text, "the robots' joints must be exactly the session's joints, each once")
        f, text = _get(source, record, "vision", required=False)
        vision = _json(f, text, dict) if text else {}
        return cls(kind=kind, behaviour=behaviour, params=params, arm=arm or None, robot=robot, effector=effector,
                   tool=tool, seed=seed, fps=fps, timestep=timestep, duration_requested=duration,
                   package_version=package_version, mjcf_sha256=sha, wall_clock_start=start or "",
                   markers=markers, joints=joints, robots=robots, vision=vision, format=record["format"])


def known_robot_joints(meta: SessionMeta) -> dict[str, tuple[str, ...]]:
    """The session's robots that the project knows (`schemas.ROBOT_JOINTS`), with their joints."""
    return {r: js for r, js in meta.robots.items() if r in ROBOT_JOINTS}


@dataclass(frozen=True)
class SessionEnd:
    """The `session_end` record, written when a session finishes (also on Ctrl-C / SIGTERM).

    Attributes:
        interrupted: the session ended before its requested duration.
        frames: frames written; duration_recorded: frames / fps (s); detections: frames with the effector seen.
    """

    interrupted: bool
    frames: int
    duration_recorded: float
    detections: int

    def encode(self) -> dict[str, str]:
        return {"interrupted": "true" if self.interrupted else "false", "frames": str(self.frames),
                "duration_recorded": repr(float(self.duration_recorded)), "detections": str(self.detections)}

    def to_json(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def decode(cls, record: Mapping[str, str], *, source: str) -> SessionEnd:
        """The record from a file, every field validated (raises `InputFileError`)."""
        f, text = _get(source, record, "interrupted", record_name="session_end")
        interrupted = _bool(f, text)
        f, text = _get(source, record, "frames", record_name="session_end")
        frames = _nonneg_int(f, text)
        f, text = _get(source, record, "duration_recorded", record_name="session_end")
        try:
            duration = float(text)
        except ValueError:
            raise f.fail(text, "not a number") from None
        if not (math.isfinite(duration) and duration >= 0):
            raise f.fail(text, "it must be a non-negative finite number")
        f, text = _get(source, record, "detections", record_name="session_end")
        detections = _nonneg_int(f, text)
        return cls(interrupted, frames, duration, detections)
