"""Where a chunk's records are, found with numpy from the chunk's message indexes instead of a Python step per
record (`bulk_walk._walk_bulk`'s first pass).

An MCAP writer follows each chunk with one message index per channel: the (log time, offset) of each of that
channel's message records in the chunk's uncompressed records (MCAP spec, "Message Index"; `mcap`'s writer,
rosbag2's and ours write them). Those offsets come from the file, so they are hints only. They are used only if,
sorted, each one points at a message record (opcode 0x05, length ≥ 22, inside the chunk) and the records between
one's end and the next one's start (schemas, channels, messages the index left out) walk, one by one, to exactly
that start, and the last one ends at the chunk's end. The records found are then exactly those a walk from the
chunk's first byte finds. Anything else (no index, an offset off a record boundary, a record past the chunk's
end, a short message) gives None: the caller walks the chunk record by record, which refuses damage at the same
record as before. Nothing here has side effects.
"""

from __future__ import annotations

import struct

import numpy as np

from sensorimotor.recorder.log.mcap_records import _OP_MESSAGE, _RECORD_TYPES

OP_MESSAGE_INDEX = 0x07
#: the smallest message record: opcode, length, channel id, sequence, log time, publish time
_MIN_MESSAGE = 9 + 22
_INDEX_HEAD = struct.Struct("<HI")  # channel id, byte length of the (log time, offset) pairs
_HEAD = struct.Struct("<BQ")


def index_offsets(bodies: list[bytes], length: int) -> np.ndarray | None:
    """The message record offsets that a chunk's message index bodies give (sorted, unique, int64, each
    < `length` − 30), or None when they cannot serve as hints (none, malformed, more entries than a chunk of
    `length` bytes can hold: never more work than the chunk's size bounds)."""
    parts = []
    total = 0
    for body in bodies:
        if len(body) < _INDEX_HEAD.size:
            return None
        _, n = _INDEX_HEAD.unpack_from(body, 0)
        if n % 16 or _INDEX_HEAD.size + n != len(body):
            return None
        total += n // 16
        if total > length // _MIN_MESSAGE + 1:
            return None
        parts.append(np.frombuffer(body, "<u8", count=n // 8, offset=_INDEX_HEAD.size)[1::2])
    if not total:
        return None
    off = distinct(np.concatenate(parts))
    if int(off[-1]) > length - _MIN_MESSAGE:
        return None
    return off.astype(np.int64)


def distinct(a: np.ndarray) -> np.ndarray:
    """The sorted distinct values of `a` (as `np.unique`, whose hashing costs ~20x a sort on these arrays)."""
    a = np.sort(a)
    if len(a) > 1:
        a = a[np.concatenate(([True], a[1:] != a[:-1]))]
    return a


def gather(buf: np.ndarray, at: np.ndarray, width: int) -> np.ndarray:
    """(n, width) uint8: the `width` bytes of `buf` (uint8, 1-d) from each offset in `at` (an offset past
    `len(buf) - width` raises IndexError). One memcpy per row: `buf` is viewed as overlapping `width`-byte
    items, one at each byte, and indexed (≈ 10× a byte-wise fancy index or a join of slices)."""
    if width == 0 or not len(at):
        return np.zeros((len(at), width), np.uint8)
    items = np.ndarray((max(len(buf) - width + 1, 0),), np.dtype((np.void, width)), buf, 0, (1,))
    return items[at].view(np.uint8).reshape(-1, width)


def u64(cols: np.ndarray) -> np.ndarray:
    """(n,) uint64 of (n, 8) little-endian bytes."""
    return np.ascontiguousarray(cols).view("<u8")[:, 0]


def scan_chunk(buf: np.ndarray, start: int, end: int, hints: np.ndarray | None
               ) -> tuple[np.ndarray, list[tuple[int, int, int]]] | None:
    """The records of the chunk `buf[start:end]` from its index `hints` (offsets relative to `start`).

    Returns:
        (message record offsets (m,) int64 into `buf`, sorted; the other records in file order as
        (opcode, body start, body end) into `buf`), or None: walk the chunk record by record.
    """
    if hints is None or not len(hints):
        return None
    off = hints + start
    if int(off[-1]) + _MIN_MESSAGE > end or (buf[off] != _OP_MESSAGE).any():
        return None
    lens = u64(gather(buf, off + 1, 8))
    if (lens < 22).any() or (lens > np.uint64(end) - off.astype(np.uint64) - np.uint64(9)).any():
        return None
    nxt = off + 9 + lens.astype(np.int64)
    breaks = np.flatnonzero(nxt[:-1] != off[1:]).tolist()
    gaps = [(start, int(off[0]))] + [(int(nxt[b]), int(off[b + 1])) for b in breaks] + [(int(nxt[-1]), end)]
    extra: list[int] = []
    others: list[tuple[int, int, int]] = []
    data = buf.data
    for a, b in gaps:  # the records the index does not name, walked one by one: they must end at `b` exactly
        pos = a
        while pos < b:
            if pos + 9 > b:
                return None
            op, length = _HEAD.unpack_from(data, pos)
            if length > b - pos - 9:
                return None
            if op == _OP_MESSAGE:
                if length < 22:
                    return None
                extra.append(pos)
            elif op in _RECORD_TYPES:
                others.append((op, pos + 9, pos + 9 + length))
            pos += 9 + length
        if pos != b:  # b < a: the index's records overlap
            return None
    if extra:
        off = np.sort(np.concatenate([off, np.array(extra, np.int64)]))
    return off, others
