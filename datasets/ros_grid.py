"""The fixed-rate grid of a foreign log, computed window by window (flat memory in the session's length).

`plan` sorts each mapped stream once (its numbers only: 8 bytes each) and fixes the grid (first to last joint-state
sample at the rate); `window(plan, a, b)` gives frames a..b-1: joint positions and velocities, the effector, the
objects, the commands and the gap masks. Each stream is cut to the samples around the window plus one on each
side, so every frame sees the same two neighbouring samples as a whole-session computation would (the results are
identical); velocities use one extra frame on each side, so central differences match too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sensorimotor.datasets import ros_resample as rs
from sensorimotor.datasets.ros_columns import Column, release
from sensorimotor.errors import InputFileError

MAX_FRAMES = 50_000_000  # 5.8 days at 100 Hz: a grid beyond it is a bad stamp, not a session


@dataclass
class Stream:
    """One stream's samples sorted by time: ts (m,) int64 ns, vs (m, d); a static one holds ts = [-1]."""

    ts: np.ndarray
    vs: np.ndarray

    @classmethod
    def of(cls, ts: Column | np.ndarray, vs: Column | np.ndarray) -> Stream:
        """The stream of sample times and values; used in place (a view, or the columns' file maps) when the
        times already increase (the usual case), else sorted in memory (repeated stamps: the first counts)."""
        if isinstance(ts, Column):
            increasing, ts = ts.increasing, ts.array()
        else:
            ts = np.asarray(ts, np.int64)
            increasing = len(ts) < 2 or bool((ts[1:] > ts[:-1]).all())
        vs = vs.array() if isinstance(vs, Column) else np.asarray(vs, np.float64)
        if len(ts) == 1 and ts[0] == -1:
            return cls(np.array(ts), np.array(vs))
        if increasing:
            return cls(ts, vs)
        return cls(*rs._sorted(np.array(ts), np.array(vs)))

    def release(self, before: int) -> None:
        """Give back the memory of the samples well before `before` ns (windows go forward in time)."""
        if len(self.ts) > 1 and isinstance(self.ts, np.memmap):
            i = int(np.searchsorted(self.ts, before, side="left")) - 2
            release(self.ts, i)
            release(self.vs, i)

    def around(self, first: int, last: int) -> tuple[np.ndarray, np.ndarray]:
        """The samples in [first, last] ns and one more on each side (all of a static stream)."""
        if len(self.ts) == 1:
            return self.ts, self.vs
        i0 = max(0, int(np.searchsorted(self.ts, first, side="left")) - 1)
        i1 = min(len(self.ts), int(np.searchsorted(self.ts, last, side="right")) + 1)
        return self.ts[i0:i1], self.vs[i0:i1]


@dataclass
class Plan:
    """The grid (t0 ns, n frames at fps Hz) and the sorted streams it is computed from."""

    t0: int
    n: int
    fps: float
    gap_ns: int
    js: Stream
    joints: tuple[str, ...]
    hand: str | None = None  # "fk", "pose", "tf" or None
    pose: Stream | None = None
    edges: list[Stream] = field(default_factory=list)
    fk: tuple[Any, str, str, str] | None = None  # (urdf, base, link, source)
    cmd: Stream | None = None
    objects: dict[str, list[Stream]] = field(default_factory=dict)

    def times(self, a: int, b: int) -> np.ndarray:
        """(b - a,) int64 ns of frames a..b-1 (as `ros_resample.grid`)."""
        return self.t0 + np.round(np.arange(a, b) * (1e9 / self.fps)).astype(np.int64)


    def first_at(self, t: int) -> int:
        """The first frame at or after `t` ns (n when none)."""
        k = int(np.clip(np.ceil((t - self.t0) * self.fps / 1e9), 0, self.n))
        while k > 0 and int(self.times(k - 1, k)[0]) >= t:
            k -= 1
        while k < self.n and int(self.times(k, k + 1)[0]) < t:
            k += 1
        return k


def grid_size(t_first: int, t_last: int, fps: float) -> int:
    return int(np.floor((t_last - t_first) * fps / 1e9 + 1e-9)) + 1


def window(p: Plan, a: int, b: int) -> dict[str, Any]:
    """Frames a..b-1: t (k,), q, qd (k, J), qgap (k,), hand (k, 3) or None, hgap (k,) or None, cmd (k, J) or
    None, objects {name: ((k, 3), (k,) gap)}. Gap rows are NaN."""
    lo, hi = max(0, a - 1), min(p.n, b + 1)
    at_ext = p.times(lo, hi)
    q_ext, g_ext = rs.linear(*p.js.around(int(at_ext[0]), int(at_ext[-1])), at_ext, p.gap_ns)
    qd_ext = np.gradient(q_ext, at_ext / 1e9, axis=0) if len(at_ext) > 1 else np.zeros_like(q_ext)
    s = slice(a - lo, b - lo)
    at, q, qgap, qd = at_ext[s], q_ext[s], g_ext[s], qd_ext[s]
    first, last = int(at[0]), int(at[-1])
    hand = hgap = None
    if p.hand == "fk":
        from sensorimotor.datasets.ros_fk import fk_positions

        urdf, base, link, source = p.fk
        hand = fk_positions(urdf, base, link, p.joints, q, source)
        hgap = ~np.isfinite(hand).all(axis=1)
    elif p.hand == "pose":
        hand, hgap = rs.linear(*p.pose.around(first, last), at, p.gap_ns)
    elif p.hand == "tf":
        hand = rs.chain([rs.poses(*e.around(first, last), at, p.gap_ns) for e in p.edges])
        hgap = ~np.isfinite(hand).all(axis=1)
    cmd = rs.hold(*p.cmd.around(first, last), at) if p.cmd is not None else None
    objects = {}
    for name, edges in p.objects.items():
        xyz = rs.chain([rs.poses(*e.around(first, last), at, p.gap_ns) for e in edges])
        objects[name] = (xyz, ~np.isfinite(xyz).all(axis=1))
    return {"t": at, "q": q, "qd": qd, "qgap": qgap, "hand": hand, "hgap": hgap, "cmd": cmd, "objects": objects}


def windows(p: Plan, size: int):
    """`window` of each run of `size` frames, in order (the samples behind each window are given back)."""
    streams = [p.js, *([p.pose] if p.pose else []), *p.edges, *([p.cmd] if p.cmd else []),
               *(e for edges in p.objects.values() for e in edges)]
    for a in range(0, p.n, size):
        yield a, window(p, a, min(p.n, a + size))
        first = int(p.times(a, a + 1)[0])
        for s in streams:
            s.release(first)


def check_frames(n: int, fps: float, source: str) -> None:
    if n > MAX_FRAMES:
        raise InputFileError(f"{source}: {n:,} frames at {fps:g} Hz, over the limit of {MAX_FRAMES:,} (bad stamps?)")
