"""An experiment's `replay.rrd`: recorded sessions with the experiment's pairs overlaid and its annotations."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sensorimotor.experiments.runner import Run


def write_replay(run: Run, dataset: Path, files: list[str], sessions: list[str], models: list[Path],
                 annotations: tuple[Any, ...]) -> str:
    """`replay.rrd`: the given sessions with the pairs' overlays (competition between the arms) and annotations."""
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.replay import ReplayConfig, replay

    ids = session_ids(open_dataset(dataset))
    out = run.folder / "replay.rrd"
    advance = run.task("replay", 1)
    replay(ReplayConfig(dataset, sessions=tuple(ids[f] for f in sessions), models=tuple(models), out=out,
                        force=True, annotations=annotations))
    advance(1, out.name)
    return out.name
