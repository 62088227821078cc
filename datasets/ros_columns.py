"""Compact growable sample columns: what a foreign log's reader keeps per message (8 bytes per number).

A Python list of per-message NumPy rows costs ~150 bytes per message; a `Column` keeps the numbers in one
buffer that doubles when full, so a bag's mapped samples cost what their numbers weigh.
"""

from __future__ import annotations

import numpy as np

_START = 1024


class Column:
    """Rows of `width` numbers (width 0: scalars) of `dtype`, appended one (or a block) at a time."""

    def __init__(self, dtype: type = np.float64, width: int = 0) -> None:
        self.width = width
        self._buf = np.empty((_START, width) if width else _START, dtype)
        self._n = 0

    def _room(self, k: int) -> None:
        if self._n + k > len(self._buf):
            cap = max(2 * len(self._buf), self._n + k)
            new = np.empty((cap, *self._buf.shape[1:]), self._buf.dtype)
            new[:self._n] = self._buf[:self._n]
            self._buf = new

    def append(self, row) -> None:
        """One row: a scalar (width 0) or `width` numbers."""
        if self.width == 0 and self._n == 0 and np.ndim(row):  # first row fixes the width
            self.width = len(row)
            self._buf = np.empty((_START, self.width), self._buf.dtype)
        self._room(1)
        self._buf[self._n] = row
        self._n += 1

    def extend(self, rows) -> None:
        """A block of rows ((k,) or (k, width)): a bulk decoder's output."""
        rows = np.asarray(rows, self._buf.dtype)
        if self._n == 0 and rows.ndim == 2 and self.width != rows.shape[1]:
            self.width = rows.shape[1]
            self._buf = np.empty((_START, self.width), self._buf.dtype)
        self._room(len(rows))
        self._buf[self._n:self._n + len(rows)] = rows
        self._n += len(rows)

    def clear(self) -> None:
        self._n = 0

    def array(self) -> np.ndarray:
        """(n,) or (n, width): a view of the rows (no copy)."""
        return self._buf[:self._n]

    def __len__(self) -> int:
        return self._n

    def __bool__(self) -> bool:
        return self._n > 0

    def __getitem__(self, i):
        return self.array()[i]
