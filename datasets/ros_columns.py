"""Compact sample columns: what a foreign log's reader keeps per message (8 bytes per number), spilled to disk.

A Python list of per-message NumPy rows costs ~150 bytes per message; a `Column` keeps the numbers in blocks of
`BLOCK` rows. A column that outgrows one block writes its full blocks to a private temporary file (the system temp
folder, created exclusively by `tempfile`, deleted when the column goes) and `array()` maps that file read-only:
the grid windows then touch only the pages they read, and `release` gives back the pages already used. Memory
stays flat in the bag's length (DESIGN §11's bounds hold per message, this holds per bag).
"""

from __future__ import annotations

import mmap
import tempfile

import numpy as np

BLOCK = 1 << 16  # rows kept in memory before a block goes to the column's temp file
_PAGE = mmap.PAGESIZE


class Column:
    """Rows of `width` numbers (width 0: scalars) of `dtype`, appended one at a time; `array()` when done."""

    def __init__(self, dtype: type = np.float64, width: int = 0) -> None:
        self.width = width
        self.dtype = np.dtype(dtype)
        self._blk: np.ndarray | None = None
        self._k = 0  # rows in the block
        self._n = 0  # rows in all
        self._file = None
        self._mapped: np.ndarray | None = None
        self.increasing = True  # scalars only: every value greater than the one before (no sort needed)
        self.ordered = True  # scalars only: no value less than the one before
        self._last = None

    def append(self, row) -> None:
        """One row: a scalar (width 0) or `width` numbers (the first row fixes the width)."""
        if self._blk is None:
            if self.width == 0 and np.ndim(row):
                self.width = len(row)
            self._blk = np.empty((min(BLOCK, 1024), self.width) if self.width else min(BLOCK, 1024), self.dtype)
        if self._k == len(self._blk):
            if len(self._blk) < BLOCK:  # the first block grows up to BLOCK rows
                new = np.empty((min(BLOCK, max(1024, 2 * self._k)), *self._blk.shape[1:]), self.dtype)
                new[:self._k] = self._blk
                self._blk = new
            else:
                self._spill()
        self._blk[self._k] = row
        if not self.width:
            if self._last is not None and not row > self._last:
                self.increasing = False
                self.ordered = self.ordered and row == self._last
            self._last = row
        self._k += 1
        self._n += 1
        self._mapped = None

    def extend(self, rows: np.ndarray) -> None:
        """Many rows at once: the same column (contents, flags, spilled blocks) as `append` of each in turn."""
        rows = np.asarray(rows, self.dtype)
        n = len(rows)
        if not n:
            return
        if self._blk is None or len(self._blk) - self._k < n:
            for row in rows[:1]:  # the first row sizes (or grows) the block the one-row way
                self.append(row.item() if not self.width and rows.ndim == 1 else row)
            rows = rows[1:]
        if not self.width and len(rows):
            d = np.diff(rows, prepend=rows.dtype.type(self._last))
            self.increasing = self.increasing and bool((d > 0).all())
            self.ordered = self.ordered and bool((d >= 0).all())
            self._last = rows[-1].item()
        while len(rows):
            if self._k == len(self._blk):
                if len(self._blk) < BLOCK:
                    new = np.empty((min(BLOCK, max(1024, 2 * self._k, self._k + len(rows))), *self._blk.shape[1:]),
                                   self.dtype)
                    new[:self._k] = self._blk[:self._k]
                    self._blk = new
                else:
                    self._spill()
            take = min(len(rows), len(self._blk) - self._k)
            self._blk[self._k:self._k + take] = rows[:take]
            self._k += take
            self._n += take
            rows = rows[take:]
        self._mapped = None

    def _spill(self) -> None:
        if self._file is None:
            self._file = tempfile.TemporaryFile(prefix="sensorimotor-samples-")
        self._file.write(self._blk[:self._k].tobytes())
        self._k = 0

    def clear(self) -> None:
        self._k = self._n = 0
        self._last, self.increasing, self.ordered, self._mapped = None, True, True, None
        if self._file is not None:
            self._file.close()
            self._file = None

    def array(self) -> np.ndarray:
        """(n,) or (n, width): the rows (a view of the block, or a read-only map of the temp file)."""
        if self._blk is None:
            return np.empty((0, self.width) if self.width else 0, self.dtype)
        if self._file is None:
            return self._blk[:self._k]
        if self._mapped is None:
            if self._k:
                self._spill()
            self._file.flush()
            shape = (self._n, self.width) if self.width else (self._n,)
            self._mapped = np.memmap(self._file, self.dtype, mode="r", shape=shape)
            self._blk = np.empty((0, *self._blk.shape[1:]), self.dtype)  # the block's memory goes
        return self._mapped

    def __len__(self) -> int:
        return self._n

    def __bool__(self) -> bool:
        return self._n > 0

    def __getitem__(self, i):
        return self.array()[i]


def release(a: np.ndarray, rows: int) -> None:
    """Give back the memory of `a`'s first `rows` rows when `a` maps a temp file (they are read again from the
    file if needed); nothing for an in-memory array."""
    mm = getattr(a, "_mmap", None)
    if not isinstance(a, np.memmap) or mm is None or rows <= 0:
        return
    length = (min(rows, len(a)) * a.strides[0]) // _PAGE * _PAGE
    if length > 0:
        mm.madvise(mmap.MADV_DONTNEED, 0, length)
