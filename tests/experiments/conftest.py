"""Quick experiment runs through the CLI, each made once per test session (they take about a minute)."""

from __future__ import annotations

import json
import re
import sys
import types
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the _hmm_oracle helper beside this file


# `cli` and `quick_run` (one quick run per experiment per test run) are in tests/conftest.py: tests/test_ray.py
# reuses the same runs.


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
