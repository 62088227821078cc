"""Reading and validating session logs (MCAP, DESIGN §4) as a stream of records.

Damaged input is classified into one-line reasons (`InputFileError`). The reader never loads a whole file:
it walks the records in file order (`mcap.stream_reader.StreamReader`, one decompressed chunk at a time)
and checks every chunk's CRC, because a flipped byte inside a zstd chunk is otherwise skipped silently
(API_NOTES §2). In `recover` mode the records before the first damage are kept (the salvage pattern) and
the damage is reported in `LogStream.damage` instead of raised.
"""

from __future__ import annotations

import hashlib
import io
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
import zstandard as zstd
from mcap.data_stream import ReadDataStream
from mcap.records import Attachment, Channel, Chunk, Metadata, Schema
from mcap.stream_reader import CRCValidationError
from mcap_protobuf.decoder import DecoderFactory

from sensorimotor.errors import InputFileError
from sensorimotor.recorder import schemas as log

MCAP_MAGIC = log.MCAP_MAGIC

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
    log.check_mcap_file(path)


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

        Chunks are taken whole from the stream reader (`emit_chunks=True`), checked against their CRC and
        decompressed here; the records inside are walked with `struct.unpack_from`, and messages of the
        topics we do not need are skipped without building record objects (the reader's per-record
        Python objects were most of the conversion time).

        Raises:
            InputFileError: damage (corrupt chunk, cut record) when not in recover mode.
        """
        state = _Channels(self)
        with open(self.path, "rb") as f:
            records = _top_level_records(f)
            while True:
                try:
                    op, body = next(records)
                    inner = _chunk_records(body) if op == _OP_CHUNK else None
                    if inner is None:
                        rec = _RECORD_TYPES[op].read(ReadDataStream(io.BytesIO(body))) if op in _RECORD_TYPES \
                            else None
                except StopIteration:
                    return
                except CRCValidationError as exc:
                    self._damaged(f"corrupted data (CRC mismatch: {exc})")
                    return
                except (McapError, struct.error, EOFError, ValueError, OSError, zstd.ZstdError) as exc:
                    # zstd errors and cut records surface as ValueError/struct.error/EndOfFile.
                    self._damaged(f"damaged or truncated MCAP ({type(exc).__name__}: {exc})")
                    return
                if inner is None:
                    if op == _OP_MESSAGE:
                        self.messages_read += 1
                        channel_id, _, log_time = _MSG_HEAD.unpack_from(body, 0)
                        msg = state.decode(channel_id, log_time, body[22:])
                        if msg is False:
                            return
                        if msg is not None:
                            yield msg
                    elif rec is not None:
                        state.other(rec)
                    continue
                for item in _iter_inner(inner, state):
                    if item is False:
                        return
                    yield item  # type: ignore[misc]

    def _damaged(self, reason: str) -> None:
        if not self.recover:
            raise InputFileError(f"{self.path}: {reason}")
        self.damage = reason


class _Channels:
    """Schemas, channels and decoders seen so far in one stream."""

    def __init__(self, stream: LogStream) -> None:
        self.stream = stream
        self.factory = DecoderFactory()
        self.schemas: dict[int, Schema] = {}
        self.decoders: dict[int, Callable[[bytes], Any]] = {}
        self.topic: dict[int, str] = {}
        self.wanted = set(DECODED_TOPICS)

    def other(self, rec: Any) -> None:
        stream = self.stream
        if isinstance(rec, Schema):
            self.schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            if rec.id in self.topic:
                return  # channels are repeated in the summary
            self.topic[rec.id] = rec.topic
            schema = self.schemas.get(rec.schema_id)
            stream.topics[rec.topic] = schema.name if schema else ""
            expected = log.TOPIC_SCHEMAS.get(rec.topic)
            if expected is not None and stream.topics[rec.topic] != expected:
                raise InputFileError(f"{stream.path}: topic {rec.topic} has schema "
                                     f"{stream.topics[rec.topic]!r}, expected {expected!r}")
            if rec.topic in self.wanted:
                decoder = self.factory.decoder_for(rec.message_encoding, schema)
                if decoder is not None:
                    self.decoders[rec.id] = decoder
        elif isinstance(rec, Metadata):
            stream.metadata[rec.name] = dict(rec.metadata)
        elif isinstance(rec, Attachment):
            stream.attachments[rec.name] = bytes(rec.data)

    def decode(self, channel_id: int, log_time: int, data: bytes) -> LogMessage | None | bool:
        """The decoded message, None if not wanted, False if undecodable (damage recorded)."""
        decoder = self.decoders.get(channel_id)
        if decoder is None:
            return None
        try:
            return LogMessage(self.topic[channel_id], log_time, decoder(data))
        except Exception as exc:  # protobuf DecodeError and friends
            self.stream._damaged(f"message on {self.topic[channel_id]} at {log_time} ns cannot be decoded ({exc})")
            return False


_OP_CHUNK = 0x06
_OP_FOOTER = 0x02
_CHUNK_HEAD = struct.Struct("<QQQII")  # start time, end time, uncompressed size, crc, compression length


def _top_level_records(f: Any) -> Iterator[tuple[int, bytes]]:
    """(opcode, body) of each top-level record up to the footer; raises EOFError on a cut record.

    Our own loop rather than `StreamReader`: it skips message indexes and the summary without parsing
    them (they are rebuilt by nothing here, and parsing them cost as much as the messages).
    """
    if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise McapError("bad magic")
    while True:
        head = f.read(9)
        if len(head) < 9:
            raise EOFError("file ends inside a record header (no footer)")
        op, length = _U8_U64.unpack(head)
        if op == _OP_FOOTER or op in _SKIPPED:
            if op == _OP_FOOTER:
                return
            f.seek(length, 1)
            continue
        if length > 1 << 32:
            raise McapError(f"record length {length} exceeds the limit")
        body = f.read(length)
        if len(body) < length:
            raise EOFError("file ends inside a record (truncated)")
        yield op, body


def _chunk_records(body: bytes) -> bytes:
    """A chunk record's decompressed records, CRC-checked."""
    _, _, size, crc, clen = _CHUNK_HEAD.unpack_from(body, 0)
    compression = body[32:32 + clen].decode()
    (dlen,) = struct.unpack_from("<Q", body, 32 + clen)
    chunk = Chunk(compression=compression, data=body[40 + clen:40 + clen + dlen], message_end_time=0,
                  message_start_time=0, uncompressed_crc=crc, uncompressed_size=size)
    if chunk.compression == "zstd":
        data = zstd.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise InputFileError(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f"chunk decompressed to {len(data)} bytes, expected {chunk.uncompressed_size}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CRCValidationError(chunk.uncompressed_crc, zlib.crc32(data), chunk)
    return data


_OP_MESSAGE = 0x05
_RECORD_TYPES = {0x03: Schema, 0x04: Channel, 0x0C: Metadata, 0x09: Attachment}
#: Message index, chunk index, attachment/metadata index, statistics, summary offset, data end.
_SKIPPED = {0x07, 0x08, 0x0A, 0x0D, 0x0B, 0x0E, 0x0F}
_U8_U64 = struct.Struct("<BQ")
_MSG_HEAD = struct.Struct("<HIQ")  # channel id, sequence, log time (then publish time, data)


def _iter_inner(buf: bytes, state: _Channels) -> Iterator[LogMessage | bool]:
    """Walk the records of a decompressed chunk; yields wanted messages (False on undecodable damage)."""
    view = memoryview(buf)
    pos, end = 0, len(buf)
    head, msg_head, decoders = _U8_U64.unpack_from, _MSG_HEAD.unpack_from, state.decoders
    while pos < end:
        op, length = head(buf, pos)
        body = pos + 9
        pos = body + length
        if pos > end:
            raise ValueError("record runs past the end of its chunk")
        if op == _OP_MESSAGE:
            state.stream.messages_read += 1
            channel_id, _, log_time = msg_head(buf, body)
            if channel_id in decoders:
                msg = state.decode(channel_id, log_time, bytes(view[body + 22:pos]))
                if msg is False:
                    yield False
                    return
                yield msg  # type: ignore[misc]
        elif op in _RECORD_TYPES:
            state.other(_RECORD_TYPES[op].read(ReadDataStream(io.BytesIO(view[body:pos]))))
