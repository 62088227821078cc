"""sensorimotor.replay: sessions (MCAP or dataset) and model-pair overlays -> Rerun recordings.

Public API::

    from sensorimotor.replay import ReplayConfig, replay
    replay(ReplayConfig(Path("ds"), models=(Path("model"),), out=Path("ds.rrd")))

Rerun is imported only inside this package, and only when a replay runs (the names below are imported on
first use, and `cli.py` imports them inside the command).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sensorimotor._lazy import lazy_package

_EXPORTS = {**dict.fromkeys(("ReplayConfig", "ReplayResult", "replay"), "sensorimotor.replay.recording"),
            "Annotation": "sensorimotor.replay.annotations"}

if TYPE_CHECKING:
    from sensorimotor.replay.annotations import Annotation
    from sensorimotor.replay.recording import ReplayConfig, ReplayResult, replay

lazy_package(__name__)

__all__ = ["Annotation", "ReplayConfig", "ReplayResult", "replay"]
