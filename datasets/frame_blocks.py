"""Frames grouped with numpy from the bulk decoder's segments (`recorder.log.bulk_walk.BulkSegment`), for `ingest`.

A walk batch of our session holds about 1,800 frames of three bulk topics (joint states, joint command, markers),
yielded as one segment (arrays in file order) where no message of it was left to the general decoder. The log
times are checked (never backwards), and consecutive messages of one log time form a frame, which takes the last
message of each topic at that time: what `ingest`'s message loop does one message at a time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sensorimotor.recorder.log.bulk_walk import BulkSegment


@dataclass
class Grouping:
    """The frames of a segment. Messages in file order: time (n,) int64 ns, run (n,) their batch in the segment's
    batches, row (n,) in that batch, topic (n,) code. Frames: start (G + 1,) the first message of each (and n),
    time (G,); last[k] (G,) the message of topic k each frame takes (-1: none); `continues`: the first frame is
    the one open before the segment; `backwards`: a log time goes backwards (no frames then: G = 0)."""

    time: np.ndarray
    run: np.ndarray
    row: np.ndarray
    topic: np.ndarray
    start: np.ndarray
    group_time: np.ndarray
    last: list[np.ndarray]
    continues: bool
    backwards: bool = False


def group(seg: BulkSegment, topics: tuple[str, ...], open_time: int | None, is_open: bool = True) -> Grouping:
    """Group the messages of `seg` into frames (topic codes: indices into `topics`, which holds every topic of
    `seg`); `open_time` is the log time of the last message before them (None: nothing read yet), `is_open`
    whether a frame is open at that time (messages of `seg` at that time continue it)."""
    code = np.array([topics.index(t) if t in topics else -1 for t in seg.topics], np.intp)  # (-1: none of its)
    time, run, row, topic = seg.log_times, seg.batch, seg.index, code[seg.topic]
    n = len(time)
    before = np.empty(n, np.int64)
    before[0] = time[0] if open_time is None else open_time
    before[1:] = time[:-1]
    if (time < before).any():
        return Grouping(time, run, row, topic, np.zeros(1, np.intp), time[:0], [], False, backwards=True)
    new = time != before
    if open_time is None or not is_open:
        new[0] = True
    gid = np.cumsum(new) - int(new[0])
    groups = int(gid[-1]) + 1
    last = []
    for k in range(len(topics)):
        idx = np.flatnonzero(topic == k)
        out = np.full(groups, -1, np.intp)
        if len(idx):
            g = gid[idx]
            final = np.append(g[1:] != g[:-1], True)  # the last message of the topic in each frame
            out[g[final]] = idx[final]
        last.append(out)
    heads = np.flatnonzero(np.append(True, gid[1:] != gid[:-1]))
    return Grouping(time, run, row, topic, np.append(heads, n), time[heads], last, not bool(new[0]))


def frame_numbers(marker_frame: np.ndarray, has: np.ndarray, next_frame: int) -> np.ndarray:
    """(n,) int64 frame numbers of n consecutive frames: a frame's markers message's number where it has one
    (`has`), else the frame before's plus one (`next_frame` for the first)."""
    n = len(has)
    at = np.arange(n)
    last = np.maximum.accumulate(np.where(has, at, -1))
    base = np.where(last >= 0, marker_frame[np.maximum(last, 0)], next_frame - 1)
    return base + np.where(last >= 0, at - last, at + 1)
