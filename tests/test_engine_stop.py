"""The local engine stops its workers at once when the caller stops (a failed item, Ctrl-C, a `break`): items
already handed to a worker are not run to their end."""

from __future__ import annotations

import os
import signal
import time

import pytest

from sensorimotor.engine import LocalEngine


def _item(x: int) -> int:
    if x == 0:
        raise ValueError("item 0 failed")
    time.sleep(60)  # what a shutdown(wait=True) would sit through
    return x


def _pid(x: int) -> tuple[int, int]:
    if x:
        time.sleep(60)
    return x, os.getpid()


def test_a_failed_item_stops_the_running_ones():
    t0 = time.monotonic()
    with pytest.raises(ValueError, match="item 0 failed"):
        list(LocalEngine(2).map(_item, [0, 1, 2, 3]))
    assert time.monotonic() - t0 < 20


def test_a_caller_that_stops_reading_stops_the_workers():
    t0 = time.monotonic()
    results = LocalEngine(2).map(_pid, [0, 1, 2])
    _, worker = next(results)
    results.close()  # what a `break` or an exception in the caller does
    assert time.monotonic() - t0 < 20
    with pytest.raises(ProcessLookupError):
        os.kill(worker, 0)  # the worker is gone (terminated, then reaped)


def test_workers_ignore_sigint():
    """A terminal's Ctrl-C reaches every worker; only the parent acts on it (a worker would print a traceback or,
    inside an MLP fit, swallow it)."""
    assert list(LocalEngine(2).map(_handler, [0, 1])) == [signal.SIG_IGN, signal.SIG_IGN]


def _handler(_x: int):
    return signal.getsignal(signal.SIGINT)
