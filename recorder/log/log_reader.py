"""The one reader of session files (DESIGN §3 "one read path"): `inspect`, `convert` and `replay` all read
MCAP through `SessionReader`; no other module of the project opens an MCAP reader.

One linear pass over the records in file order, one decompressed chunk at a time, every chunk's CRC checked
(a flipped byte inside a zstd chunk is otherwise skipped silently, API_NOTES §2). Messages of the topics asked
for are decoded; the others are counted and skipped without building record objects. Work is bounded for any
input (DESIGN §11): a record's declared length is checked against `ReadLimits.record_bytes` and the file size
before it is read, a chunk's declared uncompressed size against `ReadLimits.chunk_bytes` before it is inflated,
and inflation itself stops one byte past the declared size; a message's size is checked before it is decoded
(`ReadLimits.message_bytes`, and per frame at most one entry per marker or joint of the session record: an
empty protobuf entry costs 2 bytes on disk but an object in memory). The `session` and `session_end` records are
decoded and validated (`metadata.SessionMeta`, format version checked) as soon as they are seen.

Damage is one line (`InputFileError`) naming the file and the reason; with `recover=True` the records before
the first damage are kept and the reason is left in `SessionReader.damage` instead.

No MuJoCo, no Rerun here (`datasets/` and `replay/` import this module).
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Metadata, Schema
from mcap_protobuf.decoder import DecoderFactory

from sensorimotor.errors import InputFileError
from sensorimotor.paths import file_sha256  # noqa: F401 - the one file hash, re-exported for older imports
from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.log.bulk_walk import walk_batched
from sensorimotor.recorder.log.mcap_records import (  # noqa: F401 - LogMessage re-exported
    _CHUNK_HEAD, _FOOTER, _MSG_HEAD, _OP_CHUNK, _OP_FOOTER, _OP_MESSAGE, _RECORD_TYPES, _SKIPPED, _U8_U64, LogMessage,
    _Damage,
)
from sensorimotor.recorder.log.metadata import SessionEnd, SessionMeta


@dataclass(frozen=True)
class ReadLimits:
    """What one record may cost (bytes). Our recorder writes 4 MiB chunks and attachments of a few KB."""

    record_bytes: int = 256 << 20
    chunk_bytes: int = 128 << 20
    #: any decoded message (ours are a few KB: a frame of transforms, joints or markers)
    message_bytes: int = 4 << 20
    #: entries of a per-frame list when the session record does not say how many there are (yet)
    entries_without_metadata: int = 1024
    #: an embedded message definition (ROS 2 msgdef text, protobuf descriptor set): the standard ones are a few KB
    schema_bytes: int = 1 << 20


#: Wire bytes one entry of a per-frame list (a marker observation, a joint state) takes at most in a log of
#: ours: a name of at most 64 characters, eight doubles, two flags and the entry's own tag and length; the
#: rest of a message (timestamp, frame id, frame number) fits in the header allowance.
_ENTRY_BYTES = 256
_HEADER_BYTES = 4096


LIMITS = ReadLimits()

#: (channel, its schema, the session record or None, the channel's general decoder) -> None or an object whose
#: `decode(buf, starts, ends)` decodes a chunk's messages of that channel at once (uint8 buffer, intp payload
#: bounds), one result or None (decode it the general way) per message
BulkFactory = Callable[[Channel, Schema | None, SessionMeta | None, Callable[[bytes], Any] | None], Any]


def is_mcap(path: Path) -> bool:
    """Whether `path` is a readable file starting with the MCAP magic bytes."""
    try:
        with open(path, "rb") as f:
            return f.read(len(S.MCAP_MAGIC)) == S.MCAP_MAGIC
    except OSError:
        return False


def check_topics(source: Path | str, topics: dict[str, str]) -> None:
    """Raise InputFileError unless `topics` (topic -> schema name) are those of a session log."""
    missing = [t for t in S.REQUIRED_TOPICS if t not in topics]
    if missing:
        raise InputFileError(f"{source}: not a sensorimotor session log (missing topic(s) {', '.join(missing)})")
    for topic, schema in topics.items():
        expected = S.TOPIC_SCHEMAS.get(topic)
        if expected is not None and schema != expected:
            raise InputFileError(f"{source}: topic {topic} has schema {schema!r}, expected {expected!r}")


def read_summary_topics(path: Path, limits: ReadLimits = LIMITS) -> dict[str, str] | None:
    """topic -> schema name from the summary section, or None when the file has no footer (unfinished).

    Raises:
        InputFileError: a footer without a summary, or a damaged summary.
    """
    size = path.stat().st_size
    tail = len(S.MCAP_MAGIC) + _FOOTER.size
    with open(path, "rb") as f:
        if size < len(S.MCAP_MAGIC) + tail:
            return None
        f.seek(size - tail)
        end = f.read(tail)
        if end[-len(S.MCAP_MAGIC):] != S.MCAP_MAGIC or end[0] != _OP_FOOTER:
            return None
        _, length, summary_start, _, _ = _FOOTER.unpack_from(end, 0)
        footer_at = size - tail
        if length != 20:
            return None
        if summary_start == 0:
            raise InputFileError(f"{path}: MCAP without summary; pass --recover to convert it by a linear scan")
        if not len(S.MCAP_MAGIC) <= summary_start <= footer_at:
            raise InputFileError(f"{path}: damaged MCAP footer (summary offset {summary_start} outside the file)")
        f.seek(summary_start)
        buf = f.read(footer_at - summary_start)
    schemas: dict[int, str] = {}
    channels: list[Channel] = []
    pos = 0
    try:
        while pos < len(buf):
            op, n = _U8_U64.unpack_from(buf, pos)
            body, pos = pos + 9, pos + 9 + n
            if pos > len(buf) or n > limits.record_bytes:
                raise ValueError("a summary record runs past the footer")
            if op == 0x03:
                sch = Schema.read(ReadDataStream(io.BytesIO(buf[body:pos])))
                schemas[sch.id] = sch.name
            elif op == 0x04:
                channels.append(Channel.read(ReadDataStream(io.BytesIO(buf[body:pos]))))
    except (struct.error, ValueError, UnicodeDecodeError, McapError) as exc:
        raise InputFileError(f"{path}: damaged MCAP summary ({type(exc).__name__}: {exc})") from None
    return {ch.topic: schemas.get(ch.schema_id, "") for ch in channels}


class SessionReader:
    """Reads one session file in a single linear pass.

    Args:
        path: the MCAP file (checked: exists, not empty, MCAP magic).
        decode: topics whose messages `messages()` yields decoded; the others are only counted.
        recover: keep what comes before the first damage (`damage` says why it stopped) instead of raising.
        require_finished: refuse, before reading, a file without footer or without our topics
            (`unfinished_hint` is appended to that message, e.g. "pass --recover ...").
        limits: the bounds on records and inflated chunks.

    Attributes (filled while `messages()` runs):
        metadata: name -> raw {key: value} of every metadata record.
        session, session_end: the decoded `session` / `session_end` records (None until seen).
        attachments: name -> bytes.
        topics, encodings: topic -> schema name / message encoding of the channels seen.
        counts: topic -> messages read; first_time, last_time: log time range (ns) of the messages.
        damage, damage_kind: why reading stopped early (None when the file was read to its footer);
            kind is "truncated" (it ends inside a record or without footer), "crc", "limit" or "corrupt".
        finished: the footer was reached.
    """

    def __init__(self, path: Path | str, *, decode: Iterable[str] = (), recover: bool = False,
                 require_finished: bool = False, unfinished_hint: str = "", limits: ReadLimits = LIMITS,
                 foreign: bool = False, bulk: BulkFactory | None = None):
        #: a file not written by us (a ROS 2 bag, a Foxglove MCAP): our topics' schemas are not enforced and ROS 2
        #: CDR and JSON channels are decoded too (with the file's own embedded message definitions)
        self.foreign = foreign
        self.path = S.check_mcap_file(path)
        self.size = self.path.stat().st_size
        self.recover = recover
        self.limits = limits
        self.wanted = set(decode)
        self.metadata: dict[str, dict[str, str]] = {}
        self.session: SessionMeta | None = None
        self.session_end: SessionEnd | None = None
        self.attachments: dict[str, bytes] = {}
        self.topics: dict[str, str] = {}
        self.encodings: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        self.first_time: int | None = None
        self.last_time: int | None = None
        self.damage: str | None = None
        self.damage_kind: str | None = None
        self.finished = False
        self.messages_read = 0
        #: called with (name, data) for each attachment as it is read (before the messages that follow it)
        self.on_attachment: Callable[[str, bytes], None] | None = None
        self._factory = DecoderFactory()
        self._ros2: Any = None  # the ROS 2 decoder factory of a foreign file (its own: it caches by schema id)
        self._topic: dict[int, str] = {}
        self._decoders: dict[int, Callable[[bytes], Any]] = {}
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._per_channel: dict[int, list[int]] = {}  # channel id -> [count, first, last]
        #: (topic, session) -> a decoder of a chunk's messages of that topic at once, or None (see `bulk_walk`)
        self._bulk_factory = bulk
        self._bulk: dict[int, Any] = {}  # channel id -> its bulk decoder (None: none for this channel)
        #: with `bulk`: yield a topic's consecutive messages of one bulk batch as one `bulk_walk.BulkRun`
        self.bulk_runs = False
        #: with `bulk`: yield each stretch of bulk-decoded messages (any topics) as one `bulk_walk.BulkSegment`
        self.bulk_segments = False
        if require_finished:
            topics = read_summary_topics(self.path, limits)
            if topics is None:
                raise InputFileError(f"{self.path}: truncated or unfinished MCAP (no footer: the recorder was killed "
                                     f"or the file was cut){unfinished_hint}")
            check_topics(self.path, topics)

    # -- reading ------------------------------------------------------------------------------------
    def messages(self) -> Iterator[LogMessage]:
        """Yield the decoded messages of the `decode` topics in file (= simulated time) order.

        Raises:
            InputFileError: damage (corrupt chunk, cut record, a limit exceeded) unless `recover`; invalid
                session metadata or a newer log format, always.
        """
        try:
            with open(self.path, "rb") as f:
                yield from self._walk(f)
            self.finished = True
        except _Damage as d:
            if not self.recover:
                raise InputFileError(f"{self.path}: {d.reason}") from None
            self.damage, self.damage_kind = d.reason, d.kind
        finally:
            self._publish_counts()

    def decode_also(self, topic: str) -> None:
        """Decode `topic` too from here on (e.g. once the metadata shows the session needs it)."""
        self.wanted.add(topic)
        for ch in self._channels.values():
            if ch.topic == topic and ch.id not in self._decoders:
                self._add_decoder(ch)

    def _add_decoder(self, rec: Channel) -> None:
        schema = self._schemas.get(rec.schema_id)
        if schema is not None and len(schema.data) > self.limits.schema_bytes:
            raise _Damage("limit", f"the message definition of topic {rec.topic} ({schema.name}) is "
                                   f"{len(schema.data):,} bytes, over the limit of {self.limits.schema_bytes:,} bytes")
        if self.foreign:
            from sensorimotor.recorder.log.foreign_decode import decoder_for, ros2_factory

            if self._ros2 is None:
                self._ros2 = ros2_factory()
            try:
                decoder = decoder_for(rec.message_encoding, schema, self._factory, self._ros2)
            except Exception as exc:  # a malformed message definition
                raise _Damage("corrupt", f"the message definition of topic {rec.topic} "
                                         f"({schema.name if schema else 'no schema'}) cannot be read "
                                         f"({type(exc).__name__}: {str(exc)[:120]})") from None
            if decoder is not None:
                self._decoders[rec.id] = decoder
            return
        if rec.message_encoding == "json":  # a behaviour's own topic (`/attention/saliency`): the raw bytes, for
            self._decoders[rec.id] = bytes  # its reader to parse (bounded by `limits.message_bytes` here)
            return
        try:
            decoder = self._factory.decoder_for(rec.message_encoding, schema)
        except Exception as exc:  # a schema whose descriptor does not parse
            raise _Damage("corrupt", f"the schema of topic {rec.topic} cannot be read "
                                     f"({type(exc).__name__})") from None
        if decoder is not None:
            self._decoders[rec.id] = decoder

    def read_all(self) -> SessionReader:
        """Read the whole file (counts, metadata, damage) without keeping any message."""
        for _ in self.messages():
            pass
        return self

    def _publish_counts(self) -> None:
        counts: dict[str, int] = {}
        first = last = None
        for cid, (n, t0, t1) in self._per_channel.items():
            topic = self._topic.get(cid, f"<channel {cid}>")
            counts[topic] = counts.get(topic, 0) + n
            if n:
                first = t0 if first is None else min(first, t0)
                last = t1 if last is None else max(last, t1)
        self.counts, self.first_time, self.last_time = counts, first, last

    def _walk(self, f: Any) -> Iterator[LogMessage]:
        if self._bulk_factory is not None:
            yield from walk_batched(self, f)
            return
        for op, body, offset in self._top_level(f):
            if op == _OP_CHUNK:
                inner = self._inflate(body, offset)
                yield from self._walk_chunk(inner)
            elif op == _OP_MESSAGE:
                msg = self._message(body, 0, len(body))
                if msg is not None:
                    yield msg
            elif op in _RECORD_TYPES:
                self._record(op, body)

    def _top_level(self, f: Any, keep: tuple[int, ...] = ()) -> Iterator[tuple[int, bytes, int]]:
        """(opcode, body, offset) of each top-level record up to the footer (of the skipped kinds, those in
        `keep` only: e.g. the message indexes, for `bulk_walk`)."""
        if f.read(len(S.MCAP_MAGIC)) != S.MCAP_MAGIC:
            raise _Damage("corrupt", "not an MCAP file (bad magic bytes)")
        limit = self.limits.record_bytes
        while True:
            offset = f.tell()
            head = f.read(9)
            if not head:
                raise _Damage("truncated", "truncated or unfinished MCAP (the file ends without a footer)")
            if len(head) < 9:
                raise _Damage("truncated", "truncated or unfinished MCAP (the file ends inside a record header)")
            op, length = _U8_U64.unpack(head)
            if op == _OP_FOOTER:
                return
            if length > limit:
                raise _Damage("limit", f"record at offset {offset} declares {length} bytes, over the limit of "
                                       f"{limit} bytes")
            if length > self.size - offset - 9:
                raise _Damage("truncated", f"truncated or unfinished MCAP (a record at offset {offset} runs past "
                                           "the end of the file)")
            if op in _SKIPPED and op not in keep:
                f.seek(length, 1)
                continue
            yield op, f.read(length), offset

    def _inflate(self, body: bytes, offset: int) -> bytes:
        """A chunk's records, decompressed within the limits and CRC-checked."""
        try:
            _, _, size, crc, clen = _CHUNK_HEAD.unpack_from(body, 0)
            compression = body[32:32 + clen].decode()
            (dlen,) = struct.unpack_from("<Q", body, 32 + clen)
        except (struct.error, UnicodeDecodeError):
            raise _Damage("corrupt", f"damaged MCAP (chunk header at offset {offset} cannot be read)") from None
        data = body[40 + clen:40 + clen + dlen]
        limit = self.limits.chunk_bytes
        if size > limit:
            raise _Damage("limit", f"chunk at offset {offset} declares {size} bytes uncompressed, over the limit of "
                                   f"{limit} bytes")
        try:
            if compression == "zstd":
                out = _read_bounded(_zstd_reader(data), size + 1)
            elif compression == "lz4":
                import lz4.frame

                out = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
            elif compression == "":
                out = data
            else:
                raise _Damage("corrupt", f"unsupported chunk compression {compression!r}")
        except _Damage:
            raise
        except Exception as exc:  # zstd/lz4 errors on damaged data
            raise _Damage("corrupt", f"damaged or truncated MCAP (chunk at offset {offset} does not decompress: "
                                     f"{type(exc).__name__}: {exc})") from None
        if len(out) > size:
            raise _Damage("corrupt", f"damaged MCAP (chunk at offset {offset} inflates to more than {size} bytes, "
                                     f"it declares {size})")
        if len(out) < size:
            raise _Damage("corrupt", f"damaged MCAP (chunk at offset {offset} inflates to {len(out)} bytes, "
                                     f"it declares {size})")
        if crc and zlib.crc32(out) != crc:
            raise _Damage("crc", f"corrupted data (CRC mismatch in the chunk at offset {offset})")
        return out

    def _walk_chunk(self, buf: bytes) -> Iterator[LogMessage]:
        pos, end = 0, len(buf)
        head, per_channel, decoders = _U8_U64.unpack_from, self._per_channel, self._decoders
        msg_head = _MSG_HEAD.unpack_from
        view = memoryview(buf)
        while pos < end:
            if pos + 9 > end:
                raise _Damage("corrupt", "damaged MCAP (a record header runs past the end of its chunk)")
            op, length = head(buf, pos)
            body = pos + 9
            pos = body + length
            if pos > end:
                raise _Damage("corrupt", "damaged MCAP (a record runs past the end of its chunk)")
            if op == _OP_MESSAGE:
                # The hot path: most messages are counted and skipped without any object built.
                if length < 22:
                    raise _Damage("corrupt", "damaged MCAP (a message record is too short)")
                self.messages_read += 1
                channel_id, _, log_time = msg_head(buf, body)
                c = per_channel.get(channel_id)
                if c is None:
                    per_channel[channel_id] = [1, log_time, log_time]
                else:
                    c[0] += 1
                    if log_time > c[2]:
                        c[2] = log_time
                    elif log_time < c[1]:
                        c[1] = log_time
                if channel_id in decoders:
                    yield self._decode(channel_id, log_time, view[body + 22:pos])
            elif op in _RECORD_TYPES:
                self._record(op, view[body:pos])

    def _message(self, body: bytes, start: int, end: int) -> LogMessage | None:
        """A top-level (unchunked) message."""
        if end - start < 22:
            raise _Damage("corrupt", "damaged MCAP (a message record is too short)")
        self.messages_read += 1
        channel_id, _, log_time = _MSG_HEAD.unpack_from(body, start)
        c = self._per_channel.setdefault(channel_id, [0, log_time, log_time])
        c[0] += 1
        c[1], c[2] = min(c[1], log_time), max(c[2], log_time)
        if channel_id in self._decoders:
            return self._decode(channel_id, log_time, bytes(body[start + 22:end]))
        return None

    def _entries(self, topic: str) -> tuple[int, str] | None:
        """How many entries a message of `topic` may hold per frame, and of what (None: not a per-frame list)."""
        meta = self.session
        if topic == S.TOPIC_MARKERS:
            n = len(meta.markers) if meta is not None else 0
            return (n, "markers") if n else (self.limits.entries_without_metadata, "entries")
        if topic in (S.TOPIC_JOINT_STATES, S.TOPIC_JOINT_COMMAND):
            n = len(meta.joints) if meta is not None else 0
            return (n, "joints") if n else (self.limits.entries_without_metadata, "entries")
        return None

    def _limit(self, topic: str) -> tuple[int, tuple[int, str] | None]:
        """The size bound of a message of `topic` (bytes) and its per-frame entries (see `_entries`)."""
        entries = self._entries(topic)
        limit = self.limits.message_bytes
        if entries is not None:
            limit = min(limit, _HEADER_BYTES + _ENTRY_BYTES * entries[0])
        return limit, entries

    def _decode(self, channel_id: int, log_time: int, data: bytes | memoryview) -> LogMessage:
        """Decode one message, its size bounded first: protobuf builds an object per entry of a repeated field,
        and an empty entry costs 2 bytes on disk, so a small file could otherwise cost gigabytes (DESIGN §11)."""
        topic = self._topic[channel_id]
        limit, entries = self._limit(topic)
        if len(data) > limit:
            what = f" (a frame holds at most {entries[0]} {entries[1]})" if entries is not None else ""
            raise _Damage("limit", f"message on {topic} at {log_time} ns is {len(data):,} bytes, over the limit of "
                                   f"{limit:,} bytes{what}")
        try:
            msg = self._decoders[channel_id](bytes(data))
        except Exception as exc:  # protobuf DecodeError and friends
            raise _Damage("corrupt", f"message on {topic} at {log_time} ns cannot be decoded ({exc})") from None
        if topic == S.TOPIC_MARKERS and entries is not None and len(msg.markers) > entries[0]:
            raise _Damage("corrupt", f"message on {topic} at {log_time} ns holds {len(msg.markers):,} marker "
                                     f"observations, more than the session's {entries[0]} {entries[1]}")
        return LogMessage(topic, log_time, msg)

    def _record(self, op: int, body: Any) -> None:
        try:
            rec = _RECORD_TYPES[op].read(ReadDataStream(io.BytesIO(body)))
        except (struct.error, ValueError, UnicodeDecodeError, McapError, EOFError) as exc:
            raise _Damage("corrupt", f"damaged MCAP ({_RECORD_TYPES[op].__name__} record cannot be read: "
                                     f"{type(exc).__name__})") from None
        if isinstance(rec, Schema):
            self._schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            if rec.id in self._topic:
                return  # channels are repeated in the summary
            self._topic[rec.id] = rec.topic
            self._channels[rec.id] = rec
            schema = self._schemas.get(rec.schema_id)
            name = schema.name if schema else ""
            self.topics[rec.topic] = name
            self.encodings[rec.topic] = rec.message_encoding
            expected = None if self.foreign else S.TOPIC_SCHEMAS.get(rec.topic)
            if expected is not None and name != expected:
                raise InputFileError(f"{self.path}: topic {rec.topic} has schema {name!r}, expected {expected!r}")
            if rec.topic in self.wanted:
                self._add_decoder(rec)
        elif isinstance(rec, Metadata):
            if rec.name in self.metadata:
                return  # repeated in the summary? (not by our writer) the first one counts
            self.metadata[rec.name] = dict(rec.metadata)
            if rec.name == S.METADATA_SESSION:
                self.session = SessionMeta.decode(rec.metadata, source=str(self.path))
            elif rec.name == S.METADATA_SESSION_END:
                self.session_end = SessionEnd.decode(rec.metadata, source=str(self.path))
        elif isinstance(rec, Attachment):
            self.attachments[rec.name] = bytes(rec.data)
            if self.on_attachment is not None:
                self.on_attachment(rec.name, self.attachments[rec.name])


def _zstd_reader(data: bytes) -> Any:
    import zstandard

    return zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data), read_across_frames=True)


def _read_bounded(reader: Any, n: int) -> bytes:
    """At most `n` bytes from a decompressing stream: memory stays bounded whatever the frame claims."""
    parts, got = [], 0
    with reader:
        while got < n:
            block = reader.read(min(n - got, 1 << 22))
            if not block:
                break
            parts.append(block)
            got += len(block)
    return b"".join(parts)


def open_session(path: Path | str, *, decode: Iterable[str] = (), recover: bool = False,
                 hint: str = "", bulk: BulkFactory | None = None) -> SessionReader:
    """A reader of a session file; unless `recover`, an unfinished or foreign file is refused first."""
    return SessionReader(path, decode=decode, recover=recover, require_finished=not recover, unfinished_hint=hint,
                         bulk=bulk)


# -- segments -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Segment:
    """A labelled segment: frames `start`..`end` (end exclusive) of one action on one target."""

    index: int
    start: int
    end: int
    action: str | None
    target: str | None
    episode: int | None


class SegmentTracker:
    """Rebuilds labelled segments from `/session/events`, one way for every reader.

    One segment is open at a time: a "start" closes the open one at its own frame; an "end" closes the open
    one at the end event's frame; a segment still open at the end runs to the session's last frame.
    """

    def __init__(self) -> None:
        self.segments: list[Segment] = []
        self._open: tuple[int, int, str | None, str | None, int] | None = None  # index, start, labels

    def event(self, ev: Any) -> None:
        """Take a `SegmentEvent` (logged at its frame's time, before that frame is written)."""
        frame = int(ev.frame)
        if ev.event == "start":
            self._close(frame)
            self._open = (len(self.segments), frame, ev.action or None, ev.target or None, int(ev.episode))
        elif ev.event == "end":
            self._close(frame)

    def _close(self, frame: int) -> None:
        if self._open is not None:
            index, start, action, target, episode = self._open
            self.segments.append(Segment(index, start, max(frame, start), action, target, episode))
            self._open = None

    @property
    def label(self) -> tuple[int | None, str | None, str | None, int | None]:
        """(segment index, action, target, episode) of the frames now being read; Nones outside segments."""
        if self._open is None:
            return None, None, None, None
        index, _, action, target, episode = self._open
        return index, action, target, episode

    def finish(self, n_frames: int) -> list[Segment]:
        """Every segment, the open one closed at `n_frames`."""
        self._close(n_frames)
        return list(self.segments)
