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
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sensorimotor.recorder.pb_encode import (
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
        nf, nj, self._nm = len(frames), len(joints), len(markers)
        nm = self._nm
        # The float64 buffer's layout, in the order the arrays are concatenated per frame.
        sizes = (("tf.t", 3 * nf), ("tf.q", 4 * nf), ("js.p", nj), ("js.v", nj), ("js.e", nj), ("cmd.p", nj),
                 ("mk.uv", 2 * nm), ("mk.xyz", 3 * nm), ("mk.true", 3 * nm))
        self._double_at, at = {}, 0
        for name, n in sizes:
            self._double_at[name] = at
            at += 8 * n
        self._n_doubles = at // 8
        self._no_command = np.zeros(nj)
        self._cache: dict[tuple[int, int, bool, bytes], _Compiled] = {}

    def _compile(self, ts_len: int, frame_len: int, command: bool, detected: bytes) -> _Compiled:
        seen = [i for i, d in enumerate(detected) if d]
        payloads = [
            _prefixed(self._tf.piece(ts_len), "tf."),
            _prefixed(self._js.piece(ts_len), "js."),
            _prefixed(self._cmd.piece(ts_len) if command else JointStatesEncoder.empty_piece(ts_len), "cmd."),
            _prefixed(self._mk.piece(ts_len, frame_len), "mk."),
            _prefixed(self._poses.piece(ts_len, len(seen)), "poses."),
        ]
        records, offsets, at = [], [], 0
        for channel, payload in zip(self.channels, payloads):
            head = _Piece(_HEAD.pack(_OPCODE_MESSAGE, _RECORD_EXTRA + len(payload.data), channel))
            record = _join([head, _raw("seq", 4), _raw("time", 8), _raw("time", 8), payload])
            records.append(record)
            offsets.append(at)
            at += len(record.data)
        offsets.append(at)
        frame = _join(records)

        nm, n_flags, n_ints = self._nm, 2 * self._nm, 12 + ts_len + frame_len
        flags_at = 8 * self._n_doubles
        ints_at = flags_at + n_flags
        const_at = ints_at + n_ints
        source: dict[str, list[tuple[int, int]]] = {  # group -> (pool offset, width) of each slot, in slot order
            "seq": [(ints_at, 4)], "time": [(ints_at + 4, 8)], "ts": [(ints_at + 12, ts_len)],
            "mk.frame": [(ints_at + 12 + ts_len, frame_len)],
            "mk.det": [(flags_at + i, 1) for i in range(nm)], "mk.img": [(flags_at + nm + i, 1) for i in range(nm)],
            "poses.xyz": [(self._double_at["mk.xyz"] + 8 * (3 * i + c), 8) for i in seen for c in range(3)],
        }
        gather = const_at + np.arange(len(frame.data), dtype=np.intp)
        for group, slots in frame.slots.items():
            if group in source:
                src = source[group]
            elif group.endswith(".ts"):
                src = source["ts"]
            else:  # a double array: its slots take the array's values in order
                src = [(self._double_at[group] + 8 * k, 8) for k in range(len(slots))]
            if len(src) == 1:
                src = src * len(slots)
            assert len(src) == len(slots), group
            for pos, (s, width) in zip(slots, src):
                gather[pos:pos + width] = np.arange(s, s + width)
        pool = np.zeros(const_at + len(frame.data), np.uint8)
        pool[const_at:] = np.frombuffer(frame.data, np.uint8)
        compiled = _Compiled(pool=pool, doubles=pool[:flags_at].view(np.float64),
                             flags=pool[flags_at:ints_at].view(np.bool_), ints=memoryview(pool)[ints_at:const_at],
                             gather=gather, out=np.empty(len(frame.data), np.uint8), offsets=tuple(offsets))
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
        np.concatenate((np.ravel(trans), np.ravel(quat), q, qd, effort, self._no_command if command is None
                        else command, np.ravel(uv), np.ravel(xyz), np.ravel(xyz_true)), out=c.doubles)
        np.concatenate((detected, in_image), out=c.flags)
        c.ints[:] = _SEQ_TIME.pack(seq, t_ns) + ts + fr
        np.take(c.pool, c.gather, out=c.out)
        return c.out, c.offsets
