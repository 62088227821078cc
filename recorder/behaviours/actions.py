"""The actions on objects that sessions label, and the checks of the object sessions' options (NumPy only,
so that the CLI checks them before the heavy imports)."""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from sensorimotor.errors import UsageError

#: The labelled actions on objects (thesis 4.3.5; withdraw is also demonstrated, as an extension).
ACTIONS = ("approach", "displace", "withdraw")
#: What `--action` accepts: one action for every episode, or `mixed` (drawn per episode).
ACTION_CHOICES = (*ACTIONS, "mixed")
OBJECT_COUNTS = (1, 2)
MAX_EPISODES = 100_000


def object_names(n: int) -> tuple[str, ...]:
    """`object_1` .. `object_n`: the objects' body and marker names."""
    return tuple(f"object_{i}" for i in range(1, n + 1))


def check_action(action: object) -> str:
    if action not in ACTION_CHOICES:
        raise UsageError(f"unknown action {action!r}: choose one of {', '.join(ACTION_CHOICES)}")
    return str(action)


def check_objects(n: object) -> int:
    if isinstance(n, bool) or n not in OBJECT_COUNTS:
        raise UsageError(f"invalid number of objects {n!r}: choose {' or '.join(map(str, OBJECT_COUNTS))}")
    return int(n)  # type: ignore[call-overload]


def check_episodes(n: object) -> int:
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_EPISODES:
        raise UsageError(f"invalid number of episodes {n!r}: use an integer from 1 to {MAX_EPISODES}")
    return n


def episode_plan(action: str, targets: Sequence[str], rng: np.random.Generator) -> Iterator[tuple[str, str]]:
    """(action, target) of each episode, endlessly: draw as many as there are episodes.

    `mixed` and several targets are drawn without replacement from every (action, target) combination, a new
    shuffle each round, so every action and every target occurs as soon as there are enough episodes (one
    round: 3 with one object, 6 with two), in balanced numbers.
    """
    actions = ACTIONS if action == "mixed" else (action,)
    combos = [(a, t) for a in actions for t in targets]
    while True:
        for i in rng.permutation(len(combos)):
            yield combos[i]
