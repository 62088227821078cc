"""A file's top-level records read, and its chunks decompressed and CRC-checked, on a worker thread while the
caller decodes the chunks before (file reads, zstd/lz4 and zlib's CRC release the GIL, so the two overlap on
two cores).

The records come out in file order, exactly as `SessionReader._top_level` gives them, each chunk's body replaced
by its inflated records (`SessionReader._inflate`); damage found by the worker is raised at its place, after the
records before it. At most `AHEAD_BYTES` (plus one record) wait in the queue: memory stays bounded. The worker
only reads: every record is still interpreted (channels, schemas, metadata) by the caller, in order.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from typing import Any

from sensorimotor.recorder.log.mcap_records import _OP_CHUNK

AHEAD_BYTES = 8 << 20
_END = object()


def read_ahead(reader: Any, f: Any, keep: tuple[int, ...] = ()) -> Iterator[tuple[int, bytes, int]]:
    """(opcode, body, offset) of `reader._top_level(f, keep)`, a chunk's body inflated, read on a worker thread.

    Closing the iterator early (the caller stops reading) stops the worker before `f` is closed.
    """
    items: queue.Queue[Any] = queue.Queue()
    room = threading.Condition()
    stop = threading.Event()
    ahead = [0]  # bytes in the queue

    def work() -> None:
        try:
            for op, body, offset in reader._top_level(f, keep):
                if op == _OP_CHUNK:
                    body = reader._inflate(body, offset)
                with room:
                    while ahead[0] > AHEAD_BYTES and not stop.is_set():
                        room.wait()
                    if stop.is_set():
                        return
                    ahead[0] += len(body)
                items.put((op, body, offset))
            items.put(_END)
        except BaseException as exc:  # damage (or an OS error): raised by the caller at this place
            items.put(exc)

    worker = threading.Thread(target=work, name="sensorimotor-read-ahead", daemon=True)
    worker.start()
    try:
        while True:
            item = items.get()
            if item is _END:
                return
            if isinstance(item, BaseException):
                raise item
            with room:
                ahead[0] -= len(item[1])
                room.notify()
            yield item
    finally:
        stop.set()
        with room:
            room.notify_all()
        worker.join()
