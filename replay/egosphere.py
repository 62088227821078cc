"""The attention session's ego-sphere in the replay: `/attention/saliency` (JSON, `behaviours.attention`) read
from the MCAP file, or a dataset's `attention` table with the node directions of its dataset.json
(`datasets.attention`), drawn as coloured points on a sphere around the neck.

Entities (under the torso, centred at the neck: the ego-sphere does not turn with the head)::

    /world/torso/egosphere              static Transform3D (the neck's offset) + every node as a faint point
    /world/torso/egosphere/saliency     Points3D per iteration: the nodes of reported saliency > 0, coloured
                                        dark blue (low) to yellow (1), the attended node larger and red

The file is data (DESIGN §11), read by the project's one MCAP reader (`log_reader`, which bounds every message):
each message is bounded again by the sphere's node count before it is parsed, node indices are checked
against the sphere's node count and values against [0, 1]; a bad message is one line (InputFileError).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.errors import InputFileError

TOPIC = "/attention/saliency"
#: Replay draws ego-spheres up to this depth (10,242 nodes); the recorder accepts deeper ones.
MAX_REPLAY_DEPTH = 5
RADIUS = 0.35  # m, the sphere drawn around the neck
NECK_BODY = "HeadYawLink"


@dataclass(frozen=True)
class Saliency:
    """Per attention iteration k: frame (k,), attended node (k,) (-1: none), and the (node, value) pairs; the
    sphere's node directions (N, 3) when the source gives them (a dataset; else the tessellation of `depth`) and
    the body it is centred at (`params.neck`)."""

    depth: int
    frame: np.ndarray
    attended: np.ndarray
    nodes: list[np.ndarray]
    values: list[np.ndarray]
    directions: np.ndarray | None = None
    centre: str | tuple[float, float, float] = NECK_BODY  # a body, or a point (world frame, m): a fixed camera


def _params(meta: dict[str, str], where: str) -> tuple[int, str | tuple[float, float, float]]:
    """(depth, centre) of an attention session's `params` metadata: the centre is the neck body (`neck`), else
    the point `egosphere_centre` (a fixed scene camera's); one line when it has no depth."""
    from sensorimotor.loads import parse_json

    try:
        params = parse_json(meta.get("params") or "{}")
        depth = int(params["attention"]["depth"])
        centre = params.get("neck", NECK_BODY)
        if centre is None:
            xyz = tuple(float(x) for x in params["egosphere_centre"])
            if len(xyz) != 3 or not all(np.isfinite(xyz)):
                raise ValueError
            centre = xyz
    except (ValueError, KeyError, TypeError, AttributeError):
        raise InputFileError(f"{where}: an attention session without params.attention.depth in its metadata") from None
    if not 0 <= depth <= MAX_REPLAY_DEPTH:
        raise InputFileError(f"{where}: ego-sphere depth {depth} is beyond what replay draws (0 to "
                             f"{MAX_REPLAY_DEPTH})")
    return depth, centre if isinstance(centre, (str, tuple)) else NECK_BODY


def saliency_from_dataset(dataset: Any, session: str, meta: dict[str, str]) -> Saliency | None:
    """The saliency of a dataset's attention session (its `attention` table, the node directions of dataset.json),
    or None when the session has none. The table was checked when it was converted; the directions when
    dataset.json was read; node indices are checked again against them here."""
    table = dataset.attention(session)
    if table.num_rows == 0:
        return None
    where = f"dataset {str(dataset.root)!r} session {session}"
    depth, centre = _params(meta, where)
    dirs = dataset.egosphere(depth)
    if dirs is None:
        raise InputFileError(f"{where}: dataset.json has no egosphere of depth {depth} for its attention table")
    table = table.sort_by("frame")
    nodes = [np.asarray(v, np.int64) for v in table.column("nodes").to_pylist()]
    values = [np.asarray(v, np.float64) for v in table.column("saliency").to_pylist()]
    if any(len(i) and (i.min() < 0 or i.max() >= len(dirs)) for i in nodes):
        raise InputFileError(f"{where}: the attention table names nodes outside 0..{len(dirs) - 1}")
    return Saliency(depth, table.column("frame").to_numpy().astype(np.int64),
                    table.column("attended").to_numpy().astype(np.int64), nodes, values, dirs, centre)


def load_saliency(path: Path, meta: dict[str, str], messages: list[tuple[int, bytes]]) -> Saliency | None:
    """The saliency of an attention session from its `/attention/saliency` messages (log time ns, JSON bytes; read
    by the project's MCAP reader), or None when it is not an attention session or has none."""
    from sensorimotor.loads import parse_json

    if meta.get("kind") != "attend" or not messages:
        return None
    depth, centre = _params(meta, str(path))
    n_nodes = 10 * 4**depth + 2
    limit = 256 + 32 * n_nodes  # bytes: every node with an index and a value, and the header
    frames, attended, nodes, values = [], [], [], []
    for log_time, data in messages:
        if not isinstance(data, bytes) or len(data) > limit:
            raise InputFileError(f"{path}: a {TOPIC} message at {log_time} ns is not JSON of at most {limit:,} bytes")
        try:
            m = parse_json(data, max_depth=3)
            idx = np.asarray(m["nodes"], dtype=np.int64).reshape(-1)
            val = np.asarray(m["saliency"], dtype=np.float64).reshape(-1)
            frame, att = int(m["frame"]), int(m["attended"])
        except (ValueError, KeyError, TypeError):
            raise InputFileError(f"{path}: a {TOPIC} message at {log_time} ns is malformed") from None
        if (len(idx) != len(val) or (len(idx) and (idx.min() < 0 or idx.max() >= n_nodes))
                or not np.all((val >= 0) & (val <= 1)) or not -1 <= att < n_nodes):
            raise InputFileError(f"{path}: a {TOPIC} message at {log_time} ns has nodes outside 0..{n_nodes - 1} "
                                 f"or saliency outside [0, 1]")
        frames.append(frame), attended.append(att), nodes.append(idx), values.append(val)
    return Saliency(depth, np.array(frames, np.int64), np.array(attended, np.int64), nodes, values, None, centre)


def colours(values: np.ndarray) -> np.ndarray:
    """(n, 3) uint8: dark blue at 0 through magenta to yellow at 1."""
    v = np.clip(np.asarray(values, float), 0, 1)[:, None]
    lo, mid, hi = np.array([30, 30, 120.0]), np.array([200, 40, 150.0]), np.array([255, 230, 40.0])
    c = np.where(v < 0.5, lo + (mid - lo) * (v / 0.5), mid + (hi - mid) * ((v - 0.5) / 0.5))
    return c.astype(np.uint8)


def log_egosphere(rec: Any, data: Any) -> str | None:
    """Log `data.saliency` (a `Saliency`, or None: nothing) under the torso; returns the entity path."""
    sal = getattr(data, "saliency", None)
    if sal is None:
        return None
    import mujoco
    import rerun as rr

    from sensorimotor.recorder.perception.egosphere import icosphere
    from sensorimotor.replay.geometry import load_model, robot_geometry
    from sensorimotor.replay.scene import time_indexes

    model = load_model(data.mjcf)
    geo = robot_geometry(model)
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    torso = geo.names[1]  # the arena's root body: the Nao's torso
    root = d.xpos[model.body(torso).id]
    if isinstance(sal.centre, tuple):  # a point of the world (a fixed camera), relative to the root body
        neck = np.asarray(sal.centre, float) - root
    else:
        neck = d.xpos[model.body(sal.centre).id] - root if sal.centre in geo.names else np.zeros(3)
    path = f"{geo.path_of(torso)}/egosphere"
    nodes = (icosphere(sal.depth)[0] if sal.directions is None else sal.directions) * RADIUS
    rec.log(path, rr.Transform3D(translation=neck), static=True)
    rec.log(f"{path}/nodes", rr.Points3D(nodes, colors=[[90, 90, 110]], radii=[0.002]), static=True)
    pos, col, rad, lengths = [], [], [], []
    for idx, val, att in zip(sal.nodes, sal.values, sal.attended.tolist()):
        c = colours(val)
        r = np.full(len(idx), 0.006, np.float32)
        if att >= 0:
            hit = idx == att
            c[hit] = (255, 40, 40)
            r[hit] = 0.014
        pos.append(nodes[idx]), col.append(c), rad.append(r), lengths.append(len(idx))
    t_ns = np.round(sal.frame * 1e9 / data.fps).astype(np.int64)
    rec.send_columns(f"{path}/saliency", indexes=time_indexes(sal.frame, t_ns), columns=rr.Points3D.columns(
        positions=np.concatenate(pos) if pos else np.zeros((0, 3)), colors=np.concatenate(col),
        radii=np.concatenate(rad)).partition(lengths=np.asarray(lengths, np.int64)))
    return path
