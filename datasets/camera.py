"""The dataset's `camera` table: one row per camera image of a session recorded with `--camera-rate`.

`camera/session=<id>/part-0.parquet` holds (t ns, frame, format, width px, height px, data = the compressed image
bytes exactly as logged on `/camera/image`). Only sessions with images have a partition (older datasets and
sessions without images read as an empty table). The JPEG bytes are stored as they are, uncompressed by Parquet
(already entropy-coded): a per-session video would be smaller (see docs/perception.md for the measurement) but
would not give each frame's image by random access without a decoder and keyframe seeks, nor keep the exact
bytes the recorder wrote.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow as pa

from sensorimotor.datasets.format import CAMERA_DIR, CAMERA_SCHEMA  # noqa: F401 - re-exported
from sensorimotor.datasets.row_buffer import RowBuffer, read_side_table
from sensorimotor.errors import InputFileError

#: Image formats of `foxglove.CompressedImage` the table keeps.
IMAGE_FORMATS = ("jpeg", "png", "webp")
#: Largest image accepted from a log (bytes): a 320×240 JPEG is ~7 KB.
MAX_IMAGE_BYTES = 8 << 20
#: Largest image side accepted from a calibration (px).
MAX_SIDE = 8192


class CameraWriter:
    """Streams a session's images into `folder/camera.parquet` (created at the first image), `batch` per row group."""

    def __init__(self, folder: Path, source: str, batch: int = 64):
        # JPEG is entropy-coded already: Parquet compression would spend time for nothing.
        self._rows = RowBuffer(Path(folder) / "camera.parquet", CAMERA_SCHEMA, batch, compression="none")
        self.path = self._rows.path
        self.source = source
        self.n_images = 0
        self.size: tuple[int, int] | None = None  # (width, height) of the latest calibration

    def calibration(self, msg: Any) -> None:
        """A `foxglove.CameraCalibration`: the size of the images that follow."""
        w, h = int(msg.width), int(msg.height)
        if not (0 < w <= MAX_SIDE and 0 < h <= MAX_SIDE):
            raise InputFileError(f"{self.source}: camera calibration size {w}x{h} is outside 1..{MAX_SIDE} px")
        self.size = (w, h)

    def image(self, t: int, frame: int, msg: Any) -> None:
        """A `foxglove.CompressedImage` of frame `frame` at `t` ns."""
        fmt_name = str(msg.format).lower()
        if fmt_name not in IMAGE_FORMATS:
            raise InputFileError(f"{self.source}: camera image format {fmt_name[:20]!r} is not one of "
                                 f"{', '.join(IMAGE_FORMATS)}")
        data = bytes(msg.data)
        if not 0 < len(data) <= MAX_IMAGE_BYTES:
            raise InputFileError(f"{self.source}: camera image of {len(data)} bytes at {t} ns (1 to "
                                 f"{MAX_IMAGE_BYTES} accepted)")
        w, h = self.size or (None, None)
        self._rows.append((t, frame, fmt_name, w, h, data))
        self.n_images += 1

    def close(self) -> None:
        self._rows.close()


def read_camera(path: Path) -> pa.Table:
    """A camera partition file (an empty table when `path` does not exist)."""
    return read_side_table(path, CAMERA_SCHEMA)
