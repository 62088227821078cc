"""The bulk walk of `SessionReader` (`log_reader`): chunks walked together and the messages of channels that have
a bulk decoder decoded at once (`SessionReader(bulk=...)`: `datasets.fast_decode` for our messages,
`datasets.cdr_bulk` for ROS 2 bags).

The same records are read, counted, bounded and refused as in `SessionReader._walk_chunk`, at the same message:
a message the bulk decoder leaves (None) is decoded the general way in file order, and damage found while
reading a batch is raised after the messages before it have been yielded. No MuJoCo, no Rerun here.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from typing import Any

from sensorimotor.recorder.log.mcap_records import _OP_CHUNK, _OP_MESSAGE, _RECORD_TYPES, _U8_U64, LogMessage, _Damage
from sensorimotor.recorder.log.read_ahead import read_ahead
from sensorimotor.recorder.log.record_scan import OP_MESSAGE_INDEX, distinct, gather, index_offsets, scan_chunk, u64

#: a `log_reader.SessionReader` (not imported: it imports this module)
SessionReader = Any

#: Inflated chunk bytes walked together (memory stays bounded by it): our recorder flushes a chunk every
#: simulated second, too few messages for numpy to pay.
_BULK_BYTES = 4 << 20
#: message indexes kept per chunk (one per channel in it): a file's thousands of tiny index records cost no memory
_INDEXES_PER_CHUNK = 4096
_REC_MESSAGE = struct.Struct("<BQHIQ")  # a message record's opcode, length, channel id, sequence, log time


def walk_batched(reader: SessionReader, f: Any) -> Iterator[LogMessage]:
    """`_walk` with the inflated chunks gathered up to `_BULK_BYTES` and walked together (`_walk_bulk`): our
    recorder flushes a chunk every simulated second, too few messages for numpy to pay. Each chunk's message
    indexes (the records after it) go with it (`record_scan`: where its records are). Any other record first
    walks what is gathered, so records keep their order; damage is raised after the messages before it have
    been yielded."""
    pending: list[bytes] = []
    indexes: list[list[bytes]] = []
    size = 0
    # A foreign file's chunks (a bag: large chunks, many of them) are read and inflated on a worker thread
    # while the ones before are decoded (`read_ahead`); ours, one a second, the plain way.
    ahead = reader.foreign
    records = read_ahead(reader, f, (OP_MESSAGE_INDEX,)) if ahead else reader._top_level(f, (OP_MESSAGE_INDEX,))
    try:
        for op, body, offset in records:
            if op == OP_MESSAGE_INDEX:  # one per channel of the chunk; past the bound, hints are partial (still exact)
                if pending and len(indexes[-1]) < _INDEXES_PER_CHUNK:
                    indexes[-1].append(body)
                continue
            if pending and (op != _OP_CHUNK or size >= _BULK_BYTES):  # after the last chunk's indexes
                batch, idx, pending, indexes, size = pending, indexes, [], [], 0
                yield from _walk_bulk(reader, batch, idx)
            if op == _OP_CHUNK:
                pending.append(body if ahead else reader._inflate(body, offset))
                indexes.append([])
                size += len(pending[-1])
            elif op == _OP_MESSAGE:
                msg = reader._message(body, 0, len(body))
                if msg is not None:
                    yield msg
            elif op in _RECORD_TYPES:
                reader._record(op, body)
    except _Damage:
        batch, idx, pending = pending, indexes, []
        if batch:
            yield from _walk_bulk(reader, batch, idx)
        raise
    finally:
        if ahead:
            records.close()  # the worker stops before the file is closed
    if pending:
        yield from _walk_bulk(reader, pending, indexes)


def _walk_records(reader: SessionReader, buf: bytes, pos: int, end: int, seen: tuple[list[int], list[int]],
                  todo: tuple[list[int], ...]) -> None:
    """`_walk_chunk`'s record walk of `buf[pos:end]`, one Python step per record (a chunk whose message
    indexes cannot be used): messages noted in `seen` (channel, log time) and, if decoded, in `todo`
    (channel, log time, payload start, end); other records read. Raises `_Damage` where `_walk_chunk` does."""
    head, rec, decoders = _U8_U64.unpack_from, _REC_MESSAGE.unpack_from, reader._decoders
    seen_c, seen_t = seen
    todo_c, todo_t, todo_a, todo_b = todo
    while pos < end:
        if pos + 23 <= end:  # opcode, length and (if a message) channel, sequence, log time at once
            op, length, channel_id, _, log_time = rec(buf, pos)
        elif pos + 9 <= end:
            op, length = head(buf, pos)
        else:
            raise _Damage("corrupt", "damaged MCAP (a record header runs past the end of its chunk)")
        body = pos + 9
        pos = body + length
        if pos > end:
            raise _Damage("corrupt", "damaged MCAP (a record runs past the end of its chunk)")
        if op == _OP_MESSAGE:
            if length < 22:
                raise _Damage("corrupt", "damaged MCAP (a message record is too short)")
            seen_c.append(channel_id)
            seen_t.append(log_time)
            if channel_id in decoders:
                todo_c.append(channel_id)
                todo_t.append(log_time)
                todo_a.append(body + 22)
                todo_b.append(pos)
        elif op in _RECORD_TYPES:
            reader._record(op, memoryview(buf)[body:pos])


def _scanned(reader: SessionReader, arr: Any, view: memoryview, offs: Any, others: list[tuple[int, int, int]]
             ) -> tuple[tuple[Any, ...], _Damage | None]:
    """What `_walk_records` notes for a chunk whose records `record_scan.scan_chunk` found (message record
    offsets `offs`, the other records in order), with numpy: ((channel, log time) of every message, (channel,
    log time, payload start, end) of those to decode), and the damage a record raised (the messages after it
    left out, as `_walk_records` stops there). A message is decoded if its channel had a decoder when it came
    (a channel record in the chunk may add one)."""
    import numpy as np

    hdr = gather(arr, offs, 23)  # opcode, length, channel id, sequence, log time
    lens = u64(hdr[:, 1:9]).astype(np.int64)
    cids = np.ascontiguousarray(hdr[:, 9:11]).view("<u2")[:, 0].astype(np.int64)
    times = u64(hdr[:, 15:23])
    take = np.zeros(len(offs), bool)
    damage, done, cut = None, 0, len(offs)

    def mark(upto: int) -> None:
        if upto > done and reader._decoders:
            take[done:upto] = np.isin(cids[done:upto], np.fromiter(reader._decoders, np.int64))

    for op, body, stop in others:
        k = int(np.searchsorted(offs, body - 9))  # the messages before this record
        mark(k)
        done = max(done, k)
        try:
            reader._record(op, view[body:stop])
        except _Damage as d:
            damage, cut = d, k
            break
    mark(cut)
    cids, times, take = cids[:cut], times[:cut], take[:cut]
    a = offs[:cut] + 31
    return (cids, times), (cids[take], times[take], a[take], a[take] - 22 + lens[:cut][take]), damage


def _tiled(np: Any, arr: Any, sizes: list[int], indexes: list[list[bytes] | None]) -> tuple[Any, ...]:
    """The message records of chunks (inflated one after the other in `arr`, `sizes` bytes each) located from
    their message indexes at once, for each chunk whose indexes alone tile it from its first byte to its last
    with message records of at least 22 bytes (the walk from its first byte then finds exactly those: what
    `record_scan.scan_chunk` finds, without a numpy pass per chunk; our recorder's chunks, one a second, are
    small). Nothing else is trusted from an index: the other chunks go to `scan_chunk` or the record walk.

    Returns (good (K,) bool per chunk, then for the messages of the good chunks in file order: chunk (n,) intp,
    channel (n,) int64, log time (n,) uint64, payload start and end (n,) intp into `arr`)."""
    k_all = len(sizes)
    size = np.array(sizes, np.int64)
    good = size >= 31  # (31: the smallest message record)
    # each index record: channel id u16, entries' length u32, then (log time u64, offset u64) entries
    kept = [b if b is not None else [] for b in indexes]  # (None: dropped, walked record by record)
    owner = np.array([k for k, bodies in enumerate(kept) for _ in bodies], np.intp)
    bodies = [body for b in kept for body in b]
    if not bodies:
        e = np.zeros(0, np.intp)
        return np.zeros(k_all, bool), e, e.astype(np.int64), e.astype(np.uint64), e, e
    blen = np.array([len(b) for b in bodies], np.int64)
    joined = np.frombuffer(b"".join(bodies), np.uint8)
    at0 = np.concatenate([[0], np.cumsum(blen)[:-1]]).astype(np.int64)
    ok = (blen >= 6) & ((blen - 6) % 16 == 0)
    declared = np.ndarray((max(len(joined) - 3, 0),), "<u4", joined, 0, (1,))[np.where(ok, at0 + 2, 0)] \
        if len(joined) >= 4 else np.zeros(len(blen), np.uint32)
    ok &= declared.astype(np.int64) == blen - 6
    good[owner[~ok]] = False
    n_ent = np.where(ok, (blen - 6) // 16, 0)
    counts = np.bincount(owner, weights=n_ent, minlength=k_all).astype(np.intp)
    good &= counts > 0
    first_ent = np.repeat(at0 + 14 - 16 * np.concatenate([[0], np.cumsum(n_ent)[:-1]]), n_ent)
    where = first_ent + 16 * np.arange(int(n_ent.sum()))  # each entry's offset
    offs = np.ndarray((max(len(joined) - 7, 0),), "<u8", joined, 0, (1,))[where] if len(where) else \
        np.zeros(0, np.uint64)
    ck = np.repeat(owner, n_ent)
    limit = np.where(good, size - 31, 0).astype(np.uint64)
    good[ck[offs > limit[ck]]] = False
    keep = good[ck]
    ck, offs = ck[keep], offs[keep].astype(np.int64)
    base = np.concatenate([[0], np.cumsum(size)[:-1]])
    at = base[ck] + offs
    order = np.argsort(at, kind="stable")
    at, ck = at[order], ck[order]
    # opcode u8, length u64, channel id u16, sequence u32, log time u64 at each record: read through unaligned
    # views at byte strides (one element per number, not 23 bytes gathered one by one)
    u64 = np.ndarray((max(len(arr) - 7, 0),), "<u8", arr, 0, (1,))
    length = u64[at + 1]
    good[ck[(arr[at] != _OP_MESSAGE) | (length < 22) | (length > size[ck].astype(np.uint64))]] = False
    nxt = at + 9 + np.minimum(length, 1 << 62).astype(np.int64)
    same = ck[1:] == ck[:-1]
    good[ck[:-1][same & (nxt[:-1] != at[1:])]] = False  # a gap or an overlap between two records
    first = np.append(True, ~same)
    last = np.append(~same, True)
    good[ck[first & (at != base[ck])]] = False  # the chunk's first byte
    good[ck[last & (nxt != base[ck] + size[ck])]] = False  # its last
    keep = good[ck]
    at, ck, nxt = at[keep], ck[keep], nxt[keep]
    channel = np.ndarray((max(len(arr) - 1, 0),), "<u2", arr, 0, (1,))[at + 9].astype(np.int64)
    log_time = u64[at + 15]
    return good, ck, channel, log_time, (at + 31).astype(np.intp), nxt.astype(np.intp)


def _walk_bulk(reader: SessionReader, chunks: list[bytes], indexes: list[list[bytes]] | None = None
               ) -> Iterator[LogMessage]:
    """`_walk_chunk` of inflated chunks, with the messages of the topics that have a bulk decoder decoded
    together.

    A first pass finds the records (from the chunks' message `indexes` with numpy where they hold, record by
    record elsewhere; counting, registering channels) and notes each message to decode; the messages of a
    bulk channel within the size bound are decoded at once (`BulkDecoder.decode`); a second pass yields every
    message in file order, those the bulk decoder left (None) decoded one by one by the general decoder, so
    refusals come at the same message as in `_walk_chunk`. Damage found by the first pass is raised after the
    messages before it have been yielded. Without the session record (the layout) every chunk is walked the
    general way.
    """
    if reader.session is None and not reader.foreign:  # our layouts come from the session record
        for chunk in chunks:
            yield from reader._walk_chunk(chunk)
        return
    import numpy as np  # (not at import: the CLI imports the reader)

    buf = chunks[0] if len(chunks) == 1 else b"".join(chunks)
    arr, view = np.frombuffer(buf, np.uint8), memoryview(buf)
    seen: list[tuple[Any, ...]] = []  # per chunk: (channels, log times) of every message
    todo: list[tuple[Any, ...]] = []  # per chunk: channels, log times, payload starts and ends of those to decode
    damage: _Damage | None = None
    end = 0
    # Our logs' many small chunks (one a second) located together; a bag's (large) ones one at a time below
    tiled_ok = indexes and not reader.foreign
    good, ck, *tiled = _tiled(np, arr, [len(c) for c in chunks], indexes) if tiled_ok else (None, None)
    j = 0
    while j < len(chunks):  # a record never runs from one chunk into the next
        if good is not None and good[j]:  # chunks j..k-1 tiled by their indexes (messages only: the decoders stay)
            k = j + 1
            while k < len(chunks) and good[k]:
                k += 1
            lo, hi = np.searchsorted(ck, [j, k])
            channel, log_time, a, b = (x[lo:hi] for x in tiled)
            seen.append((channel, log_time))
            take = np.isin(channel, np.fromiter(reader._decoders, np.int64, len(reader._decoders)))
            todo.append((channel[take], log_time[take], a[take], b[take]))
            end += sum(len(c) for c in chunks[j:k])
            j = k
            continue
        chunk = chunks[j]
        j += 1
        pos, end = end, end + len(chunk)
        hints = index_offsets(indexes[j - 1], len(chunk)) if indexes else None
        found = scan_chunk(arr, pos, end, hints)
        if found is not None:
            s, t, damage = _scanned(reader, arr, view, *found)
            seen.append(s)
            todo.append(t)
        else:
            s_l: tuple[list[int], list[int]] = ([], [])
            t_l: tuple[list[int], ...] = ([], [], [], [])
            try:
                _walk_records(reader, buf, pos, end, s_l, t_l)
            except _Damage as d:
                damage = d
            seen.append((np.array(s_l[0], np.int64), np.array(s_l[1], np.uint64)))
            todo.append((np.array(t_l[0], np.int64), np.array(t_l[1], np.uint64), np.array(t_l[2], np.intp),
                         np.array(t_l[3], np.intp)))
        if damage is not None:
            break
    _count(reader, np.concatenate([s[0] for s in seen]), np.concatenate([s[1] for s in seen]))
    cids, times, starts, stops = (np.concatenate([t[i] for t in todo]) for i in range(4))
    starts, stops = starts.astype(np.intp), stops.astype(np.intp)
    n = len(cids)
    rows: list[Any] = [None] * n if n else []
    has_row = np.zeros(n, bool)
    runs = (reader.bulk_runs or reader.bulk_segments) and n > 0
    bid, bix, batches = np.full(n, -1, np.intp), np.zeros(n, np.intp), []
    for cid in distinct(cids).tolist():
        bulk = _bulk_for(reader, cid)
        if bulk is None:
            continue
        idx = np.flatnonzero((cids == cid) & (stops - starts <= reader._limit(reader._topic[cid])[0]))
        if runs and hasattr(bulk, "decode_indexed"):
            got, which, index = bulk.decode_indexed(arr, starts[idx], stops[idx])
            ok = which >= 0
            bid[idx[ok]], bix[idx[ok]] = which[ok] + len(batches), index[ok]
            batches.extend(got)
            continue
        for i, row in zip(idx.tolist(), bulk.decode(arr, starts[idx], stops[idx])):
            rows[i] = row
            has_row[i] = row is not None
    topic = reader._topic
    if runs and reader.bulk_segments:
        yield from _segments(reader, view, (cids, times, starts, stops), rows, bid, bix, batches)
    elif runs:
        yield from _runs(reader, view, (cids, times, starts, stops), rows, has_row, bid, bix, batches)
    else:
        for cid, log_time, start, stop, row in zip(cids.tolist(), times.tolist(), starts.tolist(), stops.tolist(),
                                                   rows):
            if row is not None:
                yield LogMessage(topic[cid], log_time, row)
            else:
                yield reader._decode(cid, log_time, view[start:stop])
    if damage is not None:
        raise damage


class BulkRun:
    """Consecutive messages of one topic decoded by one bulk batch (`SessionReader.bulk_runs`): rows `index`
    (n,) of `batch` with their log times (n,) int64 ns, in file order."""

    __slots__ = ("batch", "index", "log_times")

    def __init__(self, batch: Any, index: Any, log_times: Any):
        self.batch, self.index, self.log_times = batch, index, log_times


def _runs(reader: SessionReader, view: memoryview, todo: tuple[Any, ...], rows: list[Any], has_row: Any,
          bid: Any, bix: Any, batches: list[Any]) -> Iterator[LogMessage]:
    """The messages as `_walk_bulk` yields them, but each maximal run of a topic's messages taken from one bulk
    batch (no other message of that topic, nor one left to the general decoder, between them) as one
    `LogMessage` holding a `BulkRun`, at the place of the run's first message. Within a topic the order is the
    file's; a message left to the general decoder is decoded at its own place (refusals at the same message,
    nothing after it yielded before). `todo`: channels, log times, payload starts and ends, (n,) arrays."""
    import numpy as np

    cids, times, starts, stops = todo
    topic = reader._topic
    n = len(cids)
    channels = distinct(cids)
    names = sorted({topic[c] for c in channels.tolist()})
    tix = np.array([names.index(topic[c]) for c in channels.tolist()], np.intp)[np.searchsorted(channels, cids)]
    general = ~has_row & (bid < 0)  # decoded one by one: every run ends there
    seg = np.cumsum(general)
    taken = np.flatnonzero(bid >= 0)
    order = taken[np.lexsort((taken, tix[taken], seg[taken]))]  # by segment, topic, place
    new = np.ones(len(order), bool)
    if len(order) > 1:
        s, t, b = seg[order], tix[order], bid[order]
        new[1:] = (s[1:] != s[:-1]) | (t[1:] != t[:-1]) | (b[1:] != b[:-1])
    heads = np.flatnonzero(new)
    bounds = np.append(heads, len(order)).tolist()
    log_times = times.astype(np.int64)
    # items: (place, kind, what): runs (kind 0, their number), single messages (kind 1, their place)
    places = np.concatenate([order[heads], np.flatnonzero(bid < 0)])
    kinds = np.concatenate([np.zeros(len(heads), np.intp), np.ones(n - len(taken), np.intp)])
    what = np.concatenate([np.arange(len(heads)), np.flatnonzero(bid < 0)])
    for k in np.argsort(places, kind="stable").tolist():
        if kinds[k]:
            p = int(what[k])
            row, cid, log_time = rows[p], int(cids[p]), int(times[p])
            if row is not None:
                yield LogMessage(topic[cid], log_time, row)
            else:
                yield reader._decode(cid, log_time, view[int(starts[p]):int(stops[p])])
        else:
            r = int(what[k])
            members = order[bounds[r]:bounds[r + 1]]
            p = int(members[0])
            yield LogMessage(topic[int(cids[p])], int(times[p]),
                             BulkRun(batches[int(bid[p])], bix[members], log_times[members]))


class BulkSegment:
    """Consecutive bulk-decoded messages of several topics (`SessionReader.bulk_segments`), in file order: topic
    (n,) intp codes into `topics`, log_times (n,) int64 ns, batch (n,) intp into `batches`, index (n,) intp the
    message's row in its batch."""

    __slots__ = ("topics", "batches", "topic", "log_times", "batch", "index")

    def __init__(self, topics: list[str], batches: list[Any], topic: Any, log_times: Any, batch: Any, index: Any):
        self.topics, self.batches = topics, batches
        self.topic, self.log_times, self.batch, self.index = topic, log_times, batch, index


def _segments(reader: SessionReader, view: memoryview, todo: tuple[Any, ...], rows: list[Any], bid: Any,
              bix: Any, batches: list[Any]) -> Iterator[LogMessage]:
    """The messages as `_walk_bulk` yields them, but each maximal stretch of messages taken by bulk decoders (of
    any topics) as one `LogMessage` holding a `BulkSegment` (topic "", the stretch's first log time): no object
    per message. A message left to the general decoder is decoded at its own place (refusals at the same
    message, nothing after it yielded before). `todo`: channels, log times, payload starts and ends, (n,)."""
    import numpy as np

    cids, times, starts, stops = todo
    topic = reader._topic
    channels = distinct(cids).tolist()
    names = list(dict.fromkeys(topic[c] for c in channels))
    code = np.zeros(int(cids.max()) + 1, np.intp)
    for c in channels:
        code[c] = names.index(topic[c])
    tix = code[cids]
    log_times = times.astype(np.int64)
    lo = 0
    for p in [*np.flatnonzero(bid < 0).tolist(), len(cids)]:
        if p > lo:
            yield LogMessage("", int(times[lo]), BulkSegment(names, batches, tix[lo:p], log_times[lo:p], bid[lo:p],
                                                             bix[lo:p]))
        if p < len(cids):
            row, cid, t = rows[p], int(cids[p]), int(times[p])
            yield (LogMessage(topic[cid], t, row) if row is not None
                   else reader._decode(cid, t, view[int(starts[p]):int(stops[p])]))
        lo = p + 1


def _count(reader: SessionReader, channels: Any, times: Any) -> None:
    """Add messages (channel ids, log times) to `messages_read` and the per-channel counts and time range."""
    if not len(channels):
        return
    import numpy as np

    reader.messages_read += len(channels)
    c, t = np.array(channels, np.int64), np.array(times, np.uint64)
    for cid in distinct(c).tolist():
        tc = t[c == cid]
        n, t0, t1 = len(tc), int(tc.min()), int(tc.max())
        old = reader._per_channel.get(cid)
        if old is None:
            reader._per_channel[cid] = [n, t0, t1]
        else:
            old[0] += n
            old[1], old[2] = min(old[1], t0), max(old[2], t1)


def _bulk_for(reader: SessionReader, channel_id: int) -> Any:
    """The channel's bulk decoder (made once the session record is known), or None."""
    if channel_id not in reader._bulk:
        assert reader._bulk_factory is not None
        ch = reader._channels[channel_id]
        bulk = reader._bulk_factory(ch, reader._schemas.get(ch.schema_id), reader.session,
                                  reader._decoders.get(channel_id))
        if bulk is None and reader.session is None and not reader.foreign:
            return None  # asked again once the session record is known
        reader._bulk[channel_id] = bulk
    return reader._bulk[channel_id]
