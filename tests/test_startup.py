"""The CLI starts at once: no heavy library at import or for any `--help`; a recording exists from the start.

The timing itself is measured by `bench/startup.py` (no timed assertions in tests).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

from typer.testing import CliRunner

HEAVY = ("sklearn", "skops", "mujoco", "scipy", "pyarrow", "duckdb", "rerun")


def _loaded_after(code: str) -> list[str]:
    probe = (f"import sys\n{code}\n"
             f"print(__import__('json').dumps(sorted({{m.split('.')[0] for m in sys.modules}} & {set(HEAVY)!r})))")
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_importing_the_cli_loads_no_heavy_library():
    assert _loaded_after("import sensorimotor.cli") == []


def test_no_help_and_no_version_loads_a_heavy_library():
    code = """
import typer
from typer.testing import CliRunner
from sensorimotor.cli import app

def walk(group, prefix):
    for name, cmd in group.commands.items():
        yield [*prefix, name]
        if getattr(cmd, "commands", None):
            yield from walk(cmd, [*prefix, name])

runner = CliRunner()
lines = [["--help"], ["--version"]] + [[*c, "--help"] for c in walk(typer.main.get_command(app), [])]
assert len(lines) > 12, lines
for line in lines:
    result = runner.invoke(app, line)
    assert result.exit_code == 0, (line, result.output)
"""
    assert _loaded_after(code) == []


def test_the_package_namespaces_still_export_their_api():
    from sensorimotor import datasets, replay, training

    assert datasets.convert.__module__ == "sensorimotor.datasets.convert" and callable(datasets.convert)
    assert training.load_pair.__name__ == "load_pair" and replay.ReplayConfig.__name__ == "ReplayConfig"
    assert {"open_dataset", "FEATURE_SETS"} <= set(dir(datasets))
    for package in (datasets, training, replay):
        for name in package.__all__:
            assert getattr(package, name) is not None, (package.__name__, name)


def test_ctrl_c_during_start_up_still_leaves_a_complete_file(tmp_path, monkeypatch):
    from sensorimotor.cli import app
    from sensorimotor.recorder.log.inspect import inspect_file
    from sensorimotor.recorder.loop.session import BabbleConfig

    validate = BabbleConfig.validate

    def interrupted_during_set_up(self):  # the signal arrives after the flag is armed, before any frame
        os.kill(os.getpid(), signal.SIGINT)
        return validate(self)

    monkeypatch.setattr(BabbleConfig, "validate", interrupted_during_set_up)
    out = tmp_path / "early.mcap"
    result = CliRunner().invoke(app, ["record", "babble", "--duration", "10s", "-q", "-o", str(out)])
    assert result.exit_code == 130, result.output
    report = inspect_file(out)
    assert report.complete and report.session["kind"] == "babble"
    assert report.session_end["interrupted"] is True and report.session_end["frames"] == 0
