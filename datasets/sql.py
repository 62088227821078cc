"""SQL filters (`where`) over a dataset's tables, in a locked-down DuckDB connection (DESIGN §11).

A `where` is a DuckDB boolean expression a user typed (or passed again after reading it from an artifact).
It runs in a connection that cannot touch files, the network or extensions: external access off,
extension auto-install and auto-load off, the configuration locked so the expression cannot turn any of it
back on. The connection sees only the Arrow tables registered in it, never a path.
"""

from __future__ import annotations

from typing import Any

from sensorimotor.errors import UsageError

#: DuckDB settings of every filter connection.
LOCKED_CONFIG = {
    "enable_external_access": False,
    "autoinstall_known_extensions": False,
    "autoload_known_extensions": False,
    "lock_configuration": True,
}


def connect(tables: dict[str, Any]) -> Any:
    """A DuckDB connection with `LOCKED_CONFIG` and only `tables` (name -> pyarrow.Table) registered."""
    import duckdb

    con = duckdb.connect(config=dict(LOCKED_CONFIG))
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
