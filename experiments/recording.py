"""Recording sessions of any kind for an experiment, until they hold enough usable transitions.

`sessions.record_until` counts marker detections of babbling sessions; the experiments of issue 13 need
*transitions* — runs of consecutive detected frames as long as the history depth — of any session kind
(babbling, kinesthetic teaching, test trajectories). Here each round of sessions is converted into a scratch
dataset in the system temp folder and its transitions are counted there; the experiment's own dataset is made
later from the same files. The rounds depend only on what was recorded, never on the number of workers.

Session files are named by what they are (``robot-s1000.mcap``, ``teacher-test-s6001-60s.mcap``), never by
wall-clock, so the same seed gives the same files in the same order.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

#: Sessions of the first round, which measures the rate of usable transitions that sizes the next rounds.
FIRST_ROUND = 4


@dataclass(frozen=True)
class Count:
    """What counts as a usable transition: a state set, a motor set and a history depth (DESIGN §5)."""

    state: str
    motor: str
    history: int


def _record(item: tuple[Any, str]) -> dict[str, Any]:
    """Engine entry point (module level, picklable): record one session of any kind, return its summary."""
    from sensorimotor.recorder.loop.frame_loop import record

    cfg, path = item
    s = record(cfg, path)
    return {"file": Path(path).name, "kind": cfg.kind, "seed": cfg.seed, "frames": s.frames,
            "detections": s.detections, "duration_recorded": s.duration}


class Counter:
    """A scratch dataset (system temp folder) that counts each converted file's usable transitions."""

    def __init__(self, run: Any, count: Count):
        self.run = run
        self.count = count
        self.tmp = Path(tempfile.mkdtemp(prefix="sensorimotor-count-"))
        self.ds = self.tmp / "ds"

    def __call__(self, paths: list[Path]) -> dict[str, int]:
        """file name -> usable transitions, for `paths` (converted into the scratch dataset first)."""
        import numpy as np

        from sensorimotor.datasets import ConvertConfig, convert, open_dataset
        from sensorimotor.errors import InputFileError

        report = convert(ConvertConfig(inputs=tuple(paths), out=self.ds, jobs=self.run.options.jobs,
                                       engine=self.run.options.engine))
        if report.failed:
            raise InputFileError(report.failed[0].reason or f"{report.failed[0].path}: cannot be converted")
        ds = open_dataset(self.ds)
        by_file = dict(zip(ds.sessions.column("source_file").to_pylist(), ds.sessions.column("session").to_pylist()))
        ids = [by_file[p.name] for p in paths]
        where = "session IN (" + ", ".join(f"'{s}'" for s in ids) + ")"
        c = self.count
        tr = ds.transitions(c.state, c.motor, c.history, where=where)
        n = dict(zip(*np.unique(tr.session, return_counts=True)))
        return {p.name: int(n.get(s, 0)) for p, s in zip(paths, ids)}

    def close(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)


def record_configs(run: Any, items: list[tuple[Any, Path]], description: str) -> list[dict[str, Any]]:
    """Record `(config, path)` items in parallel (the run's engine); summaries in the order of `items`."""
    for _, path in items:
        path.parent.mkdir(parents=True, exist_ok=True)
    return run.map(_record, [(cfg, str(path)) for cfg, path in items], description,
                   info=lambda r: f"{r['file']}: {r['detections']} detections")


def record_pool(run: Any, folder: Path, make: Callable[[int, float], Any], *, label: str, count: Count, need: int,
                session_s: float, first_seed: int, description: str, seed_block: int | None = None
                ) -> list[dict[str, Any]]:
    """Record sessions `make(seed, session_s)` with seeds `first_seed`, `first_seed + 1`, ... in rounds until
    together they hold `need` usable transitions. Summaries (with each file's count) in seed order. With
    `seed_block`, a RecordingError rather than a seed at or past `first_seed + seed_block`."""
    counter = Counter(run, count)
    done: list[dict[str, Any]] = []
    seed = first_seed
    try:
        while True:
            have = sum(r["transitions"] for r in done)
            if have >= need:
                return done
            seconds = sum(r["duration_recorded"] for r in done)
            if not done:
                n = FIRST_ROUND
            else:
                rate = max(have / seconds if seconds else 0.0, 0.05)
                n = max(1, math.ceil(1.05 * (need - have) / (rate * session_s)))
            if seed_block is not None and seed + n > first_seed + seed_block:
                from sensorimotor.errors import RecordingError

                raise RecordingError(f"{description}: {need:,} transitions need seeds past the training block "
                                     f"{first_seed}–{first_seed + seed_block - 1}")
            items = [(make(seed + i, session_s), folder / f"{label}-s{seed + i}.mcap") for i in range(n)]
            seed += n
            summaries = record_configs(run, items, f"{description} ({have:,}/{need:,} transitions)")
            counts = counter([p for _, p in items])
            done += [{**s, "transitions": counts[s["file"]]} for s in summaries]
    finally:
        counter.close()


def record_each(run: Any, folder: Path, make: Callable[[int, float], Any], *, label: str, count: Count, need: int,
                seeds: list[int], duration: float, description: str, max_doublings: int = 6) -> list[dict[str, Any]]:
    """Record one session per seed, each holding at least `need` usable transitions: a session that falls short
    is recorded again from the same seed for twice as long (the seed fixes the beginning, so the longer session
    starts like the shorter one). Summaries in the order of `seeds`.

    Raises:
        SensorimotorError: a seed still falls short after `max_doublings` doublings.
    """
    from sensorimotor.errors import SensorimotorError

    counter = Counter(run, count)
    out: dict[int, dict[str, Any]] = {}
    pending = {s: float(duration) for s in seeds}
    try:
        for _ in range(max_doublings + 1):
            if not pending:
                break
            items = [(make(s, d), folder / f"{label}-s{s}-{d:g}s.mcap") for s, d in pending.items()]
            summaries = record_configs(run, items, description)
            counts = counter([p for _, p in items])
            for (seed, d), s in zip(list(pending.items()), summaries):
                s = {**s, "transitions": counts[s["file"]]}
                if s["transitions"] >= need:
                    out[seed] = s
                    del pending[seed]
                else:
                    (folder / s["file"]).unlink()
                    pending[seed] = 2 * d
        if pending:
            seed, d = next(iter(pending.items()))
            raise SensorimotorError(f"{label} session with seed {seed} holds fewer than {need} usable transitions "
                                    f"even when recorded for {d / 2:g} s")
    finally:
        counter.close()
    return [out[s] for s in seeds]


def config_dict(cfg: Any) -> dict[str, Any]:
    """A session config as a plain dict (for the stage keys and the results)."""
    return {"kind": cfg.kind, **asdict(cfg)}
