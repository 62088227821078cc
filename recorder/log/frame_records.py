"""One frame's five per-frame messages as MCAP message records, gathered from one byte template (the hot path).

The records of a frame are `/tf`, `/robot/joint_states`, `/robot/joint_command`, `/vision/markers` and
`/vision/marker_poses`, in that order, each an MCAP message record (opcode 0x05, record length, channel id,
sequence, log time, publish time) around the payload that `pb_encode`'s encoder of that topic writes, byte for
byte. The record lengths and every constant byte depend only on the frame's layout: the lengths of the time
stamp's and the frame number's varints, whether a command is logged, and which markers are detected (the poses
message holds one pose per detected marker). So one template is compiled per layout, and per frame the arrays
are copied into one float64 buffer, the flags and integers next to it, and the frame's bytes are gathered from
that buffer and the template's constants with one `np.take`: a handful of numpy calls instead of one or more
per message and per array.

`FrameBatch` goes further: per frame it only copies the numbers into a row of its buffers, and `drain` encodes
the frames held (a simulated second) together, one gather per layout over all of that layout's frames: the same
bytes, a few numpy calls per second instead of per frame, and the templates stay in the cache while they work.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sensorimotor.recorder.log.pb_encode import (
    FrameTransformsEncoder, JointStatesEncoder, MarkerObservationsEncoder, PosesInFrameEncoder, _join, _Piece, _raw,
    timestamp, varint,
)

_OPCODE_MESSAGE = 0x05
_HEAD = struct.Struct("<BQH")        # opcode, record length (22 + payload), channel id
_SEQ_TIME = struct.Struct("<IQ")     # sequence, time (log time = publish time)
_RECORD_EXTRA = 22                   # channel 2 + sequence 4 + log time 8 + publish time 8


@dataclass
class _Compiled:
    """A layout's template: `out = pool[gather]`, the pool being [doubles | flags | integers | constants]."""

    pool: np.ndarray      # uint8
    doubles: np.ndarray   # float64 view of the pool's first bytes
    flags: np.ndarray     # bool view: detected (m), in image (m)
    ints: memoryview      # sequence (4), time (8), time stamp (ts_len), frame number (frame_len)
    gather: np.ndarray    # intp, one per byte of the frame
    out: np.ndarray       # uint8, the frame's bytes (reused: consumed before the next frame)
    offsets: tuple[int, ...]  # start of each record in `out`, and its end


@dataclass(frozen=True)
class _Record:
    """One message record's constant bytes and where its per-frame bytes come from in the pool."""

    data: bytes
    at: np.ndarray        # intp, positions in `data` of the bytes written per frame
    source: np.ndarray    # intp, their positions in the pool


#: the compiled records of each session layout seen in this process (frames, joints, markers, frame id, channels)
_RECORDS: dict[tuple, dict[tuple, _Record]] = {}
_MAX_SHARED = 16


def _prefixed(piece: _Piece, prefix: str) -> _Piece:
    return _Piece(piece.data, {prefix + g: v for g, v in piece.slots.items()})


class FrameRecords:
    """Encodes a frame's five message records.

    Args:
        frames: (parent, child) of every `/tf` transform, in order.
        joints: joint names of the joint states and the command.
        markers: marker ids of `/vision/markers`, in order.
        frame_id: the frame of the marker observations and poses.
        channels: the channel ids of the five topics, in the order above.
    """

    def __init__(self, frames: Sequence[tuple[str, str]], joints: Sequence[str], markers: Sequence[str],
                 frame_id: str, channels: Sequence[int]):
        self.channels = tuple(channels)
        self._tf = FrameTransformsEncoder(frames)
        self._js = JointStatesEncoder(joints)
        self._cmd = JointStatesEncoder(joints, position_only=True)
        self._mk = MarkerObservationsEncoder(markers, frame_id)
        self._poses = PosesInFrameEncoder(frame_id)
        nf, nj, nm = len(frames), len(joints), len(markers)
        self._nm = nm
        # The pool's variable part: the float64 arrays in the order they are concatenated per frame, the flags,
        # then the integers (sequence, time, time stamp varints, frame number varint).
        sizes = (("tf.t", 3 * nf), ("tf.q", 4 * nf), ("js.p", nj), ("js.v", nj), ("js.e", nj), ("cmd.p", nj),
                 ("mk.uv", 2 * nm), ("mk.xyz", 3 * nm), ("mk.true", 3 * nm))
        self._double_at, at = {}, 0
        for name, n in sizes:
            self._double_at[name] = at
            at += 8 * n
        self._flags_at = at
        self._ints_at = at + 2 * nm
        self._n_doubles = at // 8
        self._no_command = np.zeros(nj)
        # A layout's records are the same for every session of the same topics and names: shared in the process
        # (the sessions an experiment's worker records one after another compile them once).
        key = (tuple(frames), tuple(joints), tuple(markers), frame_id, self.channels)
        if key not in _RECORDS and len(_RECORDS) >= _MAX_SHARED:
            _RECORDS.clear()
        self._records: dict[tuple, _Record] = _RECORDS.setdefault(key, {})
        self._cache: dict[tuple[int, int, bool, bytes], _Compiled] = {}

    def _sources(self, group: str, n_slots: int, ts_len: int, frame_len: int, seen: Sequence[int]) -> list[int]:
        """The pool offset of each slot of `group`, in slot order."""
        ints = self._ints_at
        if group == "seq":
            return [ints] * n_slots
        if group == "time":
            return [ints + 4] * n_slots
        if group.endswith(".ts"):
            return [ints + 12] * n_slots
        if group == "mk.frame":
            return [ints + 12 + ts_len] * n_slots
        if group == "mk.det":
            return [self._flags_at + i for i in range(self._nm)]
        if group == "mk.img":
            return [self._flags_at + self._nm + i for i in range(self._nm)]
        if group == "poses.xyz":  # the positions of the detected markers
            return [self._double_at["mk.xyz"] + 8 * (3 * i + c) for i in seen for c in range(3)]
        return [self._double_at[group] + 8 * k for k in range(n_slots)]  # an array's values, in order

    def _record(self, k: int, ts_len: int, frame_len: int, command: bool, detected: bytes) -> _Record:
        """Record `k` (0-4) of a layout, compiled once per the part of the layout it depends on."""
        key = (k, ts_len, frame_len if k == 3 else 0, command if k == 2 else False, detected if k == 4 else b"")
        rec = self._records.get(key)
        if rec is not None:
            return rec
        seen = [i for i, d in enumerate(detected) if d]
        if k == 0:
            payload = _prefixed(self._tf.piece(ts_len), "tf.")
        elif k == 1:
            payload = _prefixed(self._js.piece(ts_len), "js.")
        elif k == 2:
            payload = _prefixed(self._cmd.piece(ts_len) if command else JointStatesEncoder.empty_piece(ts_len), "cmd.")
        elif k == 3:
            payload = _prefixed(self._mk.piece(ts_len, frame_len), "mk.")
        else:
            payload = _prefixed(self._poses.piece(ts_len, len(seen)), "poses.")
        head = _Piece(_HEAD.pack(_OPCODE_MESSAGE, _RECORD_EXTRA + len(payload.data), self.channels[k]))
        piece = _join([head, _raw("seq", 4), _raw("time", 8), _raw("time", 8), payload])
        width = {"seq": 4, "time": 8, "mk.frame": frame_len, "mk.det": 1, "mk.img": 1}
        at, source = [], []
        for group, slots in piece.slots.items():
            w = width.get(group, ts_len if group.endswith(".ts") else 8)
            src = self._sources(group, len(slots), ts_len, frame_len, seen)
            assert len(src) == len(slots), group
            at.append((np.asarray(slots, np.intp)[:, None] + np.arange(w)).ravel())
            source.append((np.asarray(src, np.intp)[:, None] + np.arange(w)).ravel())
        rec = self._records[key] = _Record(piece.data, np.concatenate(at), np.concatenate(source))
        return rec

    def _compile(self, ts_len: int, frame_len: int, command: bool, detected: bytes) -> _Compiled:
        records = [self._record(k, ts_len, frame_len, command, detected) for k in range(5)]
        offsets = [0]
        for r in records:
            offsets.append(offsets[-1] + len(r.data))
        const_at = self._ints_at + 12 + ts_len + frame_len
        gather = const_at + np.arange(offsets[-1], dtype=np.intp)
        for r, o in zip(records, offsets):
            gather[o + r.at] = r.source
        pool = np.zeros(const_at + offsets[-1], np.uint8)
        pool[const_at:] = np.frombuffer(b"".join(r.data for r in records), np.uint8)
        compiled = _Compiled(pool=pool, doubles=pool[:self._flags_at].view(np.float64),
                             flags=pool[self._flags_at:self._ints_at].view(np.bool_),
                             ints=memoryview(pool)[self._ints_at:const_at], gather=gather,
                             out=np.empty(offsets[-1], np.uint8), offsets=tuple(offsets))
        self._cache[(ts_len, frame_len, command, detected)] = compiled
        return compiled

    def encode(self, seq: int, t_ns: int, frame: int, trans: np.ndarray, quat: np.ndarray, q: np.ndarray,
               qd: np.ndarray, effort: np.ndarray, command: np.ndarray | None, detected: np.ndarray,
               in_image: np.ndarray, uv: np.ndarray, xyz: np.ndarray, xyz_true: np.ndarray,
               ) -> tuple[np.ndarray, tuple[int, ...]]:
        """The frame's records (uint8 array, valid until the next call) and the start of each record (and the end).

        Args:
            seq: the messages' sequence number; t_ns: their log and publish time (ns); frame: the frame number.
            trans, quat: (n_frames, 3) m and (n_frames, 4) wxyz; q, qd, effort, command: (n_joints,), command
                None when nothing is commanded; detected, in_image: (n_markers,) bool; uv: (n_markers, 2) px;
                xyz, xyz_true: (n_markers, 3) m.
        """
        ts, fr = timestamp(t_ns), varint(int(frame))
        detected = np.asarray(detected, np.bool_)
        key = (len(ts), len(fr), command is not None, detected.tobytes())
        c = self._cache.get(key)
        if c is None:
            c = self._compile(*key)
        # (array methods, not numpy's functions: these wrap them in Python)
        np.concatenate((trans.ravel(), quat.ravel(), q, qd, effort, self._no_command if command is None
                        else command, uv.ravel(), xyz.ravel(), xyz_true.ravel()), out=c.doubles)
        np.concatenate((detected, in_image), out=c.flags)
        c.ints[:] = _SEQ_TIME.pack(seq, t_ns) + ts + fr
        c.pool.take(c.gather, out=c.out)
        return c.out, c.offsets


def _nothing() -> None:
    pass


@dataclass
class _Held:
    """One batch's buffers: a float64 row per frame of [doubles | flags (0 or 1) | pose state], filled by one
    `np.concatenate` per frame, and the frames' integers."""

    buf: np.ndarray                           # (capacity, doubles + 2 * markers + state size) float64
    rows: tuple[list, list]                   # row views up to the flags' end, and from the /tf doubles' end
    frames: list[tuple[int, int, int, bool]]  # seq, time (ns), frame number, commanded
    stated: list[int]                         # the frames added with a pose state


class FrameBatch:
    """Frames held until `drain` encodes them together (byte for byte `FrameRecords.encode` of each, in order).

    `take` hands the frames held over as they are (their buffers; the batch goes on with others) and `encode`
    encodes them, which may happen on another thread (`log_writer.SessionLog` does it on the chunk worker's, while
    the recording's thread steps the physics); `drain` is `encode(take())`. A taken batch's buffers come back for
    reuse with `recycle`.

    Args:
        records: the session's encoder.
        capacity: frames held at most (the frames between two flushes).
        poses: the `/tf` poses of n frames from their pose states, (n, size) -> ((n, frames, 3) m,
            (n, frames, 4) wxyz) (`World.local_poses_many`), for frames added with `pose_state` instead of
            `trans` and `quat`: the poses of a second of frames are then computed together too.
        state_size: the size of a pose state.
    """

    def __init__(self, records: FrameRecords, capacity: int,
                 poses: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None, state_size: int = 0):
        self._r = records
        self._capacity = capacity
        self._poses = poses
        self._state_size = state_size
        self._n_pose = records._double_at["js.p"] // 8  # the /tf doubles at the front of each row: 7 per frame
        self._free: list[_Held] = []  # buffers given back by `recycle` (list.append and pop are atomic)
        self._held = self._new()

    def _new(self) -> _Held:
        if self._free:
            held = self._free.pop()
            held.frames, held.stated = [], []
            return held
        r = self._r
        buf = np.empty((self._capacity, r._n_doubles + 2 * r._nm + self._state_size))
        # Row views taken once (indexing a row builds a new array object every time).
        rows = (list(buf[:, :r._n_doubles + 2 * r._nm]), list(buf[:, self._n_pose:]))
        return _Held(buf, rows, [], [])

    def __len__(self) -> int:
        return len(self._held.frames)

    @property
    def full(self) -> bool:
        return len(self._held.frames) == self._capacity

    def add(self, seq: int, t_ns: int, frame: int, trans: np.ndarray | None, quat: np.ndarray | None,
            q: np.ndarray, qd: np.ndarray, effort: np.ndarray, command: np.ndarray | None, detected: np.ndarray,
            in_image: np.ndarray, uv: np.ndarray, xyz: np.ndarray, xyz_true: np.ndarray,
            pose_state: np.ndarray | None = None) -> None:
        """Hold a frame (the arguments of `FrameRecords.encode`, or `pose_state` (size,) instead of `trans` and
        `quat` when the batch has `poses`; the arrays are copied: the caller may reuse them). Raises IndexError
        when `full`."""
        held = self._held
        i = len(held.frames)
        commanded = command is not None
        if not commanded:
            command = self._r._no_command
        if pose_state is None:
            np.concatenate((trans.ravel(), quat.ravel(), q, qd, effort, command, uv.ravel(), xyz.ravel(),  # type: ignore[union-attr]
                            xyz_true.ravel(), detected, in_image), out=held.rows[0][i])
        else:
            np.concatenate((q, qd, effort, command, uv.ravel(), xyz.ravel(), xyz_true.ravel(), detected, in_image,
                            pose_state), out=held.rows[1][i])
            held.stated.append(i)
        held.frames.append((seq, t_ns, frame, commanded))

    def take(self) -> _Held:
        """The frames held, handed over (for `encode`); the batch is then empty, with other buffers."""
        held, self._held = self._held, self._new()
        return held

    def recycle(self, held: _Held) -> None:
        """Give a taken batch's buffers back once `encode` is done with them."""
        self._free.append(held)

    def drain(self) -> tuple[bytes, list[tuple[int, int, tuple[int, ...]]]]:
        """The held frames' records, one after the other, and per frame (time ns, its start in the bytes, its
        records' offsets from that start as `FrameRecords.encode` gives them); the batch is then empty."""
        held = self.take()
        try:
            return self.encode(held)
        finally:
            self.recycle(held)

    def encode(self, held: _Held, pause: Callable[[], None] | None = None,
               ) -> tuple[bytes, list[tuple[int, int, tuple[int, ...]]]]:
        """`drain`'s result for taken frames (`take`). `pause` is called between the steps (on a worker thread:
        `time.sleep(0)`, which lets a thread waiting for the GIL have it there rather than up to the interpreter's
        switch interval later)."""
        if pause is None:
            pause = _nothing
        frames = held.frames
        if not frames:
            return b"", []
        r, nm = self._r, self._r._nm
        buf, nd = held.buf, r._n_doubles
        if held.stated:
            stated = held.stated
            rows = stated if len(stated) < len(frames) else slice(0, len(frames))
            trans, quat = self._poses(buf[rows, nd + 2 * nm:])  # type: ignore[misc]
            n = len(stated)
            buf[rows, :self._n_pose] = np.concatenate((trans.reshape(n, -1), quat.reshape(n, -1)), axis=1)
            pause()
        detected = (buf[:len(frames), nd:nd + nm] != 0).tobytes()
        groups: dict[tuple, list[int]] = {}
        ints: list[bytes] = []
        for i, (seq, t_ns, frame, commanded) in enumerate(frames):
            ts, fr = timestamp(t_ns), varint(int(frame))
            groups.setdefault((len(ts), len(fr), commanded, detected[i * nm:(i + 1) * nm]), []).append(i)
            ints.append(_SEQ_TIME.pack(seq, t_ns) + ts + fr)
        pause()
        rows: list[Any] = [None] * len(frames)
        layout: list[_Compiled] = [None] * len(frames)  # type: ignore[list-item]
        flags_at, ints_at = r._flags_at, r._ints_at
        for key, members in groups.items():
            c = r._cache.get(key) or r._compile(*key)
            const_at = len(c.pool) - c.offsets[-1]
            pool = np.empty((len(members), len(c.pool)), np.uint8)
            held_rows = buf[members]
            pool[:, :flags_at] = held_rows[:, :nd].view(np.uint8)
            pool[:, flags_at:ints_at] = held_rows[:, nd:nd + 2 * nm]  # 0.0 or 1.0: the bools' bytes
            pool[:, ints_at:const_at] = np.frombuffer(b"".join([ints[i] for i in members]), np.uint8).reshape(
                len(members), -1)
            pool[:, const_at:] = c.pool[const_at:]
            out = pool.take(c.gather, axis=1)
            for i, row in zip(members, out):
                rows[i], layout[i] = row, c
            pause()
        data = b"".join(rows)
        placed, at = [], 0
        for (_, t_ns, _, _), c in zip(frames, layout):
            placed.append((t_ns, at, c.offsets))
            at += c.offsets[-1]
        return data, placed
