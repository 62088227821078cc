"""Shrink binary STL meshes by vertex clustering (how tests/data/low_cost_robot/meshes/ were made small).

Every vertex snaps to the centre of mass of its cell in a grid of CELL (in the mesh's own units); triangles whose
corners fall into fewer than three cells go. The shape keeps its size and rough form (within a cell), which is all
a bounding box and a drawing need.

    python scripts/decimate_stl.py CELL IN.stl OUT.stl
"""

from __future__ import annotations

import sys

import numpy as np


def read_stl(path: str) -> np.ndarray:
    """(n, 3, 3) float32 triangle corners of a binary STL file."""
    raw = open(path, "rb").read()
    n = int(np.frombuffer(raw, "<u4", 1, 80)[0])
    if len(raw) != 84 + 50 * n:
        raise SystemExit(f"{path}: not a binary STL file ({len(raw)} bytes for {n} triangles)")
    rows = np.frombuffer(raw, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), n, 84)
    return rows["v"].copy()


def write_stl(path: str, tris: np.ndarray) -> None:
    rows = np.zeros(len(tris), np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
    rows["v"] = tris
    normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    rows["n"] = normal / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    with open(path, "wb") as f:
        f.write(b"decimated by sensorimotor scripts/decimate_stl.py".ljust(80, b" "))
        f.write(np.uint32(len(tris)).tobytes())
        f.write(rows.tobytes())


def decimate(tris: np.ndarray, cell: float) -> np.ndarray:
    corners = tris.reshape(-1, 3).astype(np.float64)
    keys = np.floor(corners / cell).astype(np.int64)
    _, cluster = np.unique(keys, axis=0, return_inverse=True)
    cluster = cluster.reshape(-1)
    centre = np.zeros((cluster.max() + 1, 3))
    np.add.at(centre, cluster, corners)
    centre /= np.bincount(cluster)[:, None]
    ids = cluster.reshape(-1, 3)
    keep = (ids[:, 0] != ids[:, 1]) & (ids[:, 1] != ids[:, 2]) & (ids[:, 0] != ids[:, 2])
    ids = np.unique(np.sort(ids[keep], axis=1), axis=0, return_index=True)[1]
    ids = cluster.reshape(-1, 3)[keep][np.sort(ids)]
    return centre[ids].astype(np.float32)


if __name__ == "__main__":
    cell, src, dst = float(sys.argv[1]), sys.argv[2], sys.argv[3]
    tris = read_stl(src)
    out = decimate(tris, cell)
    write_stl(dst, out)
    print(f"{src}: {len(tris)} -> {len(out)} triangles")
