"""The change journal of a dataset: ``.txn/txn.json`` and the rollback it drives (see `store`).

A journal is data from a file like any other (DESIGN §11): every entry is checked against the patterns of
the paths a change writes and resolved inside the dataset before anything is touched, and an unreadable
journal is one line naming it, never a traceback or a guess.

The journal is removed first and alone when a change ends (commit or rollback): once it is gone the change
is final, so however the rest of ``.txn/`` is deleted (the order is file-system dependent) an interruption
can never roll back a committed change, nor find tables without their backups.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path
from typing import Any

from sensorimotor.datasets import format as fmt
from sensorimotor.errors import DatasetError
from sensorimotor.loads import TooDeep, parse_json
from sensorimotor.paths import inside

TABLE_FILES = (fmt.SESSIONS_FILE, fmt.SEGMENTS_FILE, fmt.STATS_FILE, fmt.INFO_FILE)


# The only paths a change adds or removes.
PARTITION = re.compile(rf"^({'|'.join(fmt.PARTITION_DIRS)})/session=[a-z]{{1,32}}-[0-9a-f]{{12}}$")
MODEL = re.compile(rf"^{fmt.MODELS_DIR}/[0-9a-f]{{64}}\.xml$")
_TRASH = re.compile(r"^trash/[0-9]{1,9}$")
JOURNAL = "txn.json"


def _journal_error(root: Path, reason: str) -> DatasetError:
    return DatasetError(f"dataset {str(root)!r} has an unreadable change journal {fmt.TXN_DIR}/{JOURNAL} "
                        f"({reason}): nothing was rolled back; if no writer is running, look at {fmt.TXN_DIR}/ "
                        "and remove it to keep the dataset as it is")


def _check_entry(root: Path, rel: object) -> str:
    if not isinstance(rel, str) or not (PARTITION.fullmatch(rel) or MODEL.fullmatch(rel)):
        raise _journal_error(root, f"entry {rel!r} is not a path a change writes "
                                   "(frames/, markers/ or camera/session=<id>, or models/<sha256>.xml)")
    try:
        inside(root, rel, "journal entry", DatasetError)
    except DatasetError as exc:
        raise _journal_error(root, str(exc)) from None
    return rel


def read_journal(root: Path) -> dict[str, Any] | None:
    """The checked journal of a pending change (None when there is none).

    Raises:
        DatasetError: the journal cannot be parsed or names a path a change never writes.
    """
    root = Path(root)
    txn = root / fmt.TXN_DIR
    if not os.path.lexists(txn):
        return None
    if txn.is_symlink() or not txn.is_dir():
        raise _journal_error(root, f"{fmt.TXN_DIR} is not a folder")
    journal = txn / JOURNAL
    if not os.path.lexists(journal):
        return None  # committed or never started: only leftovers remain
    if journal.is_symlink() or not journal.is_file():
        raise _journal_error(root, "not a regular file")
    if journal.stat().st_size > 16 << 20:
        raise _journal_error(root, f"{journal.stat().st_size} bytes, more than any change writes")
    try:
        plan = parse_json(journal.read_text())
    except TooDeep as exc:
        raise _journal_error(root, f"not JSON of ours: {exc}") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise _journal_error(root, f"not JSON: {' '.join(str(exc).split())}") from None
    if not isinstance(plan, dict) or not isinstance(plan.get("added"), list) \
            or not isinstance(plan.get("removed"), list) or not isinstance(plan.get("created_tables", []), list):
        raise _journal_error(root, "expected {\"added\": [...], \"removed\": [...], \"created_tables\": [...]}")
    added = [_check_entry(root, rel) for rel in plan["added"]]
    removed = []
    for item in plan["removed"]:
        if not (isinstance(item, list) and len(item) == 2 and isinstance(item[1], str) and _TRASH.fullmatch(item[1])):
            raise _journal_error(root, f"removed entry {item!r} is not [path, \"trash/<n>\"]")
        removed.append((_check_entry(root, item[0]), item[1]))
    created = plan.get("created_tables", [])
    if any(name not in TABLE_FILES for name in created):
        raise _journal_error(root, f"created_tables {created!r} are not tables of a dataset "
                                   f"({', '.join(TABLE_FILES)})")
    return {"added": added, "removed": removed, "created_tables": list(created)}


def pending(root: Path) -> str | None:
    """A one-line description of a pending or unreadable change, or None (for `validate`)."""
    try:
        plan = read_journal(root)
    except DatasetError as exc:
        return str(exc)
    if plan is None:
        return None
    return (f"dataset {str(Path(root))!r} has a pending change ({len(plan['added'])} path(s) added, "
            f"{len(plan['removed'])} removed) from an interrupted writer: the next writer, or any command "
            "that opens the dataset, rolls it back")


def remove_journal(txn: Path) -> None:
    """End a change: the journal first, alone (the commit point), then the rest of ``.txn/``."""
    (txn / JOURNAL).unlink(missing_ok=True)
    fsync_dir(txn)
    shutil.rmtree(txn, ignore_errors=True)


def fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def rollback(root: Path) -> bool:
    """Undo an interrupted change (call with the lock held). Returns True if there was one.

    Raises:
        DatasetError: the journal is unreadable or names a path outside what a change writes (nothing is
            touched then).
    """
    root = Path(root)
    txn = root / fmt.TXN_DIR
    plan = read_journal(root)
    if not os.path.lexists(txn):
        return False
    if plan is not None:
        for rel in plan["added"]:
            p = root / rel
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            elif os.path.lexists(p):
                p.unlink()
        for rel, trash in plan["removed"]:
            src = inside(txn, trash, "journal trash entry", DatasetError)
            if os.path.lexists(src):
                dst = root / rel
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, dst)
        for name in TABLE_FILES:
            backup = inside(txn, f"backup/{name}", "journal backup", DatasetError)
            if backup.is_file() and not backup.is_symlink():
                os.replace(backup, root / name)
            elif name in plan["created_tables"]:
                (root / name).unlink(missing_ok=True)
    remove_journal(txn)
    return True
