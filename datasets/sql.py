"""SQL filters (`where`) over a dataset's tables, in a locked-down DuckDB connection (DESIGN §11).

A `where` is a DuckDB boolean expression a user typed (or passed again after reading it from an artifact).
It runs in a connection that cannot touch files, the network or extensions: external access off,
extension auto-install and auto-load off, the configuration locked so the expression cannot turn any of it
back on. The connection sees only the Arrow tables registered in it, never a path.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from sensorimotor.errors import UsageError
from sensorimotor.paths import private_tempdir

#: DuckDB settings of every filter connection. A filter that builds a huge value
#: (``length(repeat('x', 2000000000))``) hits the memory limit in one line instead of taking the machine's
#: memory, and whatever DuckDB spills goes to a private temp folder (never ``.tmp`` in the working folder).
LOCKED_CONFIG = {
    "enable_external_access": False,
    "autoinstall_known_extensions": False,
    "autoload_known_extensions": False,
    "memory_limit": "1GB",
    "threads": 2,
    "max_temp_directory_size": "1GB",
    "lock_configuration": True,
}

_TEMP_DIR: Path | None = None


def _temp_dir() -> Path:
    """A private folder (mode 0700) for DuckDB's spill files, one per process, removed at exit."""
    global _TEMP_DIR
    if _TEMP_DIR is None or not _TEMP_DIR.is_dir():
        import atexit
        import shutil

        _TEMP_DIR = private_tempdir("sensorimotor-duckdb-")
        atexit.register(shutil.rmtree, _TEMP_DIR, True)
    return _TEMP_DIR


def connect(tables: dict[str, Any]) -> Any:
    """A DuckDB connection with `LOCKED_CONFIG` and only `tables` (name -> pyarrow.Table) registered."""
    import duckdb

    con = duckdb.connect(config={**LOCKED_CONFIG, "temp_directory": str(_temp_dir() / "spill")})
    for name, table in tables.items():
        con.register(name, table)
    return con


def check_single_statement(con: Any, query: str, where: str) -> None:
    """Refuse a `where` that turns the query into several statements (``...; DROP ...``)."""
    import duckdb

    try:
        n = len(con.extract_statements(query))
    except duckdb.Error as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UsageError(f"invalid where {where!r}: {first}") from None
    if n != 1:
        raise UsageError(f"invalid where {where!r}: it must be one boolean expression, not several statements")


def check_where(where: str | None) -> None:
    """Refuse a `where` that does not parse as one expression, before any work (the user's text is quoted, never
    the query built around it). Parsing only: nothing runs, so no table is needed."""
    if not where or not where.strip():
        return
    import duckdb

    con = duckdb.connect(config=dict(LOCKED_CONFIG))
    try:
        n = len(con.extract_statements(f"SELECT 1 WHERE {where}"))  # no parenthesis of ours in a message
    except duckdb.Error as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        first = first.removeprefix("Parser Error: ")
        raise UsageError(f"invalid where {where!r}: {first}") from None
    finally:
        con.close()
    if n != 1:
        raise UsageError(f"invalid where {where!r}: it must be one boolean expression, not several statements")
    check_bounded(where)


#: Functions that build a value whose size an argument chooses (one call of ``repeat('x', 2000000000)``
#: allocates 2 GB outside DuckDB's memory limit), and recursive queries, which can double a value per step.
#: None of them is needed to select frames.
AMPLIFIERS = ("repeat", "lpad", "rpad", "printf", "format", "range", "generate_series", "list_resize",
              "array_resize", "string_agg", "group_concat", "listagg", "list_reduce", "bar", "unnest")
_LITERAL = re.compile(r"'(?:[^']|'')*'")
_CALL = re.compile(r"\b(" + "|".join(AMPLIFIERS) + r")\s*\(", re.IGNORECASE)
_RECURSIVE = re.compile(r"\bRECURSIVE\b", re.IGNORECASE)


def check_bounded(where: str) -> None:
    """Refuse a `where` that calls a function of `AMPLIFIERS` or holds a recursive query (string literals are
    not searched; quoted names and method calls such as ``'x'.repeat(9)`` are)."""
    code = _LITERAL.sub("''", where).replace('"', "")
    m = _CALL.search(code)
    if m is not None:
        raise UsageError(f"invalid where {where!r}: {m.group(1).lower()}() is not allowed in a filter (it builds "
                         "values of any size); compare columns instead, e.g. arm = 'left'")
    if _RECURSIVE.search(code):
        raise UsageError(f"invalid where {where!r}: recursive queries are not allowed in a filter")
