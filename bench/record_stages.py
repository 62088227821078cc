"""Where a recording's time goes: thread CPU time per stage of the frame loop, in µs per frame.

The loop's calls are wrapped with timers for one recording (`time.thread_time`: CPU time of the recording's
thread, which waiting for a core does not inflate), each stage exclusive of the timed calls it makes (the frames
a flush encodes count as encoding, not as the writer). The chunk worker's thread is timed on its own: its
encoding and poses of each second of frames (`w:encoding`, `w:poses`), its compression and writing of the
chunks (`w:write`) and its thread's whole CPU time (`w:thread`, which includes the other three). Each
timer costs about as much as a small stage on some machines (2 µs per call on a VM), so the cost of timing a
no-op the same way is measured first and taken off every call. `loop` is the remainder: the frame loop's own
work (the servo setpoints, the arrays it hands on, the progress and stop checks) and what the timers cost
beyond that estimate (an uninstrumented recording takes ≈ 20 µs per frame less than the stages add up to).

    from record_stages import stage_times   # bench/record.py prints them beside its ratios
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator

import mujoco

#: the stages, in the order printed: the recording's thread, then the chunk worker's (its encoding and poses of
#: each second of frames, its compression and writing of the chunks, and the total of its thread)
STAGES = ("physics", "vision", "gaze", "behaviour", "poses", "encoding", "writer", "images", "loop",
          "worker encoding", "worker poses", "worker write", "worker thread")


def _timer_cost(clock: Callable[[], float]) -> float:
    """Seconds that one timed call of a no-op adds, as `_timed` wraps it (the minimum of a few tries)."""
    acc: dict[str, float] = defaultdict(float)
    noop = _wrap(lambda: None, "x", acc, clock)
    best = float("inf")
    for _ in range(5):
        acc.clear()
        c = clock()
        for _ in range(2000):
            noop()
        best = min(best, (clock() - c) / 2000)
    return best


_LOCAL = threading.local()  # per thread: the stack of timed calls under way, shared by every wrapper


def _wrap(f: Callable, stage: str, acc: dict[str, float], clock: Callable[[], float],
          calls: dict[str, int] | None = None, cost: list[float] | None = None) -> Callable:
    """`f` timed into `acc[stage]`, exclusive of the timed calls it makes (a drain inside `write_frame` or inside
    an image's logging counts as encoding, not as the writer or the images): each thread's open timed calls are
    a stack, and a call's time (with its timers' `cost[0]`) is taken off its caller's."""
    worker_key = stage if stage.startswith("worker") else "worker " + stage

    def timed(*args, **kwargs):
        # a call on the chunk worker's thread counts as the worker's (`worker <stage>`)
        key = stage if threading.current_thread() is threading.main_thread() else worker_key
        stack = getattr(_LOCAL, "stack", None)
        if stack is None:
            stack = _LOCAL.stack = []
        t = clock()
        acc.setdefault("_first", t)  # the first frame's first timed call: the set-up ends here
        stack.append(0.0)  # the time of the timed calls made inside this one
        try:
            return f(*args, **kwargs)
        finally:
            elapsed = clock() - t
            inner = stack.pop()
            acc[key] += elapsed - inner
            if stack:
                stack[-1] += elapsed + (cost[0] if cost else 0.0)
            if calls is not None:
                calls[key] += 1
    return timed


@contextlib.contextmanager
def _timed(cost: float) -> Iterator[tuple[dict[str, float], dict[str, int]]]:
    from sensorimotor.recorder.behaviours.babbling import BabblingBehaviour
    from sensorimotor.recorder.log import frame_records, log_writer
    from sensorimotor.recorder.loop import frame_loop
    from sensorimotor.recorder.perception.aruco import ArucoCamera
    from sensorimotor.recorder.perception.gaze import GazeController
    from sensorimotor.recorder.perception.vision import Camera
    from sensorimotor.recorder.world.world import World

    try:  # (absent before issue 20: the same table for the code before it)
        from sensorimotor.recorder.log.chunk_worker import ChunkWorker
    except ImportError:
        ChunkWorker = None
    FrameBatch = getattr(frame_records, "FrameBatch", None)
    SessionLog = log_writer.SessionLog

    acc: dict[str, float] = defaultdict(float)
    calls: dict[str, int] = defaultdict(int)
    # (owner, attribute, stage), each timed exclusive of the others it calls.
    patches = [(mujoco, "mj_step", "physics"), (mujoco, "mj_kinematics", "physics"),
               (Camera, "observe", "vision"), (ArucoCamera, "observe", "vision"), (Camera, "pixels", "gaze"),
               (GazeController, "update", "gaze"), (BabblingBehaviour, "step", "behaviour"),
               (World, "local_poses", "poses"), (World, "local_pose_state", "poses"),
               (World, "local_poses_many", "poses"), (FrameBatch, "add", "encoding"),
               (FrameBatch, "drain", "encoding"), (FrameBatch, "encode", "encoding"),
               (SessionLog, "write_frame", "writer"), (SessionLog, "close", "_close"),
               (frame_loop._Shooter, "take", "images"), (ChunkWorker, "_write", "worker write")]
    patches = [(o, n, st) for o, n, st in patches if o is not None and n in o.__dict__]
    patches.append((frame_records.FrameRecords, "encode", "encoding"))  # the per-frame encoder (before the batch)
    saved = [(owner, name, owner.__dict__[name]) for owner, name, _ in patches]
    for owner, name, stage in patches:
        setattr(owner, name, _wrap(getattr(owner, name), stage, acc, time.thread_time, calls, [cost]))
    if ChunkWorker is not None and "_run" in ChunkWorker.__dict__:  # the worker thread's total CPU time
        run = ChunkWorker.__dict__["_run"]
        saved.append((ChunkWorker, "_run", run))

        def timed_run(self):
            try:
                run(self)
            finally:
                acc["worker total"] += time.thread_time()

        ChunkWorker._run = timed_run
    try:
        yield acc, calls
    finally:
        for owner, name, f in saved:
            setattr(owner, name, f)


def stage_times(record: Callable[[], object], frames: int) -> dict[str, float]:
    """µs of thread CPU per frame in each of `STAGES` while `record()` records `frames` frames."""
    cost = _timer_cost(time.thread_time)
    with _timed(cost) as (acc, calls):
        t0 = time.thread_time()
        record()
        total = time.thread_time() - t0
    setup = acc.pop("_first", t0) - t0
    worker_total = acc.pop("worker total", 0.0)
    net = {k: max(0.0, acc[k] - calls[k] * cost) for k in acc}
    close = net.pop("_close", 0.0)
    timers = sum(n for k, n in calls.items() if not k.startswith("worker")) * cost
    # The loop: what is left of the recording thread's time once the set-up (building the world, planning:
    # until the first timed call) and the closing of the file are set aside.
    inner = sum(v for k, v in net.items() if not k.startswith("worker"))
    net["loop"] = max(0.0, total - timers - inner - close - setup)
    net["worker thread"] = worker_total
    return {k: net.get(k, 0.0) / frames * 1e6 for k in STAGES}


def format_stages(rows: dict[str, dict[str, float]]) -> str:
    """A table: one column per stage, one row per mode, µs per frame."""
    width = max(len(k) for k in rows) + 2
    head = "µs/frame".ljust(width) + " ".join(f"{s.replace('worker ', 'w:'):>9s}" for s in STAGES)
    lines = [head] + [name.ljust(width) + " ".join(f"{v[s]:9.1f}" for s in STAGES) for name, v in rows.items()]
    return "\n".join(lines)


__all__ = ["STAGES", "format_stages", "stage_times"]
