"""Rows gathered in memory and written to one Parquet file `batch` rows per row group (created at the first row);
and a side table read back."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq


class RowBuffer:
    """The buffered writer the side tables (camera, attention) share: `append` one row's values in schema order."""

    def __init__(self, path: Path, schema: pa.Schema, batch: int, compression: str):
        self.path = Path(path)
        self.schema = schema
        self.batch = batch
        self.compression = compression
        self._rows: dict[str, list[Any]] = {k: [] for k in schema.names}
        self._writer: pq.ParquetWriter | None = None

    def append(self, values: tuple[Any, ...]) -> None:
        for k, v in zip(self.schema.names, values, strict=True):
            self._rows[k].append(v)
        if len(self._rows[self.schema.names[0]]) >= self.batch:
            self.flush()

    def flush(self) -> None:
        if not self._rows[self.schema.names[0]]:
            return
        if self._writer is None:
            self._writer = pq.ParquetWriter(self.path, self.schema, compression=self.compression)
        self._writer.write_table(pa.Table.from_pydict(self._rows, schema=self.schema))
        self._rows = {k: [] for k in self.schema.names}

    def close(self) -> None:
        self.flush()
        if self._writer is not None:
            self._writer.close()


def read_side_table(path: Path, schema: pa.Schema) -> pa.Table:
    """A side table's partition file read with `schema` (an empty table when `path` does not exist)."""
    if not Path(path).is_file():
        return schema.empty_table()
    return pq.read_table(path, schema=schema)
