"""The converter's writer of one session's frames and markers tables: columns buffered as numpy blocks, written in
row groups of `batch_frames` frames (memory bounded by it, whatever the session's length).

Frames come in two forms: one at a time (`FrameWriter.add`: decoded protobuf messages or bulk `fast_decode.Row`s,
what the general path reads), gathered into lists and turned into columns once per run of frames; and whole
blocks of frames already in columns (`FrameWriter.add_block`: `ingest`'s frames grouped with numpy from the
bulk decoder's runs). Both end as the same `Block`, so a row group may mix them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from sensorimotor.datasets import fast_decode as fd
from sensorimotor.datasets import format as fmt
from sensorimotor.errors import InputFileError

#: Dictionary encoding only for the string columns (labels, marker ids; names absent from a table are ignored):
#: pyarrow tries it on every column by default, and on our doubles it costs half of the write and makes the files
#: larger (30-min session: write 0.35 -> 0.17 CPU s, 18.0 -> 13.3 MiB), the same rows either way.
PARQUET_OPTIONS: dict[str, Any] = {"compression": "zstd", "compression_level": 3,
                                   "use_dictionary": ["action", "target", "marker"]}

_LABELS = ("segment", "action", "target", "episode")


@dataclass
class Block:
    """n consecutive frames in columns: t, frame (n,) int64; joints (n, W) float64 in the order of the session's
    robots' joints with null masks (n,) bool (True: no message); markers their table's columns; mocap_pos
    (n, 3B) m and mocap_quat (n, 4B) wxyz of the B mocap bodies, mocap_null (n,) bool; labels lists (n,)."""

    t: np.ndarray
    frame: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    eff: np.ndarray
    qnull: np.ndarray
    cmd: np.ndarray
    cnull: np.ndarray
    markers: fd.MarkerColumns
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    mocap_null: np.ndarray
    labels: dict[str, list[Any]]

    def __len__(self) -> int:
        return len(self.t)

    def cut(self, k: int) -> tuple[Block, Block]:
        """(frames [0, k), frames [k, n))."""
        e = int(self.markers.counts[:k].sum())
        mk = self.markers
        head = fd.MarkerColumns(mk.counts[:k], mk.ids[:e], mk.detected[:e], mk.in_image[:e], mk.uv[:e],
                                mk.xyz[:e], mk.xyz_true[:e])
        tail = fd.MarkerColumns(mk.counts[k:], mk.ids[e:], mk.detected[e:], mk.in_image[e:], mk.uv[e:],
                                mk.xyz[e:], mk.xyz_true[e:])
        arrays = ("t", "frame", "q", "qd", "eff", "qnull", "cmd", "cnull", "mocap_pos", "mocap_quat", "mocap_null")
        return (Block(*(getattr(self, a)[:k] for a in arrays[:8]), head,  # type: ignore[arg-type]
                      *(getattr(self, a)[:k] for a in arrays[8:]), {n: v[:k] for n, v in self.labels.items()}),
                Block(*(getattr(self, a)[k:] for a in arrays[:8]), tail,  # type: ignore[arg-type]
                      *(getattr(self, a)[k:] for a in arrays[8:]), {n: v[k:] for n, v in self.labels.items()}))

    @staticmethod
    def concat(blocks: list[Block]) -> Block:
        if len(blocks) == 1:
            return blocks[0]

        def cat(name: str) -> np.ndarray:
            return np.concatenate([getattr(b, name) for b in blocks])

        mks = [b.markers for b in blocks]
        markers = fd.MarkerColumns(np.concatenate([m.counts for m in mks]), [i for m in mks for i in m.ids],
                                   *(np.concatenate([getattr(m, a) for m in mks])
                                     for a in ("detected", "in_image", "uv", "xyz", "xyz_true")))
        return Block(cat("t"), cat("frame"), cat("q"), cat("qd"), cat("eff"), cat("qnull"), cat("cmd"),
                     cat("cnull"), markers, cat("mocap_pos"), cat("mocap_quat"), cat("mocap_null"),
                     {n: [v for b in blocks for v in b.labels[n]] for n in _LABELS})


def no_markers(n: int) -> fd.MarkerColumns:
    """The marker columns of n frames without a markers message."""
    return fd.MarkerColumns(np.zeros(n, np.int64), [], np.zeros(0, bool), np.zeros(0, bool), np.zeros((0, 2)),
                            np.zeros((0, 3)), np.zeros((0, 3)))


class FrameWriter:
    """Accumulates frame and marker rows and writes them in row groups of `batch_frames` frames."""

    def __init__(self, folder: Path, batch_frames: int) -> None:
        self.folder = folder
        self.batch = batch_frames
        self.source = ""  # the file converted, for messages
        #: the session's robots and their joints, in the order of the joint vector the writer builds
        self.robots: dict[str, tuple[str, ...]] = {}
        self.schema: pa.Schema | None = None
        self._frames: pq.ParquetWriter | None = None  # opened at the first row group, once the robots are known
        self.markers = pq.ParquetWriter(folder / "markers.parquet", fmt.MARKERS_SCHEMA, **PARQUET_OPTIONS)
        self.n_frames = 0
        self.n_markers = 0
        self.sim_order: np.ndarray | None = None  # indices into the joint vector, MJCF order
        self.mocap: list[str] = []  # mocap bodies whose poses go into mocap_pos / mocap_quat, mocap order
        self._mocap_index: list[int] | None = None  # their positions in the /tf message
        self.layouts: dict[str, tuple[int, np.ndarray | None]] = {}
        self._blocks: list[Block] = []  # frames in columns, not written yet
        self._buffered = 0  # frames in _blocks and in the lists
        self._reset()

    def _reset(self) -> None:
        # Frames added one at a time keep the decoded protobuf containers (or bulk rows); their fields are pulled
        # out once per run of such frames (`_seal`), much cheaper than per-message Python tuples.
        self.f: dict[str, list[Any]] = {k: [] for k in ("t", "frame", "js", "cmd", "markers", "tf", *_LABELS)}

    def set_layout(self, key: str, layout: tuple[int, np.ndarray | None]) -> None:
        """The layout (joints per message, permutation) of the `key` ("js"/"cmd") messages of the frames added
        one at a time that follow; a change first turns the frames added before into columns with the old one."""
        old = self.layouts.get(key)
        if old is not None and (layout[0] != old[0] or not _same(layout[1], old[1])):
            self._seal()
        self.layouts[key] = layout

    def add(self, t: int, frame: int, js: Any, cmd: Any, markers: Any, seg: tuple, tf: Any = None) -> None:
        """One frame: its joints containers (or bulk rows, or None), its markers (a bulk row, a list of
        observations or None), its labels (segment, action, target, episode) and its /tf message (or None)."""
        f = self.f
        f["t"].append(t)
        f["frame"].append(frame)
        f["js"].append(js)
        f["cmd"].append(cmd)
        f["markers"].append(markers)
        f["tf"].append(tf)
        f["segment"].append(seg[0])
        f["action"].append(seg[1])
        f["target"].append(seg[2])
        f["episode"].append(seg[3])
        self._buffered += 1
        if self._buffered >= self.batch:
            self.flush()

    def add_block(self, block: Block) -> None:
        """Frames already in columns (after every frame added before)."""
        if not len(block):
            return
        self._seal()
        self._blocks.append(block)
        self._buffered += len(block)
        if self._buffered >= self.batch:
            self.flush()

    @property
    def width(self) -> int:
        return sum(len(j) for j in self.robots.values())

    def _mocap_arrays(self, rows: list[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """mocap_pos (n, 3B), mocap_quat (n, 4B, wxyz) and null mask (n,) of frames from their /tf messages."""
        n, b = len(rows), len(self.mocap)
        pos, quat, null = np.zeros((n, 3 * b)), np.zeros((n, 4 * b)), np.ones(n, bool)
        if not b:
            return pos, quat, null
        for k, msg in enumerate(rows):
            if isinstance(msg, fd.Row):  # bulk-decoded (fast_decode.TfBatch)
                b, i = msg.batch, msg.index
                idx = self.mocap_index(b.children)
                pos[k], quat[k], null[k] = b.trans[i, idx].reshape(-1), b.quat[i, idx].reshape(-1), False
                continue
            trs = msg.transforms if msg is not None else None
            if trs is None:
                continue
            idx = self._mocap_index
            if idx is None or any(i >= len(trs) or trs[i].child_frame_id != c for i, c in zip(idx, self.mocap)):
                names = [tr.child_frame_id for tr in trs]
                if not all(c in names for c in self.mocap):
                    lacking = ", ".join(c for c in self.mocap if c not in names)
                    raise InputFileError(f"{self.source}: /tf lacks the mocap bod(ies) {lacking}")
                idx = self._mocap_index = [names.index(c) for c in self.mocap]
            p: list[float] = []
            r: list[float] = []
            for i in idx:
                tr = trs[i]
                p += [tr.translation.x, tr.translation.y, tr.translation.z]
                r += [tr.rotation.w, tr.rotation.x, tr.rotation.y, tr.rotation.z]
            pos[k], quat[k], null[k] = p, r, False
        return pos, quat, null

    def mocap_index(self, children: tuple[str, ...]) -> list[int]:
        """Where the mocap bodies are among a /tf message's children (the first of each name)."""
        if not all(c in children for c in self.mocap):
            lacking = ", ".join(c for c in self.mocap if c not in children)
            raise InputFileError(f"{self.source}: /tf lacks the mocap bod(ies) {lacking}")
        return [children.index(c) for c in self.mocap]

    def _joints(self, key: str, attr: str) -> tuple[np.ndarray, np.ndarray]:
        """(n, width) values of `attr` ("position", ...) of the listed frames in the order of `robots`' joints
        and the (n,) null mask."""
        rows = self.f[key]
        n = len(rows)
        width = self.width
        mask = np.fromiter((r is None for r in rows), bool, n)
        out = np.zeros((n, width))
        if mask.all():
            return out, mask
        msg_width, perm = self.layouts.get(key, (width, None))
        present = [r for r in rows if r is not None]
        flat = fd.joint_values(present, attr, msg_width)
        out[~mask] = flat[:, perm] if perm is not None else flat[:, :width]
        return out, mask

    def _seal(self) -> None:
        """The frames added one at a time, as a block (with the current layouts)."""
        f = self.f
        if not f["t"]:
            return
        q, qnull = self._joints("js", "position")
        qd, _ = self._joints("js", "velocity")
        eff, _ = self._joints("js", "effort")
        cmd, cnull = self._joints("cmd", "position")
        pos, quat, mnull = self._mocap_arrays(f["tf"])
        self._blocks.append(Block(np.asarray(f["t"], np.int64), np.asarray(f["frame"], np.int64), q, qd, eff, qnull,
                                  cmd, cnull, fd.marker_columns(f["markers"]), pos, quat, mnull,
                                  {n: f[n] for n in _LABELS}))
        self._reset()

    @property
    def robot_entries(self) -> fmt.Robots:
        """The session's robots as dataset.json names them."""
        return {r: fmt.robot_entry(r, js) for r, js in self.robots.items()}

    @staticmethod
    def _fsl(values: np.ndarray, mask: np.ndarray | None) -> pa.Array:
        n, width = values.shape
        return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), width,
                                                 mask=pa.array(mask) if mask is not None and mask.any() else None)

    @staticmethod
    def _list(values: np.ndarray, null: np.ndarray) -> pa.Array:
        """A list<double> column of (n, k) values, rows null where `null` (no values stored for them)."""
        n, k = values.shape
        if null.all():
            return pa.nulls(n, pa.list_(pa.float64()))
        keep = ~null
        offsets = np.zeros(n + 1, np.int32)
        offsets[1:] = np.cumsum(keep * k)
        return pa.ListArray.from_arrays(pa.array(offsets), pa.array(values[keep].reshape(-1)),
                                        mask=pa.array(null) if null.any() else None)

    def _robot_columns(self, values: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, pa.Array]:
        """The joint-vector columns of the session's robots (a file holds only its own robots' columns)."""
        out: dict[str, pa.Array] = {}
        start = 0
        entries = self.robot_entries
        for robot, entry in entries.items():
            span = slice(start, start + len(entry["joints"]))
            start = span.stop
            for quantity, col in fmt.robot_columns(entries, robot).items():
                v, mask = values[quantity]
                out[col] = self._fsl(np.ascontiguousarray(v[:, span]), mask)
        return out

    @property
    def frames(self) -> pq.ParquetWriter:
        if self._frames is None:
            self.schema = fmt.frames_schema(self.robot_entries)
            self._frames = pq.ParquetWriter(self.folder / "frames.parquet", self.schema, **PARQUET_OPTIONS)
        return self._frames

    def flush(self, *, last: bool = False) -> None:
        """Write the buffered frames in whole row groups of `batch_frames` (`last`: all of them)."""
        self._seal()
        if not self._blocks:
            return
        block = Block.concat(self._blocks)
        k = len(block) if last else len(block) // self.batch * self.batch
        self._blocks = []
        if k < len(block):  # the rest waits for the next row group
            block, rest = block.cut(k)
            self._blocks.append(rest)
        self._buffered = sum(len(r) for r in self._blocks)
        while len(block) > self.batch:
            head, block = block.cut(self.batch)
            self._write(head)
        if len(block):
            self._write(block)

    def _write(self, b: Block) -> None:
        n = len(b)
        joints = self._robot_columns({"joint_position": (b.q, b.qnull), "joint_velocity": (b.qd, b.qnull),
                                      "joint_effort": (b.eff, b.qnull), "joint_command": (b.cmd, b.cnull)})
        if self.sim_order is not None:
            # sim_qpos: the measured joint positions permuted into MJCF joint order.
            sq = b.q[:, self.sim_order]
            offsets = pa.array(np.arange(n + 1, dtype=np.int32) * sq.shape[1])
            sim = pa.ListArray.from_arrays(offsets, pa.array(sq.reshape(-1)),
                                           mask=pa.array(b.qnull) if b.qnull.any() else None)
        else:
            sim = pa.nulls(n, pa.list_(pa.float64()))
        null_list = pa.nulls(n, pa.list_(pa.float64()))
        lab = b.labels
        columns = {"t": pa.array(b.t, pa.int64()), "frame": pa.array(b.frame, pa.int64()), **joints,
                   "sim_qpos": sim, "mocap_pos": self._list(b.mocap_pos, b.mocap_null),
                   "mocap_quat": self._list(b.mocap_quat, b.mocap_null), "object_pos": null_list,
                   "segment": pa.array(lab["segment"], pa.int64()), "action": pa.array(lab["action"], pa.string()),
                   "target": pa.array(lab["target"], pa.string()), "episode": pa.array(lab["episode"], pa.int64())}
        frames = self.frames
        assert self.schema is not None
        frames.write_table(pa.Table.from_arrays([columns[name] for name in self.schema.names], schema=self.schema))
        self.n_frames += n
        mc = b.markers
        if mc.ids:
            table = pa.Table.from_arrays([
                pa.array(np.repeat(b.t, mc.counts)), pa.array(np.repeat(b.frame, mc.counts)),
                pa.array(mc.ids, pa.string()), pa.array(mc.detected, pa.bool_()),
                pa.array(mc.in_image, pa.bool_()), pa.array(np.ascontiguousarray(mc.uv[:, 0])),
                pa.array(np.ascontiguousarray(mc.uv[:, 1])), self._fsl(mc.xyz, None), self._fsl(mc.xyz_true, None),
            ], schema=fmt.MARKERS_SCHEMA)
            self.markers.write_table(table)
            self.n_markers += len(mc.ids)

    def close(self) -> None:
        self.flush(last=True)
        self.frames.close()  # a session without frames still leaves a (valid, empty) file
        self.markers.close()


def _same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))
