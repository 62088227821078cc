"""Safe paths (DESIGN §11, docs/security.md): what a file may name, and what `--force` may replace.

Files from other people are data, never instructions. Two rules live here so that every command follows
the same ones:

- a path component taken from a file (a journal entry, a session id, a hash, a job name) is checked
  against a strict pattern and the path it makes is resolved inside its root before use (`inside`);
- `--force` replaces only an output of the kind the command itself writes, never an input, a parent of
  an input, the working folder or a folder of another kind (`check_replace`).

Only the standard library is used: this module is imported by every package.
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from sensorimotor.errors import DatasetError, OutputExistsError, SensorimotorError, UsageError

SHA256 = re.compile(r"^[0-9a-f]{64}$")
#: A name that may become one path component: letters, digits and ``_ . + = -``, not starting with a dot.
COMPONENT = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+=-]{0,199}$")


def is_sha256(value: object) -> bool:
    """True for a lowercase 64-hex-digit string (a sha256 as we write it)."""
    return isinstance(value, str) and bool(SHA256.fullmatch(value))


def check_component(value: object, what: str, error: type[SensorimotorError] = UsageError) -> str:
    """`value` if it can be one path component (see `COMPONENT`), else `error` naming `what`."""
    if not isinstance(value, str) or not COMPONENT.fullmatch(value):
        raise error(f"{what} {value!r} cannot be a file name: use letters, digits and _ . + = - only "
                    "(not starting with a dot)")
    return value


def inside(root: Path | str, rel: str, what: str, error: type[SensorimotorError] = DatasetError) -> Path:
    """``root / rel`` after checking that `rel` is relative, has no ``..`` and resolves inside `root`.

    Symbolic links are followed for the check, so a link inside `root` that points elsewhere is refused
    too. The path is returned unresolved (as the user would write it).
    """
    root = Path(root)
    if not isinstance(rel, str) or not rel or "\x00" in rel or "\\" in rel:
        raise error(f"{what} {rel!r} is not a relative path inside {str(root)!r}")
    parts = rel.split("/")  # the raw components: "a/./b", "a//b" and "a/" are refused, not normalised
    if any(p in ("", ".", "..") for p in parts):
        raise error(f"{what} {rel!r} is not a relative path inside {str(root)!r}")
    path = root.joinpath(*parts)
    real_root = root.resolve()
    if not path.resolve().is_relative_to(real_root):
        raise error(f"{what} {rel!r} leads outside {str(root)!r} (through a symbolic link)")
    return path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def temp_beside(path: Path) -> tuple[int, Path]:
    """A new file beside `path` for an atomic write: unguessable name, created exclusively (a planted
    link cannot redirect it), with the permissions an ordinary new file gets. Returns (fd, temp path)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.tmp-")
    os.fchmod(fd, 0o666 & ~_umask())
    return fd, Path(tmp)


def temp_dir_beside(path: Path) -> Path:
    """A new folder beside `path` to build an output in before renaming it into place: unguessable name,
    created exclusively, with the permissions an ordinary new folder gets."""
    path = Path(path)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.tmp-"))
    os.chmod(tmp, 0o777 & ~_umask())
    return tmp


def write_bytes_atomic(path: Path | str, data: bytes) -> None:
    """Write `data` to `path` atomically: a fresh temp file beside it (`temp_beside`: unguessable name,
    O_EXCL), fsync, then `os.replace`. A link planted at `path` is replaced itself, its target untouched."""
    path = Path(path)
    fd, tmp = temp_beside(path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path | str, text: str) -> None:
    """`write_bytes_atomic` for UTF-8 text."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_via_temp(path: Path | str, write: Callable[[Path], object]) -> None:
    """For writers that need a path (matplotlib's savefig, pyarrow, Rerun): `write(tmp)` writes an exclusively
    created temp file beside `path`, which is then fsynced and renamed over `path` (never written through)."""
    path = Path(path)
    fd, tmp = temp_beside(path)
    os.close(fd)
    try:
        write(tmp)
        if tmp.is_symlink() or not tmp.is_file():  # the writer must have written our file, not replaced it
            raise OSError(f"{str(tmp)!r} is no longer the file we created")
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def private_tempdir(prefix: str) -> Path:
    """A new folder in the system temp dir that only this user can read (mode 0700, random name)."""
    return Path(tempfile.mkdtemp(prefix=prefix))


_MPL_DIR: Path | None = None


def use_private_matplotlib_config() -> None:
    """Point matplotlib's config and cache at a private temp folder, unless the user chose one.

    A fixed path in the shared temp dir could hold someone else's ``matplotlibrc``; call this before the
    first ``import matplotlib``.
    """
    global _MPL_DIR
    if os.environ.get("MPLCONFIGDIR"):
        return
    if _MPL_DIR is None or not _MPL_DIR.is_dir():
        _MPL_DIR = private_tempdir("sensorimotor-matplotlib-")
        import atexit
        import shutil

        atexit.register(shutil.rmtree, _MPL_DIR, True)
    os.environ["MPLCONFIGDIR"] = str(_MPL_DIR)


def _overlaps(a: Path, b: Path) -> str | None:
    if a == b:
        return "is"
    if a in b.parents:
        return "contains"
    if b in a.parents:
        return "is inside"
    return None


def check_not_input(out: Path | str, inputs: Iterable[Path | str]) -> None:
    """Refuse an output that is, contains or is inside one of `inputs` (checked before "exists: pass --force",
    which could not help)."""
    real = Path(out).resolve()
    for given in inputs:  # an output never overlaps an input, new or not
        relation = _overlaps(real, Path(given).resolve())
        if relation is not None:
            raise UsageError(f"cannot write {str(out)!r}: it {relation} the input {str(given)!r}")


def check_replace(out: Path | str, *, force: bool, kind: str, is_kind: Callable[[Path], bool],
                  inputs: Iterable[Path | str] = (), folder: bool = False) -> Path:
    """Check that `out` may be written by a command that writes a `kind`; returns `out`.

    `out` must never be an input, a parent of an input or inside an input. A missing `out` is then fine;
    an existing one needs `force`, and then it must be of the command's own `kind` (`is_kind(out)`) and
    must not be a symbolic link, the root, the working folder or one of its parents. With `folder`, an
    empty folder counts as one of the command's own (it holds nothing to lose).

    Raises:
        OutputExistsError: `out` exists and not `force`.
        UsageError: `--force` may not replace `out` (the message says why).
    """
    out = Path(out)
    real = out.resolve()
    check_not_input(out, inputs)
    if not os.path.lexists(out):
        return out
    if not force:
        raise OutputExistsError(f"output {kind} {str(out)!r} exists: pass --force to overwrite it")
    refuse = f"--force does not replace {str(out)!r}"
    if out.is_symlink():
        raise UsageError(f"{refuse}: it is a symbolic link (give the real path of a {kind})")
    if real == Path(real.anchor):
        raise UsageError(f"{refuse}: it is the root folder")
    cwd = Path.cwd().resolve()
    if real == cwd or real in cwd.parents:
        what = "the working folder" if real == cwd else "a parent of the working folder"
        raise UsageError(f"{refuse}: it is {what}")
    if not (is_kind(out) or (folder and is_empty_folder(out))):
        raise UsageError(f"{refuse}: it is not a {kind} (--force replaces only a {kind}; remove it yourself or "
                         "choose another path)")
    return out


def is_empty_folder(path: Path) -> bool:
    return path.is_dir() and not path.is_symlink() and not any(path.iterdir())


def has_magic(path: Path, magic: bytes) -> bool:
    """True when `path` is a regular file starting with `magic`."""
    if not path.is_file() or path.is_symlink():
        return False
    try:
        with open(path, "rb") as f:
            return f.read(len(magic)) == magic
    except OSError:
        return False
