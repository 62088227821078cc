"""An experiment's replay: recorded sessions with the experiment's pairs overlaid and its annotations (a stage)."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sensorimotor.experiments.runner import Run


def write_replay(run: Run, dataset: Path, sessions: list[str], models: list[Path], annotations: tuple[Any, ...],
                 deps: list[str], stage: str = "replay") -> str:
    """The `replay` stage: ``replay/replay.rrd`` with the sessions (by file name), the pairs' overlays (and their
    competition when there are several) and the annotations. Returns its path relative to the run folder.
    An experiment with a second replay names its stage (and folder) `stage`."""
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.replay import ReplayConfig, replay

    params = {"sessions": sessions, "models": [str(Path(m).relative_to(run.folder)) for m in models],
              "annotations": [asdict(a) for a in annotations]}

    def make(folder: Path) -> dict[str, str]:
        ids = session_ids(open_dataset(dataset))
        advance = run.task(stage, 1)
        replay(ReplayConfig(dataset, sessions=tuple(ids[f] for f in sessions), models=tuple(models),
                            out=folder / "replay.rrd", annotations=annotations))
        advance(1, "replay.rrd")
        return {"file": f"{stage}/replay.rrd"}

    return run.stage(stage, params, make, deps=deps)["file"]
