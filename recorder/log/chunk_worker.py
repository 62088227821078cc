"""Compressing and writing a session's chunks on a worker thread, the file byte for byte the same.

`mcap.writer.Writer.flush` compresses the open chunk (zstd), computes its CRC and writes the chunk and its
message indices, on the recording's thread: about 0.5 ms per simulated second. zstd and zlib release the GIL,
so here the flush takes the chunk's bytes and indices out of the writer's chunk builder, leaves the builder
empty for the next second, and a single worker thread does the rest in order (what `Writer.__finalize_chunk`
does, record for record). The frame loop goes on meanwhile.

The writer must not write to the file itself while a chunk is pending: `wait` lets the worker finish first,
and the log writer calls it before anything that can finalize a chunk or write outside one (a message that
fills the chunk, the metadata and the summary at `close`). A failure of the worker (a full disk) is kept and
raised by the next `submit` or `wait` as `RecordingError`.

A worker thread only pays when a core is free for it: it costs ≈ 8 % more CPU in all (caches, hand-overs), and
when every core already runs a recording (`experiment run all --jobs 2` on 2 cores) it only adds that cost.
`threaded=False` runs the same jobs inline, on the caller's thread, the bytes the same; `use_thread` is the rule
(`SENSORIMOTOR_WORKERS`, set by the parallel engine in its workers: recordings running at once on this machine).

Like `_ChunkAppender`, this reaches into mcap 1.6.0's writer (pinned); `ChunkWorker.attach` gives `None`
when those internals are not there, and the writer flushes synchronously.
"""

from __future__ import annotations

import queue
import struct
import threading
import zlib
from itertools import chain
from collections.abc import Callable
from typing import Any

import zstandard
from mcap.opcode import Opcode
from mcap.records import ChunkIndex
from mcap.writer import CompressionType, IndexType, Writer

from sensorimotor.engine import WORKERS_ENV  # recordings at once: set in the parallel engine's workers
from sensorimotor.errors import RecordingError

# A chunk record up to its data: opcode, record length, message start and end time, uncompressed size and CRC,
# the compression's name (length-prefixed: always "zstd" here), the data's length.
_CHUNK_HEAD = struct.Struct("<BQQQQII4sQ")

def use_thread(cores: int | None = None, workers: int | None = None) -> bool:
    """Whether a recording gets a chunk worker thread: only when a core is free beyond one per recording running
    at once. `cores`: the CPUs this process may use (default: its affinity); `workers`: recordings at once
    (default: `SENSORIMOTOR_WORKERS`, 1 when unset or not a positive integer)."""
    import os

    if cores is None:
        try:
            cores = len(os.sched_getaffinity(0))
        except AttributeError:  # not on Linux
            cores = os.cpu_count() or 1
    if workers is None:
        text = os.environ.get(WORKERS_ENV, "")
        workers = int(text) if text.isdigit() and int(text) > 0 else 1
    return cores > workers


#: chunks queued at most (each ~60 KB for the Nao at 25 fps); `submit` blocks beyond, bounding memory.
MAX_PENDING = 8


class ChunkWorker:
    """The chunk flushes of one `Writer` on one worker thread (started at the first chunk), or inline.

    Args:
        w: a chunked writer with zstd compression, started (header written) and with nothing buffered.
        stream: the file `w` writes to.
        path: the file's name, for error messages.
        threaded: run the jobs on a worker thread (False: inline, in `run`, on the caller's thread).
    """

    def __init__(self, w: Writer, stream: Any, path: str, threaded: bool = True):
        self._w, self._stream, self._path = w, stream, path
        self.threaded = threaded
        if w._Writer__chunk_builder is None or w._Writer__compression != CompressionType.ZSTD:  # type: ignore[attr-defined]
            raise AttributeError("unchunked or not zstd")
        self._stats = w._Writer__statistics  # type: ignore[attr-defined]
        self._indices = w._Writer__chunk_indices  # type: ignore[attr-defined]
        self._builder = w._Writer__record_builder  # type: ignore[attr-defined]
        self._crcs = bool(w._Writer__enable_crcs)  # type: ignore[attr-defined]
        self._data_crcs = bool(w._Writer__enable_data_crcs)  # type: ignore[attr-defined]
        self._message_index = bool(w._Writer__index_types & IndexType.MESSAGE)  # type: ignore[attr-defined]
        self._queue: queue.Queue = queue.Queue(MAX_PENDING)
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        # One compressor for every chunk (`zstandard.compress` makes one per call; the output is the same: level 3,
        # the content size in the frame header). Used by the worker thread alone.
        self._zstd = zstandard.ZstdCompressor(level=3)

    @classmethod
    def attach(cls, w: Writer, stream: Any, path: str, threaded: bool = True) -> ChunkWorker | None:
        try:
            return cls(w, stream, path, threaded)
        except AttributeError:
            return None

    def submit(self) -> None:
        """Queue the open chunk's flush: on the worker, after the jobs queued before, the chunk is taken out of
        the writer (its builder left empty) and written."""
        self.run(self.flush_now)

    def run(self, job: Callable[[], None]) -> None:
        """Queue `job` for the worker thread, which runs the jobs in order (e.g. appending a second of frames to
        the open chunk: the writer is then the worker's until `wait` returns)."""
        self._raise()
        if not self.threaded:
            try:
                job()
            except Exception as exc:  # as the thread does: kept, and reported as one line
                self._error = exc
                self._raise()
            return
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="mcap-chunks", daemon=True)
            self._thread.start()
        self._queue.put(job)

    def flush_now(self) -> None:
        """On the worker (within a job): take the open chunk out of the writer and write it."""
        cb = self._w._Writer__chunk_builder  # type: ignore[attr-defined]
        if cb.num_messages == 0:
            return
        if self._builder.count:  # bytes outside chunks waiting to be written before this one: not our case
            self._w.flush()
            return
        self._stats.chunk_count += 1
        job = (cb.record_writer.end(), cb.message_indices, cb.message_start_time, cb.message_end_time)
        # A new dict: ChunkBuilder.reset would clear the one the job holds.
        cb.message_indices = {}
        cb.message_start_time = cb.message_end_time = 0
        cb.num_messages = 0
        self._write(*job)

    def wait(self) -> None:
        """Return when every queued chunk is in the file (raises the worker's failure, if any)."""
        if self._thread is not None:
            self._queue.join()
        self._raise()

    def close(self) -> None:
        """Write what is queued and end the thread (safe to call twice)."""
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        self._raise()

    def _raise(self) -> None:
        if self._error is not None:
            exc = self._error
            raise RecordingError(f"cannot write {self._path!r}: {getattr(exc, 'strerror', None) or exc}") from exc

    def _run(self) -> None:
        while True:
            job = self._queue.get()
            try:
                if job is None:
                    return
                if self._error is None:
                    job()
            except BaseException as exc:  # kept for the recording's thread, which reports it
                self._error = exc
            finally:
                self._queue.task_done()

    def _write(self, data: bytes, indices: dict, start: int, end: int) -> None:
        """`Writer.__finalize_chunk` and `Writer.flush` for one chunk, after the chunk count: the chunk record
        (`Chunk.write`'s bytes) and its message indices (`MessageIndex.write`'s) packed with `struct` and
        written with one call."""
        compressed = self._zstd.compress(data)
        crc = zlib.crc32(data) if self._crcs else 0
        head = _CHUNK_HEAD.pack(Opcode.CHUNK, _CHUNK_HEAD.size - 9 + len(compressed), start, end, len(data), crc,
                                len(b"zstd"), b"zstd", len(compressed))
        chunk_start = self._stream.tell()
        chunk_length = len(head) + len(compressed)
        index = ChunkIndex(message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start,
                           chunk_length=chunk_length, message_index_offsets={}, message_index_length=0,
                           compression="zstd", compressed_size=len(compressed), uncompressed_size=len(data))
        parts = [head, compressed]
        at = chunk_start + chunk_length
        if self._message_index:
            for channel, message_index in indices.items():
                n = len(message_index.records)
                record = struct.pack(f"<BQHI{2 * n}Q", Opcode.MESSAGE_INDEX, 6 + 16 * n, message_index.channel_id,
                                     16 * n, *chain.from_iterable(message_index.records))
                index.message_index_offsets[channel] = at
                parts.append(record)
                at += len(record)
        index.message_index_length = at - chunk_start - chunk_length
        out = b"".join(parts)
        if self._data_crcs:
            self._w._Writer__data_section_crc = zlib.crc32(out, self._w._Writer__data_section_crc)  # type: ignore[attr-defined]
        stream = self._stream
        stream.write(out)
        stream.flush()
        self._indices.append(index)
