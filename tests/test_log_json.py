"""`--log-json`: progress and errors as JSON lines, for logs and pipelines."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.console import LOG_JSON_ENV


def json_lines(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def test_progress_and_errors_as_json_lines(tmp_path, monkeypatch):
    monkeypatch.setenv(LOG_JSON_ENV, "0")  # restored after the test: the flag sets it for the process
    runner = CliRunner()
    result = runner.invoke(app, ["--log-json", "record", "babble", "--duration", "2", "-o", str(tmp_path / "a.mcap")])
    assert result.exit_code == 0, result.output
    records = json_lines(result.output)
    assert records[-1]["event"] == "done" and records[-1]["completed"] == 50 and records[-1]["total"] == 50
    assert all(r["level"] == "info" and "time" in r for r in records)
    result = runner.invoke(app, ["--log-json", "record", "babble", "--arm", "x", "-o", str(tmp_path / "b.mcap")])
    assert result.exit_code == 2
    (err,) = json_lines(result.output)
    assert err == {"time": err["time"], "level": "error", "exit_code": 2,
                   "message": "unknown arm 'x': choose one of left, right"}
