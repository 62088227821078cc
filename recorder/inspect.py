"""`sensorimotor inspect`: what a session file holds, and how much of a damaged one can still be read."""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader

from sensorimotor.recorder import schemas as S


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


_TEXT_KEYS = frozenset({"mjcf_sha256", "wall_clock_start", "package_version"})


def _meta(record: dict[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in record.items():
        # Values are strings by MCAP's rules; numbers, booleans and JSON structures are given back typed.
        try:
            out[k] = v if k in _TEXT_KEYS else json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
    return out


def inspect_file(path: Path | str) -> InspectReport:
    """One linear read of every record, chunk CRCs checked: counts, metadata, detections, and where it stops.

    A summary alone is not trusted: its counts can be intact while a chunk before it is damaged.
    """
    path = S.check_mcap_file(path)
    return _scan(path, path.stat().st_size)


def _scan(path: Path, size: int) -> InspectReport:
    """Linear read up to the first damaged record: counts, metadata and effector detections."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    counts: Counter[int] = Counter()
    meta: dict[str, dict[str, str]] = {}
    first = last = None
    detections = 0
    effector = None
    error: Exception | None = None
    stopped_at = size
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Metadata):
                    meta[rec.name] = dict(rec.metadata)
                    effector = meta.get(S.METADATA_SESSION, {}).get("effector", effector)
                elif isinstance(rec, Message):
                    counts[rec.channel_id] += 1
                    first = rec.log_time if first is None else min(first, rec.log_time)
                    last = rec.log_time if last is None else max(last, rec.log_time)
                    ch = channels.get(rec.channel_id)
                    if ch is not None and ch.topic == S.TOPIC_MARKERS and effector:
                        msg = S.MarkerObservations.FromString(rec.data)
                        detections += any(m.detected for m in msg.markers if m.id == effector)
        except Exception as exc:  # noqa: BLE001 - any decoding error marks where the readable part ends
            error, stopped_at = exc, f.tell()
    if error is None:
        problem = None if S.METADATA_SESSION_END in meta else "no session_end record: the session did not finish"
    elif stopped_at < size:  # it failed inside the file: damage, not a missing tail
        reason = ("a chunk fails its CRC check" if isinstance(error, CRCValidationError)
                  else f"{type(error).__name__}: {error}")
        problem = f"damaged: {reason}; the data before it is readable"
    else:
        problem = ("unfinished: no summary and no session_end (the recorder was killed or did not finish); "
                   "the data up to the last flush is readable")
    duration = (last - first) / 1e9 if counts else 0.0
    topics = []
    for cid, ch in sorted(channels.items(), key=lambda kv: kv[1].topic):
        sch = schemas.get(ch.schema_id)
        topics.append(TopicInfo(ch.topic, sch.name if sch else "", ch.message_encoding, counts[cid],
                                counts[cid] / duration if duration else 0.0))
    report = InspectReport(str(path), size, problem is None, problem, duration, sum(counts.values()), topics,
                           _meta(meta.get(S.METADATA_SESSION, {})),
                           _meta(meta[S.METADATA_SESSION_END]) if S.METADATA_SESSION_END in meta else None)
    report.frames = next((t.count for t in topics if t.topic == S.TOPIC_JOINT_STATES), 0)
    report.detections = detections
    report.detection_rate = detections / (report.frames / float(report.session.get("fps", 25))) \
        if report.frames else 0.0
    return report
