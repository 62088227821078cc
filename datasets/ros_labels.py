"""Segment labels of a foreign log: a string topic or a CSV of time ranges -> the dataset's segments.

The same rows our own logs' segment events give (`segments.parquet`: start frame inclusive, end frame exclusive,
action, target, episode) and the same per-frame columns (`segment`, `action`, `target`, `episode`).

- A string topic (`std_msgs/msg/String`): each message's text is the label in force from its log time until the
  next message: ``action`` or ``action:target``; an empty text ends the segment.
- A CSV with a header ``start,end,action`` (optional ``target``, ``episode``): times in s from the session's first
  frame; ranges must not overlap.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from pathlib import Path

import numpy as np

from sensorimotor.errors import InputFileError

MAX_CSV_BYTES = 4 << 20
MAX_SEGMENTS = 100_000
CSV_COLUMNS = ("start", "end", "action", "target", "episode")

#: (start_frame, end_frame exclusive, action, target or None, episode or None)
Segment = tuple[int, int, str, str | None, int | None]


def _label(text: str) -> tuple[str, str | None]:
    action, _, target = text.partition(":")
    return action.strip(), (target.strip() or None)


def from_topic(labels: list[tuple[int, str]], first_at: Callable[[int], int], n: int) -> list[Segment]:
    """Segments of (time ns, text) messages over n frames (`first_at(t)`: the first frame at or after t ns)."""
    out: list[Segment] = []
    labels = sorted(labels, key=lambda x: x[0])
    for k, (t0, text) in enumerate(labels):
        action, target = _label(text)
        if not action:
            continue
        t1 = labels[k + 1][0] if k + 1 < len(labels) else None
        start = first_at(t0)
        end = first_at(t1) if t1 is not None else n
        if end > start:
            out.append((start, end, action, target, None))
    return out


def from_csv(path: Path, first_at: Callable[[int], int], t0: int) -> list[Segment]:
    """Segments of a CSV of time ranges (s from the first frame, at `t0` ns); `first_at(t)`: the first frame at
    or after t ns.

    Raises:
        InputFileError: not a file, too large, no/unknown header columns, a bad number, overlapping ranges.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: the mapping's segments.csv is not a file")
    if path.stat().st_size > MAX_CSV_BYTES:
        raise InputFileError(f"{path}: {path.stat().st_size:,} bytes, over the limit of {MAX_CSV_BYTES:,}")
    try:
        text = path.read_text("utf-8")
    except UnicodeDecodeError:
        raise InputFileError(f"{path}: the segments CSV is not UTF-8 text") from None
    rows = csv.reader(io.StringIO(text))
    header = [h.strip() for h in next(rows, [])]
    unknown = [h for h in header if h not in CSV_COLUMNS]
    if unknown or not {"start", "end", "action"} <= set(header):
        raise InputFileError(f"{path}: the header is {','.join(header)[:120]!r}; it needs start,end,action and "
                             f"may add target,episode (columns: {', '.join(CSV_COLUMNS)})")
    col = {h: i for i, h in enumerate(header)}
    out: list[Segment] = []
    ranges = []
    for line, row in enumerate(rows, start=2):
        if not any(c.strip() for c in row):
            continue
        if len(out) >= MAX_SEGMENTS:
            raise InputFileError(f"{path}: more than {MAX_SEGMENTS:,} segments")
        if len(row) != len(header):
            raise InputFileError(f"{path}: line {line} has {len(row)} fields, the header {len(header)}")
        try:
            a, b = float(row[col["start"]]), float(row[col["end"]])
            episode = int(row[col["episode"]]) if "episode" in col and row[col["episode"]].strip() else None
        except ValueError:
            raise InputFileError(f"{path}: line {line}: start/end must be numbers (s) and episode an integer, not "
                                 f"{','.join(row)[:80]!r}") from None
        if not (np.isfinite(a) and np.isfinite(b) and b > a):
            raise InputFileError(f"{path}: line {line}: end {b:g} s must be after start {a:g} s")
        action = row[col["action"]].strip()[:256]
        target = row[col["target"]].strip()[:256] or None if "target" in col else None
        if not action:
            raise InputFileError(f"{path}: line {line}: the action is empty")
        ranges.append((a, b, line))
        start = first_at(t0 + round(a * 1e9))
        end = first_at(t0 + round(b * 1e9))
        if end > start:
            out.append((start, end, action, target, episode))
    ranges.sort()
    for (a0, b0, l0), (a1, _, l1) in zip(ranges, ranges[1:]):
        if a1 < b0:
            raise InputFileError(f"{path}: the ranges of lines {l0} and {l1} overlap ({a1:g} s < {b0:g} s)")
    return sorted(out)


def frame_columns(segments: list[Segment], lo: int, hi: int) -> dict[str, list]:
    """Frames lo..hi-1's `segment` (index into `segments`), `action`, `target`, `episode` (None outside)."""
    k = hi - lo
    seg: list[int | None] = [None] * k
    act: list[str | None] = [None] * k
    tgt: list[str | None] = [None] * k
    epi: list[int | None] = [None] * k
    for i, (a, b, action, target, episode) in enumerate(segments):
        a, b = max(a, lo) - lo, min(b, hi) - lo
        if b > a:
            seg[a:b] = [i] * (b - a)
            act[a:b] = [action] * (b - a)
            tgt[a:b] = [target] * (b - a)
            epi[a:b] = [episode] * (b - a)
    return {"segment": seg, "action": act, "target": tgt, "episode": epi}


def rows(segments: list[Segment], session: str) -> list[dict]:
    """The `segments.parquet` rows of `session`."""
    return [{"session": session, "segment": i, "start_frame": a, "end_frame": b, "action": action,
             "target": target, "episode": episode} for i, (a, b, action, target, episode) in enumerate(segments)]
