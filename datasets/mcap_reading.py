"""Reading and validating session logs (MCAP, DESIGN §4) as a stream of records.

Damaged input is classified into one-line reasons (`InputFileError`). The reader never loads a whole file:
it walks the records in file order (`mcap.stream_reader.StreamReader`, one decompressed chunk at a time)
and checks every chunk's CRC, because a flipped byte inside a zstd chunk is otherwise skipped silently
(API_NOTES §2). In `recover` mode the records before the first damage are kept (the salvage pattern) and
the damage is reported in `LogStream.damage` instead of raised.
"""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader
from mcap_protobuf.decoder import DecoderFactory

from sensorimotor.errors import InputFileError
from sensorimotor.recorder import schemas as log

MCAP_MAGIC = b"\x89MCAP0\r\n"

#: The topics the converter decodes; the others (/tf, poses, images, logs) are skipped undecoded.
DECODED_TOPICS = (log.TOPIC_JOINT_STATES, log.TOPIC_JOINT_COMMAND, log.TOPIC_MARKERS, log.TOPIC_EVENTS)
#: Topics a file must have to be one of our session logs.
REQUIRED_TOPICS = (log.TOPIC_JOINT_STATES, log.TOPIC_MARKERS)


def file_sha256(path: Path, block: int = 1 << 20) -> str:
    """Hex sha256 of a file's content, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(block):
            h.update(chunk)
    return h.hexdigest()


def check_basic(path: Path) -> None:
    """Fail early on a missing, empty or non-MCAP file.

    Raises:
        InputFileError: with the reason.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such file")
    size = path.stat().st_size
    if size == 0:
        raise InputFileError(f"{path}: empty file (0 bytes)")
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise InputFileError(f"{path}: not an MCAP file (bad magic bytes)")


def check_complete(path: Path) -> dict[str, str]:
    """Check that the file is finished (footer and summary readable) and holds our schemas.

    Returns:
        topic -> schema name of the file's channels.

    Raises:
        InputFileError: truncated/unfinished, or foreign schemas.
    """
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except (McapError, struct.error, ValueError, EOFError) as exc:
        raise InputFileError(f"{path}: truncated or unfinished MCAP (no readable footer/summary: "
                             f"{type(exc).__name__}); pass --recover to convert the readable part") from exc
    if summary is None:
        raise InputFileError(f"{path}: MCAP without summary; pass --recover to convert it by a linear scan")
    topics = {ch.topic: summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else ""
              for ch in summary.channels.values()}
    check_topics(path, topics)
    return topics


def check_topics(path: Path, topics: dict[str, str]) -> None:
    """Raise InputFileError unless `topics` (topic -> schema name) are those of a session log."""
    missing = [t for t in REQUIRED_TOPICS if t not in topics]
    if missing:
        raise InputFileError(f"{path}: not a sensorimotor session log (missing topic(s) {', '.join(missing)})")
    for topic, schema in topics.items():
        expected = log.TOPIC_SCHEMAS.get(topic)
        if expected is not None and schema != expected:
            raise InputFileError(f"{path}: topic {topic} has schema {schema!r}, expected {expected!r}")


@dataclass
class LogMessage:
    """A decoded message of one of the `DECODED_TOPICS`."""

    topic: str
    log_time: int  # ns from the session start
    msg: Any  # the protobuf message


@dataclass
class LogStream:
    """Iterate a session log's records in file order: metadata and attachments into attributes, decoded
    messages out of `messages()`.

    Attributes:
        metadata: name -> {key: str value} of the metadata records seen so far.
        attachments: name -> bytes.
        damage: the reason the stream stopped early in recover mode (None when the file was read whole).
        messages_read: number of messages (all topics) read before any damage.
    """

    path: Path
    recover: bool = False
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    topics: dict[str, str] = field(default_factory=dict)
    damage: str | None = None
    messages_read: int = 0

    def messages(self) -> Iterator[LogMessage]:
        """Yield the decoded messages of the `DECODED_TOPICS` in file (= simulated time) order.

        Raises:
            InputFileError: damage (corrupt chunk, cut record) when not in recover mode.
        """
        factory = DecoderFactory()
        schemas: dict[int, Schema] = {}
        decoders: dict[int, Callable[[bytes], Any] | None] = {}
        channel_topic: dict[int, str] = {}
        wanted = set(DECODED_TOPICS)
        with open(self.path, "rb") as f:
            records = StreamReader(f, validate_crcs=True).records
            while True:
                try:
                    rec = next(records)
                except StopIteration:
                    return
                except CRCValidationError as exc:
                    self._damaged(f"corrupted data (CRC mismatch: {exc})")
                    return
                except (McapError, struct.error, EOFError, ValueError, OSError) as exc:
                    # zstd errors and cut records surface as ValueError/struct.error/EndOfFile.
                    self._damaged(f"damaged or truncated MCAP ({type(exc).__name__}: {exc})")
                    return
                if isinstance(rec, Message):
                    self.messages_read += 1
                    topic = channel_topic.get(rec.channel_id)
                    if topic is None or topic not in wanted:
                        continue
                    decoder = decoders.get(rec.channel_id)
                    if decoder is None:
                        continue
                    try:
                        msg = decoder(rec.data)
                    except Exception as exc:  # protobuf DecodeError and friends
                        self._damaged(f"message on {topic} at {rec.log_time} ns cannot be decoded ({exc})")
                        return
                    yield LogMessage(topic, rec.log_time, msg)
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    if rec.id in channel_topic:
                        continue  # channels are repeated in the summary
                    channel_topic[rec.id] = rec.topic
                    schema = schemas.get(rec.schema_id)
                    self.topics[rec.topic] = schema.name if schema else ""
                    expected = log.TOPIC_SCHEMAS.get(rec.topic)
                    if expected is not None and self.topics[rec.topic] != expected:
                        raise InputFileError(f"{self.path}: topic {rec.topic} has schema "
                                             f"{self.topics[rec.topic]!r}, expected {expected!r}")
                    decoders[rec.id] = (factory.decoder_for(rec.message_encoding, schema)
                                        if rec.topic in wanted else None)
                elif isinstance(rec, Metadata):
                    self.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment):
                    self.attachments[rec.name] = bytes(rec.data)

    def _damaged(self, reason: str) -> None:
        if not self.recover:
            raise InputFileError(f"{self.path}: {reason}")
        self.damage = reason
