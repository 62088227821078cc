"""MCAP record layout (the spec's opcodes and fixed headers) and what the readers yield and raise, shared by
`log_reader` and `bulk_walk`."""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

from mcap.records import Attachment, Channel, Metadata, Schema


class _Damage(Exception):
    """Where the readable part of a file ends: `kind` is "truncated", "crc", "limit" or "corrupt"."""

    def __init__(self, kind: str, reason: str):
        super().__init__(reason)
        self.kind, self.reason = kind, reason


@dataclass
class LogMessage:
    """A decoded message of one of the topics a `SessionReader` was asked to decode."""

    topic: str
    log_time: int  # ns from the session start
    msg: Any  # the protobuf message


# -- record layout (MCAP spec) ------------------------------------------------------------------------
_OP_FOOTER, _OP_MESSAGE, _OP_CHUNK = 0x02, 0x05, 0x06
_RECORD_TYPES = {0x03: Schema, 0x04: Channel, 0x0C: Metadata, 0x09: Attachment}
#: Message index, chunk index, attachment/metadata index, statistics, summary offset, data end: not needed.
_SKIPPED = {0x07, 0x08, 0x0A, 0x0D, 0x0B, 0x0E, 0x0F}
_U8_U64 = struct.Struct("<BQ")
_MSG_HEAD = struct.Struct("<HIQ")  # channel id, sequence, log time (then publish time, data)
_CHUNK_HEAD = struct.Struct("<QQQII")  # start time, end time, uncompressed size, crc, compression length
_FOOTER = struct.Struct("<BQQQI")  # opcode, length (20), summary start, summary offset start, summary crc
