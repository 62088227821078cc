"""Reproducible skops bytes: the same fitted model gives the same file in any process, on any engine.

`skops.io.dumps` writes three things that depend on the process rather than the model (skops 0.16, read from its
`_utils.SaveContext`, `_numpy`, `_general` and `_scipy`): every node's ``__id__`` is the object's `id()` (a memory
address), numpy/scipy members are named after that id (``140230….npy``), `bytes` members get a random
``uuid4().bin`` name, and each zip member carries the wall-clock time it was written. `canonical` renumbers ids and
member names in the order they appear in the schema and writes every member with the zip epoch (1980-01-01), so
the bytes (and the sha256 in pair.json) depend on the fitted state only. The ids only tie references to the same
object together when loading, so any consistent renumbering loads the same model.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import PurePosixPath
from typing import Any

SCHEMA = "schema.json"
_EPOCH = (1980, 1, 1, 0, 0, 0)  # the earliest time a zip member can hold


def canonical(raw: bytes) -> bytes:
    """The skops file `raw` (written by `skops.io.dumps` in this process) with ids, member names and times
    made independent of the process. Returns `raw` unchanged if its members are not the ones its schema names
    (a skops layout this code does not know: the file stays valid, only not canonical)."""
    with zipfile.ZipFile(io.BytesIO(raw)) as src:
        schema = json.loads(src.read(SCHEMA))
        ids: dict[int, int] = {}
        names: dict[str, str] = {}
        _renumber(schema, ids, names)
        if set(src.namelist()) != set(names) | {SCHEMA}:
            return raw
        members = [(new, src.read(old)) for old, new in names.items()]
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED) as dst:
        for name, data in [*members, (SCHEMA, json.dumps(schema, indent=2).encode())]:
            info = zipfile.ZipInfo(name, date_time=_EPOCH)
            info.external_attr = 0o644 << 16
            dst.writestr(info, data)
    return out.getvalue()


def _renumber(node: Any, ids: dict[int, int], names: dict[str, str]) -> None:
    """Replace, in place and depth first, each ``__id__`` by its first-seen index and each member name by
    ``<index><suffix>``."""
    if isinstance(node, list):
        for item in node:
            _renumber(item, ids, names)
        return
    if not isinstance(node, dict):
        return
    is_node = "__loader__" in node
    for key, value in node.items():
        if is_node and key == "__id__" and isinstance(value, int):
            node[key] = ids.setdefault(value, len(ids))
        elif is_node and key == "file" and isinstance(value, str):  # NdArray, Bytes, Bytearray, SparseMatrix
            node[key] = names.setdefault(value, f"{len(names)}{PurePosixPath(value).suffix}")
        else:
            _renumber(value, ids, names)
