"""Static 3D annotations beside a replayed session: targets, reached positions, pointing rays (experiments).

Callers outside `replay` describe them with plain arrays (no Rerun there); they are logged once, static, under
``/world/annotations/<name>`` (torso frame, m), so the scene view shows them over the whole session.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sensorimotor.errors import ReplayError

ANNOTATIONS = "/world/annotations"


@dataclass(frozen=True)
class Annotation:
    """Points or line segments in the torso frame.

    Attributes:
        name: entity name under ``/world/annotations`` (``[A-Za-z0-9_/-]``).
        points: (n, 3) m, drawn as points; or None.
        segments: (n, 2, 3) m, drawn as line segments (from, to); or None.
        colors: (n, 3) uint8 RGB per item, or one (3,) colour for all.
        radius: m, point radius or line half-width.
        labels: n labels shown on hover, or empty.
    """

    name: str
    points: np.ndarray | None = None
    segments: np.ndarray | None = None
    colors: np.ndarray | tuple[int, int, int] = (255, 255, 255)
    radius: float = 0.006
    labels: Sequence[str] = field(default_factory=tuple)

    def check(self) -> Annotation:
        if not self.name or not all(c.isalnum() or c in "_/-" for c in self.name):
            raise ReplayError(f"invalid annotation name {self.name!r}: use letters, digits, _, - and /")
        if (self.points is None) == (self.segments is None):
            raise ReplayError(f"annotation {self.name!r} needs exactly one of points or segments")
        arr = np.asarray(self.points if self.points is not None else self.segments, dtype=np.float64)
        want = (3,) if self.points is not None else (2, 3)
        if arr.ndim != len(want) + 1 or arr.shape[1:] != want:
            shape = ", ".join(map(str, want))
            raise ReplayError(f"annotation {self.name!r} has shape {arr.shape}, expected (n, {shape})")
        return self


def log_annotations(rec: object, annotations: Sequence[Annotation]) -> list[str]:
    """Log `annotations` statically into the recording `rec`; returns their entity paths."""
    import rerun as rr

    paths = []
    for a in annotations:
        a.check()
        path = f"{ANNOTATIONS}/{a.name}"
        n = len(a.points if a.points is not None else a.segments)
        colors = np.asarray(a.colors, dtype=np.uint8)
        if colors.ndim == 1:
            colors = np.tile(colors, (n, 1))
        labels = list(a.labels) or None
        if a.points is not None:
            rec.log(path, rr.Points3D(np.asarray(a.points, np.float32), colors=colors, radii=a.radius,
                                      labels=labels), static=True)
        else:
            rec.log(path, rr.LineStrips3D(np.asarray(a.segments, np.float32), colors=colors, radii=a.radius,
                                          labels=labels), static=True)
        paths.append(path)
    return paths
