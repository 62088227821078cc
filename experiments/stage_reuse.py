"""Bringing a finished stage in from a sibling experiment folder (the same recording in two experiments).

action-selection and tool-use record the same babbling (stages with equal keys); in one `run all` the second
experiment takes the first one's files instead of recording them again. A stage is taken only if the sibling's
`stages.json` holds an entry of the same name and key and every file it lists is a regular file inside the
sibling's stage folder whose sha256 is the one listed (DESIGN §11: that stages.json is a file from disk, its paths
are checked like any other). Files come in as hard links (same file system) or exclusive copies, and are hashed
again where they land: what the run then holds is byte-identical to what it would have computed.
"""

from __future__ import annotations

import os
import shutil
import stat
from pathlib import Path
from typing import Any

from sensorimotor.errors import SensorimotorError, UsageError
from sensorimotor.paths import file_sha256, inside


def _sibling_entry(sibling: Path, name: str, key: str) -> dict[str, Any] | None:
    """The sibling's manifest entry for stage `name` if its key is `key`, else None (also for a sibling that is
    missing, a link, or whose stages.json is not one of ours)."""
    from sensorimotor.experiments.runner import STAGES_FILE, read_manifest

    if sibling.is_symlink() or not sibling.is_dir() or (sibling / STAGES_FILE).is_symlink():
        return None
    try:
        entry = read_manifest(sibling / STAGES_FILE).get(name)
    except (UsageError, OSError):
        return None
    if not isinstance(entry, dict) or entry.get("key") != key:
        return None
    return entry


def _sources(stage_dir: Path, files: dict[str, str]) -> list[tuple[str, Path]] | None:
    """(relative path, source) per listed file, each a regular file (not a link) inside `stage_dir`; None if any
    is not."""
    if stage_dir.is_symlink() or not stage_dir.is_dir():
        return None
    out = []
    for rel in sorted(files):
        try:
            src = inside(stage_dir, rel, "stage file", SensorimotorError)
            if not stat.S_ISREG(os.lstat(src).st_mode):
                return None
        except (SensorimotorError, OSError):
            return None
        out.append((rel, src))
    return out


def _bring(src: Path, dst: Path) -> None:
    """`src` as `dst`: a hard link if the file system allows it, else a copy into a file created exclusively;
    `src` is opened without following a link at its last component (it was checked to be a regular file)."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst, follow_symlinks=False)
        return
    except OSError:
        pass  # another file system, or links not allowed: copy
    fd_in = os.open(src, os.O_RDONLY | os.O_NOFOLLOW)
    with os.fdopen(fd_in, "rb") as fin:
        fd_out = os.open(dst, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o666)
        with os.fdopen(fd_out, "wb") as fout:
            shutil.copyfileobj(fin, fout, 1 << 20)


def reuse_stage(siblings: list[Path], name: str, key: str, folder: Path) -> tuple[dict[str, Any], Path] | None:
    """Fill the empty stage folder `folder` from the first sibling that has stage `name` finished with `key` and
    intact files; returns (its manifest entry, the sibling) or None (`folder` is then left empty again).

    Args:
        siblings: other experiment folders to look in, in order.
        name, key: the stage and its key (`Run.key`).
        folder: our stage folder, just created empty.
    """
    for sibling in siblings:
        entry = _sibling_entry(sibling, name, key)
        if entry is None:
            continue
        files: dict[str, str] = entry["files"]
        sources = _sources(sibling / name, files)
        if sources is None:
            continue
        try:
            for rel, src in sources:
                _bring(src, folder.joinpath(*rel.split("/")))
            # Hashed where they landed: a sibling file that differs from its listed hash is not taken.
            ok = all(stat.S_ISREG(os.lstat(folder / rel).st_mode) and file_sha256(folder / rel) == sha
                     for rel, sha in files.items())
        except OSError:
            ok = False
        if ok:
            return entry, sibling
        _empty(folder)
    return None


def _empty(folder: Path) -> None:
    """Remove what a failed reuse put into our own stage folder (it stays, empty, for the stage to run in)."""
    for child in folder.iterdir():
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child)
        else:
            child.unlink()
