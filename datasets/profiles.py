"""Speed profiles of a session's labelled segments, computed from the dataset alone (frames of the markers table).

For each segment (a teaching movement, a trajectory stroke) the effector marker's positions at frames
start..end give its speed between frames, |x(k+1) - x(k)| * fps (m/s), and:

- `peak_at`: where the fastest step lies in the segment (0 = start, 1 = end);
- `rise_s`, `fall_s`: time from the first step at 10% of the peak speed up to the peak, and from the peak down
  to the last step at 10% of it (a bell-shaped profile has them equal);
- `variation`: the largest |v / median(v) - 1| over the segment's steps (0 for a constant speed);
- `curvature_corr`: Spearman's rank correlation between the speed and the path's radius of curvature
  R = |v|^3 / |v x a| (central differences), over the frames moving faster than half the peak speed
  (the power law describes an ongoing movement, not its start from rest or its stop).

Positions are the true ones (`xyz_true`) by default, as the profiles describe the movement itself; pass
`truth=False` for what the camera estimated (detected frames only, noisier).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sensorimotor.datasets.dataset import fsl_to_numpy
from sensorimotor.errors import FeatureError

#: The curvature correlation uses the frames moving faster than this share of the peak speed: the power law
#: describes an ongoing movement, not how it starts from rest or comes to a stop.
MOVING = 0.5


@dataclass(frozen=True)
class SegmentProfile:
    """One segment's speed profile (see the module docstring); speed (n,) m/s between its n + 1 frames."""

    segment: int
    action: str | None
    episode: int | None
    start: int
    end: int
    speed: np.ndarray
    peak_at: float
    rise_s: float
    fall_s: float
    variation: float
    curvature_corr: float | None


def _ranks(x: np.ndarray) -> np.ndarray:
    order = np.argsort(x, kind="stable")
    r = np.empty(len(x))
    r[order] = np.arange(len(x))
    return r


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation of two (n,) samples (no ties expected in continuous data)."""
    ra, rb = _ranks(a), _ranks(b)
    ra -= ra.mean()
    rb -= rb.mean()
    denom = np.sqrt((ra**2).sum() * (rb**2).sum())
    return float((ra * rb).sum() / denom) if denom > 0 else 0.0


def positions(dataset: Any, session: str, marker: str | None = None, *, truth: bool = True
              ) -> tuple[np.ndarray, np.ndarray]:
    """(frames (n,), xyz (n, 3) m) of `marker` (default: the session's effector) in the torso frame."""
    import pyarrow.compute as pc

    row = dataset.session_row(session)
    marker = marker or row.get("effector")
    mk = dataset.markers(session)
    mk = mk.filter(pc.equal(mk.column("marker"), marker)).sort_by("frame")
    if not len(mk):
        raise FeatureError(f"session {session} has no marker {marker!r}")
    if not truth:
        mk = mk.filter(mk.column("detected"))
    xyz = fsl_to_numpy(mk.column("xyz_true" if truth else "xyz"), 3)
    return mk.column("frame").to_numpy().astype(np.int64), xyz


def profile(x: np.ndarray, fps: float) -> tuple[np.ndarray, float, float, float, float, float | None]:
    """Speed (n,) and the statistics of positions x (n + 1, 3) m sampled at `fps`."""
    speed = np.linalg.norm(np.diff(x, axis=0), axis=1) * fps
    if len(speed) == 0:
        return speed, float("nan"), 0.0, 0.0, 0.0, None
    k = int(np.argmax(speed))
    peak = speed[k]
    above = np.flatnonzero(speed >= 0.1 * peak)
    rise = (k - above[0]) / fps
    fall = (above[-1] - k) / fps
    median = float(np.median(speed))
    variation = float(np.max(np.abs(speed / median - 1))) if median > 0 else float("inf")
    corr = None
    if len(x) >= 5:
        v = (x[2:] - x[:-2]) * fps / 2
        a = (x[2:] - 2 * x[1:-1] + x[:-2]) * fps**2
        sp = np.linalg.norm(v, axis=1)
        cross = np.linalg.norm(np.cross(v, a), axis=1)
        moving = (sp > MOVING * peak) & (cross > 0)
        if moving.sum() >= 5:
            radius = sp[moving] ** 3 / cross[moving]
            corr = spearman(sp[moving], radius)
    return speed, (k + 0.5) / len(speed), rise, fall, variation, corr


def segment_profiles(dataset: Any, session: str, marker: str | None = None, *, truth: bool = True
                     ) -> list[SegmentProfile]:
    """The speed profile of every labelled segment of `session`, in segment order."""
    frames, xyz = positions(dataset, session, marker, truth=truth)
    fps = float(dataset.session_row(session).get("fps") or 25.0)
    index = {int(f): i for i, f in enumerate(frames)}
    out = []
    for s in sorted((s for s in dataset.segments.to_pylist() if s["session"] == session),
                    key=lambda s: s["segment"]):
        a, b = int(s["start_frame"]), int(s["end_frame"])
        if a not in index or b not in index or index[b] - index[a] != b - a:
            continue  # the segment is not whole in the markers table (e.g. the file was cut)
        speed, peak_at, rise, fall, variation, corr = profile(xyz[index[a]:index[b] + 1], fps)
        out.append(SegmentProfile(int(s["segment"]), s.get("action"), s.get("episode"), a, b, speed, peak_at, rise,
                                  fall, variation, corr))
    return out
