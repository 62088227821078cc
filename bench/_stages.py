"""What the convert and import benches share: wall and CPU clocks, the time inside pyarrow's Parquet writer, and
the machine's floor (a plain zstd decompression of a file's chunks and a pyarrow write of the rows a convert
wrote)."""

from __future__ import annotations

import contextlib
import os
import struct
import time
from collections.abc import Iterator
from pathlib import Path


def _clock() -> tuple[float, float]:
    """(wall, CPU of this process's threads) seconds: on a loaded machine the CPU time is the steadier one."""
    return time.perf_counter(), time.process_time()


def _since(t0: tuple[float, float]) -> tuple[float, float]:
    t1 = _clock()
    return t1[0] - t0[0], t1[1] - t0[1]


def load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


@contextlib.contextmanager
def parquet_write_timer() -> Iterator[list[float]]:
    """[wall, cpu] seconds spent in `ParquetWriter.write_table` and `close` while the block runs."""
    import pyarrow.parquet as pq

    spent = [0.0, 0.0]
    originals = pq.ParquetWriter.write_table, pq.ParquetWriter.close

    def timed(fn):
        def wrapper(*args, **kwargs):
            t0 = _clock()
            try:
                return fn(*args, **kwargs)
            finally:
                w, c = _since(t0)
                spent[0] += w
                spent[1] += c
        return wrapper

    pq.ParquetWriter.write_table, pq.ParquetWriter.close = timed(originals[0]), timed(originals[1])
    try:
        yield spent
    finally:
        pq.ParquetWriter.write_table, pq.ParquetWriter.close = originals


def chunks(path: str) -> list[tuple[bytes, int, str]]:
    """(compressed records, uncompressed size, compression) of each chunk of an MCAP file (a plain scan)."""
    with open(path, "rb") as f:
        data = f.read()
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        if op == 0x02:  # footer
            break
        if op == 0x06:  # chunk: start, end, uncompressed size, crc, compression, records
            size, _, clen = struct.unpack_from("<QII", data, pos + 9 + 16)
            compression = data[pos + 9 + 32:pos + 9 + 32 + clen].decode()
            at = pos + 9 + 32 + clen
            (rlen,) = struct.unpack_from("<Q", data, at)
            out.append((data[at + 8:at + 8 + rlen], size, compression))
        pos += 9 + length
    return out


def floor(src: str, out: str) -> dict:
    """The machine's floor for `src` converted into `out`: zstd decompression of the file's chunks (nothing else)
    and a pyarrow write of the tables the convert wrote (read back first) with the converter's options."""
    import pyarrow.parquet as pq
    import zstandard

    from sensorimotor.datasets.ingest import PARQUET_OPTIONS

    parts = chunks(src)
    dec = zstandard.ZstdDecompressor()
    t0 = _clock()
    inflated = sum(len(dec.decompress(c, max_output_size=n)) if kind == "zstd" else len(c) for c, n, kind in parts)
    zstd = _since(t0)
    tables = [pq.read_table(p) for p in sorted(Path(out).glob("*/session=*/*.parquet"))]
    t0 = _clock()
    for i, table in enumerate(tables):
        pq.write_table(table, Path(out) / f"floor-{i}.parquet", **PARQUET_OPTIONS)
    write = _since(t0)
    return {"zstd": zstd, "write": write, "inflated_mib": inflated / 2**20, "chunks": len(parts),
            "compression": sorted({kind for _, _, kind in parts}), "rows": sum(t.num_rows for t in tables)}
