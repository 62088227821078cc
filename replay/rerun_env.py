"""Rerun without analytics, for every Rerun call of ours (DESIGN §11: nothing phones home).

The in-process SDK (`rerun.RecordingStream`: save, gRPC sinks) collects no analytics; the `rerun` binary
does (`rrd merge`, the spawned viewer): on first use it writes ``~/.config/rerun/analytics.json`` and queues
events in ``~/.local/share/rerun/analytics/``. We start it with ``XDG_CONFIG_HOME`` pointing at a private
temp folder (mode 0700, removed at exit) whose ``rerun/analytics.json`` says ``analytics_enabled: false``
(what ``rerun analytics disable`` writes), so nothing is written to the home folder and nothing is sent.
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sensorimotor.paths import private_tempdir

_CONFIG: Path | None = None


def _config_home() -> Path:
    global _CONFIG
    if _CONFIG is None or not (_CONFIG / "rerun" / "analytics.json").is_file():
        home = private_tempdir("sensorimotor-rerun-")
        (home / "rerun").mkdir()
        (home / "rerun" / "analytics.json").write_text(json.dumps({
            "analytics_enabled": False, "analytics_id": "sensorimotor-disabled", "metadata": {},
            "config_file_path": str(home / "rerun" / "analytics.json"), "data_dir_path": str(home / "data")}))
        atexit.register(shutil.rmtree, home, True)
        _CONFIG = home
    return _CONFIG


def rerun_env() -> dict[str, str]:
    """The environment to run the `rerun` binary in: ours, with Rerun's analytics off."""
    return {**os.environ, "XDG_CONFIG_HOME": str(_config_home())}


@contextmanager
def analytics_off() -> Iterator[None]:
    """Around an SDK call that starts the `rerun` binary itself (`spawn`): the same environment."""
    old = os.environ.get("XDG_CONFIG_HOME")
    os.environ["XDG_CONFIG_HOME"] = str(_config_home())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("XDG_CONFIG_HOME", None)
        else:
            os.environ["XDG_CONFIG_HOME"] = old
