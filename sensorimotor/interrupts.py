"""The first Ctrl-C, remembered: a KeyboardInterrupt raised while a finaliser or callback runs is swallowed by Python
("Exception ignored in ..."), and a recording started after it would then run to its end. The CLI installs
`remember` as the SIGINT handler before anything else; `record` asks `received()` when it routes its own signals."""

from __future__ import annotations

import signal

_received: int | None = None


def remember(signum: int, _frame: object) -> None:
    """Python's own behaviour (KeyboardInterrupt), plus a note that the signal came."""
    global _received
    _received = signum
    raise KeyboardInterrupt


def install() -> None:
    signal.signal(signal.SIGINT, remember)


def received() -> int | None:
    """The signal number of a Ctrl-C seen since `install`, or None."""
    return _received
