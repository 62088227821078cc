"""The one rule for a session's seed, shared by the recorder (before it writes) and the log reader.

A seed is stored as text in the MCAP `session` record and as an int64 column in the dataset, so the range is
that of a non-negative int64: what the recorder accepts, the reader and `convert` accept too.
"""

from __future__ import annotations

from sensorimotor.errors import UsageError

#: Largest seed: an int64 in the dataset's `seed` column.
SEED_MAX = 2**63 - 1


def seed_ok(value: object) -> bool:
    """Whether `value` is a valid seed: an int (not a bool) in 0..SEED_MAX."""
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= SEED_MAX


def check_seed(value: object, *, flag: str = "seed", high: int = SEED_MAX) -> int:
    """`value` if it is an integer in 0..`high`; else a `UsageError` naming the value and the range."""
    if not (seed_ok(value) and value <= high):  # type: ignore[operator]
        raise UsageError(f"invalid {flag} {value!r}: use an integer from 0 to {high}")
    return value  # type: ignore[return-value]
