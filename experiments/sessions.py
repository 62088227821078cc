"""Recording what an experiment needs: babbling sessions fanned out through the engine, conversion, transitions.

Session files are named by what they are (``left-rw-s10003.mcap``), never by wall-clock, and the transitions an
experiment trains on are ordered by that name's seed and the frame — not by session id, which hashes the file
(and its wall-clock start), so that the same seed gives the same training sets.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: At most this many sessions in the first round, which measures the detection rate that sizes the next rounds
#: (fewer when `FIRST_GUESS_RATE` detections per simulated second would already give enough samples).
FIRST_ROUND = 4
FIRST_GUESS_RATE = 2.5


@dataclass(frozen=True)
class SessionSpec:
    """One babbling session to record (the `BabbleConfig` fields an experiment varies)."""

    arm: str
    strategy: str
    duration: float
    seed: int
    tool: bool = False

    @property
    def file(self) -> str:
        return f"{self.arm}-{self.strategy}{'-tool' if self.tool else ''}-s{self.seed}.mcap"


def _record(item: tuple[dict[str, Any], str]) -> dict[str, Any]:
    """Engine entry point (module level, picklable): record one session, return its summary."""
    from sensorimotor.recorder.session import BabbleConfig, record_session

    spec, path = item
    s = record_session(BabbleConfig(**spec), path)
    return {"file": Path(path).name, **spec, "frames": s.frames, "detections": s.detections,
            "duration_recorded": s.duration}


def record_sessions(run: Any, specs: list[SessionSpec], folder: Path, description: str, *, task: Any = None,
                    weight: Any = None) -> list[dict[str, Any]]:
    """Record `specs` into `folder` in parallel (the run's engine); summaries in the order of `specs`.
    `task`/`weight`: advance an existing progress task by `weight(summary)` per session (see `Run.map`)."""
    folder.mkdir(parents=True, exist_ok=True)
    items = [(asdict(s), str(folder / s.file)) for s in specs]
    return run.map(_record, items, description, info=lambda r: f"{r['file']}: {r['detections']} detections",
                   task=task, weight=weight)


def record_until(run: Any, folder: Path, *, arm: str, strategy: str, tool: bool, samples: int, session_s: float,
                 first_seed: int, description: str) -> list[dict[str, Any]]:
    """Record sessions with seeds `first_seed`, `first_seed + 1`, ... in rounds until they hold `samples`
    detections of the effector (each a babbling sample; one per session more, since a session's first frame
    has no previous command). The rounds depend only on what was recorded, not on the number of workers."""
    done: list[dict[str, Any]] = []
    seed = first_seed

    def samples_of(r: dict[str, Any]) -> int:
        return max(0, r["detections"] - 1)

    # One task counted in samples across the rounds (a task per round counted sessions, and its label kept the
    # count from before the round: "0/1,200 samples: done").
    task = run.progress.add_task(f"{run.name}: {description} (samples)", total=samples, info="")
    while True:
        have = sum(samples_of(r) for r in done)
        need = samples - have
        if need <= 0:
            return done
        seconds = sum(r["duration_recorded"] for r in done)
        if not done:
            n = min(FIRST_ROUND, math.ceil(need / (FIRST_GUESS_RATE * session_s)))
        else:
            rate = max(have / seconds if seconds else 0.0, 0.05)
            n = max(1, math.ceil(1.02 * need / (rate * session_s)))
        specs = [SessionSpec(arm, strategy, session_s, seed + i, tool) for i in range(n)]
        seed += n
        done += record_sessions(run, specs, folder, description, task=task, weight=samples_of)


def convert_sessions(run: Any, files: list[Path], out: Path, description: str) -> None:
    """Convert `files` into the dataset `out` (the run's engine and jobs), with a progress task."""
    from sensorimotor.datasets import ConvertConfig, convert
    from sensorimotor.errors import InputFileError

    advance = run.task(description, len(files))
    report = convert(ConvertConfig(inputs=tuple(files), out=out, jobs=run.options.jobs, engine=run.options.engine),
                     on_file=lambda o: advance(1, o.path.name))
    if report.failed:
        raise InputFileError(report.failed[0].reason or f"{report.failed[0].path}: cannot be converted")


def ordered_transitions(ds: Any, state: str, motor: str, history: int, *, where: str, files: list[str]) -> Any:
    """Transitions of `where`, ordered by the position of their session's source file in `files`, then frame.

    Raises:
        SensorimotorError: a selected session's file is not in `files`.
    """
    from sensorimotor.errors import SensorimotorError

    tr = ds.transitions(state, motor, history, where=where)
    by_id = dict(zip(ds.sessions.column("session").to_pylist(), ds.sessions.column("source_file").to_pylist()))
    rank = {f: i for i, f in enumerate(files)}
    missing = sorted({by_id[s] for s in np.unique(tr.session)} - set(rank))
    if missing:
        raise SensorimotorError(f"dataset {ds.root} holds session file {missing[0]!r} this experiment did not record")
    r = np.array([rank[by_id[s]] for s in tr.session], dtype=np.int64)
    return tr.select(np.lexsort((tr.frame, r)))


def session_ids(ds: Any) -> dict[str, str]:
    """source file name -> session id."""
    return dict(zip(ds.sessions.column("source_file").to_pylist(), ds.sessions.column("session").to_pylist()))
