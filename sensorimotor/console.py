"""Shared CLI plumbing: error formatting, output checks, durations, progress.

Every package's `cli.py` uses these so that all commands behave alike: one-line errors, exit 2 for
usage errors and 1 for failures, `--force` to overwrite, rich progress bars that `--quiet` silences.
"""

from __future__ import annotations

import functools
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import typer
from rich.console import Console

from sensorimotor.errors import OutputExistsError, SensorimotorError, UsageError

F = TypeVar("F", bound=Callable[..., Any])

err_console = Console(stderr=True, highlight=False, soft_wrap=True)
out_console = Console(highlight=False, soft_wrap=True)

_DURATION = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*(ms|s|m|min|h)?\s*$")
_UNIT_S = {None: 1.0, "s": 1.0, "ms": 1e-3, "m": 60.0, "min": 60.0, "h": 3600.0}


def parse_duration(text: str) -> float:
    """Parse `90`, `90s`, `1.5m`, `10m`, `1h`, `250ms` into seconds (> 0)."""
    m = _DURATION.match(str(text))
    if not m:
        raise UsageError(f"invalid duration {text!r}: use a positive number with an optional unit ms, s, m or h "
                         "(e.g. 90, 90s, 10m, 1h)")
    seconds = float(m.group(1)) * _UNIT_S[m.group(2)]
    if seconds <= 0:
        raise UsageError(f"invalid duration {text!r}: it must be greater than 0")
    return seconds


def check_output(path: Path, force: bool, *, kind: str = "file") -> Path:
    """Refuse to overwrite `path` unless `force`; check that its folder can be written."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"output {kind} {str(path)!r} exists: pass --force to overwrite it")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.exists():
        raise UsageError(f"cannot write {str(path)!r}: folder {str(parent)!r} does not exist")
    if not _writable(parent):
        raise UsageError(f"cannot write {str(path)!r}: folder {str(parent)!r} is not writable")
    return path


def _writable(folder: Path) -> bool:
    import os

    return os.access(folder, os.W_OK | os.X_OK)


def fail(message: str, code: int = 1) -> None:
    """Print one line to stderr and exit."""
    err_console.print(f"[bold red]error:[/] {message}", markup=True)
    raise typer.Exit(code)


def guarded(func: F) -> F:
    """Turn the project's exceptions into one-line messages and exit codes (2 usage, 1 failure)."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except SensorimotorError as exc:
            fail(_one_line(str(exc)), exc.exit_code)
        except KeyboardInterrupt:
            err_console.print("interrupted")
            raise typer.Exit(130) from None

    return wrapper  # type: ignore[return-value]


def _one_line(text: str) -> str:
    return " ".join(text.split()) if "\n" in text else text


def make_progress(quiet: bool = False, *, transient: bool = False) -> Any:
    """A rich Progress with bar, rate and ETA, writing to stderr; disabled when `quiet` or not a TTY-less CI."""
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    return Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        console=err_console,
        disable=quiet,
        transient=transient,
    )


def is_tty() -> bool:
    return sys.stderr.isatty()
