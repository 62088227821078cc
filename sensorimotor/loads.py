"""Bounded JSON and TOML from files other people made (DESIGN §11, docs/security.md rule 4).

Every JSON or TOML document the project reads from a file (a dataset's `dataset.json` and journal, an MCAP
file's `params`/`vision` metadata, `pair.json`, an experiment's `experiment.json`/`stages.json`/`run.json`,
a job TOML) goes through this module: its size is bounded before it is read, its nesting depth after it is
parsed (`MAX_DEPTH`), and a document nested so deep that the parser itself gives up (`RecursionError`, at about
1,000 levels) is refused the same way. The documents the project writes are far shallower.

`parse_json`/`parse_toml` raise `ValueError` (the parser's own, or `TooDeep`), for callers that word the
message themselves; `read_json`/`read_toml` read a file and raise the caller's project error, one line naming
the file. Only the standard library is used.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

from sensorimotor.errors import SensorimotorError

#: Nesting levels a document may have (objects, arrays, tables); ours have at most 6.
MAX_DEPTH = 64
#: Bytes a document file may have unless the caller states its own bound.
MAX_BYTES = 16 << 20


class TooDeep(ValueError):
    """A document nested deeper than its bound."""


def depth(value: Any) -> int:
    """Nesting depth of a parsed document (a scalar is 0, ``[]`` and ``{}`` are 1), without recursion."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, dict):
            children: Any = item.values()
        elif isinstance(item, list):
            children = item
        else:
            continue
        deepest = max(deepest, level)
        stack.extend((child, level + 1) for child in children)
    return deepest


def _bounded(value: Any, max_depth: int) -> Any:
    if depth(value) > max_depth:
        raise TooDeep(f"nested deeper than {max_depth} levels")
    return value


def parse_json(text: str | bytes, *, max_depth: int = MAX_DEPTH) -> Any:
    """`json.loads` with a nesting bound. Raises ValueError (JSONDecodeError, or `TooDeep`)."""
    try:
        value = json.loads(text)
    except RecursionError:
        raise TooDeep(f"nested deeper than {max_depth} levels") from None
    return _bounded(value, max_depth)


def parse_toml(text: str, *, max_depth: int = MAX_DEPTH) -> dict[str, Any]:
    """`tomllib.loads` with a nesting bound. Raises ValueError (TOMLDecodeError, or `TooDeep`)."""
    import tomllib

    try:
        value = tomllib.loads(text)
    except RecursionError:
        raise TooDeep(f"nested deeper than {max_depth} levels") from None
    return _bounded(value, max_depth)


def read_text(path: Path | str, error: type[SensorimotorError], *, max_bytes: int = MAX_BYTES,
              what: str = "file") -> str:
    """The UTF-8 text of the regular file `path` (not a link, at most `max_bytes`), else `error` naming it."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(f"{what} {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{what} {str(path)!r} is not a regular file")
        if st.st_size > max_bytes:
            raise error(f"{what} {str(path)!r} is {st.st_size:,} bytes, more than {max_bytes:,}")
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:  # it grew while we read it
        raise error(f"{what} {str(path)!r} is more than {max_bytes:,} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {str(path)!r} is not UTF-8 text ({exc.reason} at byte {exc.start})") from None


def read_json(path: Path | str, error: type[SensorimotorError], *, max_bytes: int = MAX_BYTES,
              max_depth: int = MAX_DEPTH, what: str = "file") -> Any:
    """The JSON document in `path`, bounded in size and depth; `error` in one line naming the file."""
    text = read_text(path, error, max_bytes=max_bytes, what=what)
    try:
        return parse_json(text, max_depth=max_depth)
    except ValueError as exc:
        raise error(f"{what} {str(path)!r} is not valid JSON: {' '.join(str(exc).split())}") from None


def read_toml(path: Path | str, error: type[SensorimotorError], *, max_bytes: int = 1 << 20,
              max_depth: int = MAX_DEPTH, what: str = "file") -> dict[str, Any]:
    """The TOML document in `path`, bounded in size and depth; `error` in one line naming the file."""
    text = read_text(path, error, max_bytes=max_bytes, what=what)
    try:
        return parse_toml(text, max_depth=max_depth)
    except ValueError as exc:
        raise error(f"{what} {str(path)!r} is not valid TOML: {' '.join(str(exc).split())}") from None
