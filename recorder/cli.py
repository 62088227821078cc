"""`sensorimotor record ...` and `sensorimotor inspect`."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the recorder's commands to the root CLI."""
