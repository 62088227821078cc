"""Ending a recording cleanly on Ctrl-C or SIGTERM: the signal sets a flag that the frame loop checks.

No heavy import here: the `record` command routes the signals before it imports MuJoCo, so that a Ctrl-C
during the start-up still leaves a complete file (interrupted=true).
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

from sensorimotor import interrupts


class StopFlag:
    """Set by SIGINT/SIGTERM (see `stop_on_signals`); the frame loop ends cleanly when it is set."""

    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self) -> bool:
        return self.signal is not None


@contextlib.contextmanager
def stop_on_signals(flag: StopFlag) -> Iterator[StopFlag]:
    """Route SIGINT and SIGTERM to `flag` while the block runs, then restore the previous handlers."""

    def handler(signum: int, _frame: object) -> None:
        flag.signal = signum

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    if (early := interrupts.received()) is not None:  # a Ctrl-C whose KeyboardInterrupt a finaliser swallowed
        flag.signal = early
    try:
        yield flag
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
