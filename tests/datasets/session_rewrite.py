"""A session log written again with its messages replaced: the test helper the fast-path tests share."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from sensorimotor.recorder.log import schemas as S

#: (topic, log_time, data, publish_time, sequence)
Message = tuple[str, int, bytes, int, int]


def rewrite_session(src: Path, dst: Path, messages: Callable[[list[Message]], Iterable[Message]]) -> None:
    """`src` written again (zstd chunks of 16 KB, message indexes, valid CRCs, the session metadata first and its
    attachments) with its messages (file order) replaced by `messages(the old ones)`."""
    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        w = Writer(out, chunk_size=16 << 10, compression=CompressionType.ZSTD)
        w.start("", "test")
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        w.add_metadata(S.METADATA_SESSION, metadata.pop(S.METADATA_SESSION))
        for a in reader.iter_attachments():
            w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        schemas = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        by_topic = {c.topic: w.register_channel(c.topic, c.message_encoding, schemas.get(c.schema_id, 0), c.metadata)
                    for c in summary.channels.values()}
        old = [(channel.topic, message.log_time, message.data, message.publish_time, message.sequence)
               for _, channel, message in reader.iter_messages(log_time_order=False)]
        for topic, t, data, publish, seq in messages(old):
            w.add_message(by_topic[topic], t, data, publish, seq)
        for name, data in metadata.items():
            w.add_metadata(name, data)
        w.finish()
