"""Quick experiment runs through the CLI, each made once per test session (they take about a minute)."""

from __future__ import annotations

import fcntl
import json
import os
import re
import types
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from sensorimotor.experiments.cli import register


@pytest.fixture(scope="session")
def cli():
    """invoke(*args) -> click Result of `sensorimotor experiment ...` (a fresh app with only this group)."""
    app = typer.Typer()
    register(app)
    runner = CliRunner()

    def invoke(*args):
        return runner.invoke(app, ["experiment", *[str(a) for a in args]])

    return invoke


@pytest.fixture(scope="session")
def quick_run(tmp_path_factory, cli):
    """Factory: the folder of `experiment run NAME --quick --jobs 2` (seed 0), run once per name and test run —
    also across pytest-xdist workers, which share the folder (a file lock makes the others wait)."""
    uid = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    root = tmp_path_factory.getbasetemp().parent / f"experiments-{uid}" if uid else \
        tmp_path_factory.getbasetemp() / "experiments"
    root.mkdir(parents=True, exist_ok=True)

    def make(name: str) -> Path:
        out = root / name
        with open(root / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not (out / "results.json").is_file():
                res = cli("run", name, "--quick", "-o", out, "--jobs", "2", "--quiet", "--force")
                assert res.exit_code == 0, res.output
        return out

    return make


def results(folder: Path) -> dict:
    return json.loads((folder / "results.json").read_text())


def report_row(folder: Path, label: str) -> list[str]:
    """The cells after the first of the report's table row that starts with `label`."""
    for line in (folder / "report.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0] == label:
            return cells[1:]
    raise AssertionError(f"no row {label!r} in {folder / 'report.md'}")


def number(cell: str) -> float:
    """The first number of a report cell ("96.8 %" -> 96.8, "1,234" -> 1234)."""
    m = re.search(r"-?\d[\d,]*(?:\.\d+)?", cell)
    assert m, cell
    return float(m.group(0).replace(",", ""))


@pytest.fixture(scope="session")
def exp():
    """Helpers to read an experiment folder: results, report_row, number."""
    return types.SimpleNamespace(results=results, report_row=report_row, number=number)
