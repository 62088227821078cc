"""`sensorimotor inspect`: what a session file holds, and how much of a damaged one can still be read."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from sensorimotor.errors import InputFileError
from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.log.log_reader import SessionReader, check_topics


@dataclass
class TopicInfo:
    topic: str
    schema: str
    encoding: str
    count: int
    rate_hz: float


@dataclass
class InspectReport:
    """Everything `inspect` prints (also as JSON with `--json`)."""

    path: str
    size: int
    complete: bool
    problem: str | None
    duration_s: float
    messages: int
    topics: list[TopicInfo] = field(default_factory=list)
    session: dict[str, Any] = field(default_factory=dict)
    session_end: dict[str, Any] | None = None
    frames: int = 0
    detections: int | None = None
    detection_rate: float | None = None  # effector detections per simulated second

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, sort_keys=True)


def inspect_file(path: Path | str) -> InspectReport:
    """One linear read of every record, chunk CRCs checked (the one reader): counts, metadata, detections,
    and where it stops.

    A summary alone is not trusted: its counts can be intact while a chunk before it is damaged. A file that
    lacks the session topics or the `session` record is reported incomplete, saying which.

    Raises:
        InputFileError: not an MCAP file, invalid session metadata, or a log format newer than this version.
    """
    reader = SessionReader(path, decode=(S.TOPIC_MARKERS,), recover=True)
    detections = 0
    effector = None
    for m in reader.messages():
        if effector is None and reader.session is not None:
            effector = reader.session.effector
        if effector and any(o.detected for o in m.msg.markers if o.id == effector):
            detections += 1
    problem = _problem(reader)
    first, last = reader.first_time, reader.last_time
    duration = (last - first) / 1e9 if first is not None and last is not None else 0.0
    topics = []
    for topic in sorted(set(reader.topics) | set(reader.counts)):
        n = reader.counts.get(topic, 0)
        topics.append(TopicInfo(topic, reader.topics.get(topic, ""), reader.encodings.get(topic, ""), n,
                                n / duration if duration else 0.0))
    session = reader.session
    report = InspectReport(str(reader.path), reader.size, problem is None, problem, duration,
                           sum(reader.counts.values()), topics, session.to_json() if session else {},
                           reader.session_end.to_json() if reader.session_end else None)
    report.frames = reader.counts.get(S.TOPIC_JOINT_STATES, 0)
    report.detections = detections
    fps = session.fps if session else 25.0
    report.detection_rate = detections / (report.frames / fps) if report.frames else 0.0
    return report


def _problem(reader: SessionReader) -> str | None:
    """Why the file is not a complete session (None when it is)."""
    if reader.damage is not None:
        if reader.damage_kind == "truncated":
            return ("unfinished: no summary and no session_end (the recorder was killed or did not finish); "
                    "the data up to the last flush is readable")
        reason = "a chunk fails its CRC check" if reader.damage_kind == "crc" else reader.damage
        return f"damaged: {reason}; the data before it is readable"
    try:
        check_topics(reader.path, reader.topics)
    except InputFileError as exc:
        return str(exc).removeprefix(f"{reader.path}: ")
    if reader.session is None:
        return f"not a sensorimotor session log (no {S.METADATA_SESSION!r} metadata record)"
    if reader.session_end is None:
        return "no session_end record: the session did not finish"
    return None
