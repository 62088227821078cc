"""sensorimotor.replay: sessions (MCAP or dataset) and model-pair overlays -> Rerun recordings.

Public API::

    from sensorimotor.replay import ReplayConfig, replay
    replay(ReplayConfig(Path("ds"), models=(Path("model"),), out=Path("ds.rrd")))

Rerun is imported only inside this package (and only when a replay runs: `cli.py` imports it lazily).
"""

from sensorimotor.replay.annotations import Annotation
from sensorimotor.replay.recording import ReplayConfig, ReplayResult, replay

__all__ = ["Annotation", "ReplayConfig", "ReplayResult", "replay"]
