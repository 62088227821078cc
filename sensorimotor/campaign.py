"""Recording campaigns: a TOML file of record options -> a plan of sessions (DESIGN §9).

A campaign file has a `[grid]` table whose keys are record options, each a list of values (a scalar is a
list of one), expanded into every combination, and `[[session]]` tables, one session each:

    [grid]
    kind = ["babble"]            # default babble
    strategy = ["pr", "rw", "irw"]
    seed = [1, 2]
    duration = ["10s"]           # seconds, or "90s", "10m", "1h"

    [[session]]
    kind = "teach"
    duration = 30
    seed = 7

Every session is named `<kind>-<12 hex>` from its normalised options, so the same options always give the
same name and file (`sessions/<name>.mcap`): that is what makes a campaign resumable and idempotent. This
module is standard library only; the recorder is imported by `campaign_run` in the workers.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sensorimotor.errors import ConfigError

#: A grid of more sessions than this needs `--yes` (or the command says how many and stops).
CONFIRM_ABOVE = 100
#: Sessions one campaign may plan at all (a bound on the work a file can ask for).
MAX_SESSIONS = 100_000
TOP_KEYS = ("grid", "session")
KINDS = ("babble", "teach", "trajectory", "demo", "explore", "attend")

_ROBOT = ("robot_file", "effector", "camera_pos", "camera_target", "camera_fov")
#: The options of each session kind (the `record KIND` flags, with `_` for `-`).
OPTIONS: dict[str, tuple[str, ...]] = {
    "babble": ("arm", "strategy", "duration", "seed", "tool", "fps", *_ROBOT),
    "teach": ("arm", "duration", "seed", "curved", "fps", *_ROBOT),
    "trajectory": ("robot", "pattern", "cycles", "arm", "seed", "fps", *_ROBOT),
    "demo": ("action", "objects", "episodes", "seed", "fps"),
    "explore": ("action", "duration", "arm", "objects", "seed", "fps"),
    "attend": ("duration", "seed", "objects", "depth", "fps", *_ROBOT),
}
VALID_KEYS = ("kind",) + tuple(dict.fromkeys(k for keys in OPTIONS.values() for k in keys))
_TYPES: dict[str, type | tuple[type, ...]] = {
    "arm": str, "strategy": str, "robot": str, "pattern": str, "action": str, "effector": str,
    "robot_file": str, "seed": int, "fps": int, "cycles": int, "objects": int, "episodes": int, "depth": int,
    "tool": bool, "curved": (int, float), "camera_fov": (int, float),
}


@dataclass(frozen=True)
class SessionSpec:
    """One planned session: its kind, its options (normalised: duration in s, paths absolute), its name."""

    kind: str
    options: dict[str, Any]
    name: str

    @property
    def file(self) -> str:
        """The session file, relative to the campaign folder."""
        return f"sessions/{self.name}.mcap"

    @property
    def duration(self) -> float | None:
        return self.options.get("duration")


def session_name(kind: str, options: dict[str, Any]) -> str:
    """`<kind>-<12 hex>` of the canonical JSON of `options`."""
    text = json.dumps({"kind": kind, **options}, sort_keys=True, separators=(",", ":"))
    return f"{kind}-{hashlib.sha256(text.encode()).hexdigest()[:12]}"


def _duration(value: Any, where: str) -> float:
    from sensorimotor.console import MAX_DURATION_S, parse_duration
    from sensorimotor.errors import UsageError

    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ConfigError(f"{where}: invalid duration {value!r}: give seconds or a text such as \"90s\", \"10m\"")
    if isinstance(value, (int, float)):
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{where}: invalid duration {value!r}: it must be greater than 0")
        if value > MAX_DURATION_S:
            raise ConfigError(f"{where}: invalid duration {value!r}: at most 24h ({MAX_DURATION_S:g} s)")
        return float(value)
    try:
        return parse_duration(value)
    except UsageError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _point(value: Any, key: str, where: str) -> list[float]:
    if isinstance(value, str):
        value = value.split(",")
    try:
        if not isinstance(value, list) or len(value) != 3:
            raise ValueError
        out = [float(v) for v in value]
        if not all(math.isfinite(v) for v in out):
            raise ValueError
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: invalid {key} {value!r}: give three numbers [x, y, z] in m") from None
    return out


def normalise(kind: Any, options: dict[str, Any], where: str, base: Path) -> SessionSpec:
    """Check one session's options against its kind and normalise them (types, units, paths).

    Raises:
        ConfigError: an unknown kind, an option the kind does not have, or a value of the wrong type.
    """
    if kind not in KINDS:
        raise ConfigError(f"{where}: unknown kind {kind!r}: valid kinds are {', '.join(KINDS)}")
    out: dict[str, Any] = {}
    for key, value in options.items():
        if key not in OPTIONS[kind]:
            if key in VALID_KEYS:
                raise ConfigError(f"{where}: {kind} sessions have no option {key!r}: valid keys for {kind} are "
                                  f"kind, {', '.join(OPTIONS[kind])}")
            raise ConfigError(f"{where}: unknown key {key!r}: valid keys are {', '.join(VALID_KEYS)}")
        if key == "duration":
            value = _duration(value, where)
        elif key in ("camera_pos", "camera_target"):
            value = _point(value, key, where)
        else:
            want = _TYPES[key]
            if isinstance(value, bool) and want is not bool or not isinstance(value, want):
                names = "/".join(t.__name__ for t in (want if isinstance(want, tuple) else (want,)))
                raise ConfigError(f"{where}: invalid {key} {value!r}: it must be a {names}")
            if key == "robot_file":
                path = Path(value).expanduser()
                value = str(path if path.is_absolute() else (base / path).resolve())
        out[key] = value
    return SessionSpec(kind, out, session_name(kind, out))


def _grid(grid: Any, base: Path) -> list[SessionSpec]:
    if not isinstance(grid, dict):
        raise ConfigError("[grid] must be a table of option = [values]")
    if not grid:
        raise ConfigError("[grid] is empty: give record options as lists, e.g. seed = [1, 2]")
    for key in grid:
        if key not in VALID_KEYS:
            raise ConfigError(f"[grid]: unknown key {key!r}: valid keys are {', '.join(VALID_KEYS)}")
    axes = {k: (v if isinstance(v, list) else [v]) for k, v in grid.items()}
    axes.setdefault("kind", ["babble"])
    for key, values in axes.items():
        if not values:
            raise ConfigError(f"[grid]: {key} = [] gives no session: give at least one value")
    count = math.prod(len(v) for v in axes.values())
    if count > MAX_SESSIONS:
        raise ConfigError(f"[grid] gives {count:,} sessions, more than {MAX_SESSIONS:,}: split the campaign")
    keys = list(axes)
    out = []
    for combo in itertools.product(*(axes[k] for k in keys)):
        opts = dict(zip(keys, combo))
        kind = opts.pop("kind")
        out.append(normalise(kind, opts, f"[grid] {kind} " + json.dumps(opts), base))
    return out


def plan(doc: dict[str, Any], base: Path) -> list[SessionSpec]:
    """The sessions of a parsed campaign document, grid first, then `[[session]]` tables, in file order.

    `base` is the folder relative `robot_file` paths start from (the campaign file's).

    Raises:
        ConfigError: an unknown key, an empty grid, a bad value, the same session twice (one line each).
    """
    for key in doc:
        if key not in TOP_KEYS:
            raise ConfigError(f"unknown key {key!r}: valid keys are {', '.join(TOP_KEYS)} "
                              "([grid] and [[session]] tables)")
    specs = _grid(doc["grid"], base) if "grid" in doc else []
    sessions = doc.get("session", [])
    if not isinstance(sessions, list) or not all(isinstance(s, dict) for s in sessions):
        raise ConfigError("session must be [[session]] tables")
    for i, table in enumerate(sessions):
        opts = dict(table)
        specs.append(normalise(opts.pop("kind", "babble"), opts, f"[[session]] #{i + 1}", base))
    if not specs:
        raise ConfigError("the campaign has no session: give a [grid] table or [[session]] tables")
    if len(specs) > MAX_SESSIONS:
        raise ConfigError(f"the campaign has {len(specs):,} sessions, more than {MAX_SESSIONS:,}: split it")
    seen: dict[str, SessionSpec] = {}
    for s in specs:
        if s.name in seen:
            raise ConfigError(f"the session {s.kind} {json.dumps(s.options)} appears twice: each must differ")
        seen[s.name] = s
    return specs


def load(path: Path | str) -> list[SessionSpec]:
    """The sessions of the campaign file `path` (bounded TOML, `sensorimotor.loads`)."""
    from sensorimotor.loads import read_toml

    path = Path(path)
    return plan(read_toml(path, ConfigError, what="campaign file"), path.resolve().parent)
