"""Format versions, one style for every file of ours: ``"<name>/<N>"`` (e.g. ``"sensorimotor-dataset/3"``).

`check_version` reads one (a version tag, or a bare integer where an older file wrote one), and refuses in one
line naming the thing, what it holds and what this version of sensorimotor reads: a version newer than the code
("upgrade sensorimotor"), one older than the oldest it reads, and anything that is not a version (0, -1, a
float, a foreign name) as "not a version", never as "newer". Only the standard library: every package uses it.
"""

from __future__ import annotations

import re

from sensorimotor.errors import SensorimotorError

_TAG = re.compile(r"^([a-z][a-z0-9-]{0,63})/([0-9]{1,6})$")


def version_tag(name: str, version: int) -> str:
    """``"<name>/<version>"``, e.g. ``version_tag("sensorimotor-dataset", 3) == "sensorimotor-dataset/3"``."""
    return f"{name}/{version}"


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_version(found: object, *, name: str, current: int, oldest: int = 1, what: str,
                  error: type[SensorimotorError], allow_int: bool = False) -> int:
    """The version number of `found`, if this code reads it (`oldest` .. `current`).

    Args:
        found: the value of the file's format field (a ``"<name>/<N>"`` tag; a bare int N when `allow_int`).
        name: the format's name (``"sensorimotor-dataset"``).
        current: the version this code writes; oldest: the oldest one it reads.
        what: the thing, for the message (``"dataset 'ds'"``).
        error: the exception class to raise.

    Raises:
        error: one line naming `what`, the value found and the versions this code reads.
    """
    reads = version_tag(name, current) if oldest == current else \
        f"{version_tag(name, oldest)} to {version_tag(name, current)}"
    number: int | None = None
    if allow_int and isinstance(found, int) and not isinstance(found, bool):
        number = found
    elif isinstance(found, str):
        m = _TAG.fullmatch(found)
        if m and m.group(1) == name:
            number = int(m.group(2))
    if found is None:
        raise error(f"{what} has no format version: this version of sensorimotor reads {reads}")
    if number is None or number < 1:
        raise error(f"{what} has format version {_short(found)}, which is not a {name} version: this version of "
                    f"sensorimotor reads {reads}")
    if number > current:
        raise error(f"{what} has format version {version_tag(name, number)}, newer than this version of "
                    f"sensorimotor reads ({reads}): upgrade sensorimotor to read it")
    if number < oldest:
        raise error(f"{what} has format version {version_tag(name, number)}, older than this version of "
                    f"sensorimotor reads ({reads})")
    return number
