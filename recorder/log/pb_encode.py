"""Per-frame protobuf payloads encoded from numpy arrays through byte templates (the recording's hot path).

Setting a hundred protobuf fields one by one from Python each frame costs about as much as the physics. Every
per-frame message of ours has a fixed layout once its names are known: only doubles, bools and a few varints
(the time stamp, the frame number) change. So each encoder builds the message's bytes once with placeholders,
and per frame writes each array into its slots (8 little-endian bytes per double, 1 byte per bool) with one
numpy assignment. Templates are cached per length of the varint header (a time stamp's seconds and nanos take
1 to 5 bytes each).

The bytes are valid protobuf of the same schemas (`foxglove.FrameTransforms`, `foxglove.JointStates`,
`sensorimotor.MarkerObservations`, `foxglove.PosesInFrame`) and decode to the same values. Unlike the protobuf
library's serializer they also write fields whose value is 0, and a quaternion's w before its x, y, z (proto3
parsers read an explicit 0 like an absent field, and fields in any order). Field numbers are those of the
schemas (tests compare against the protobuf classes).
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Sequence

import numpy as np

_WIRE_VARINT, _WIRE_I64, _WIRE_LEN = 0, 1, 2


@functools.lru_cache(maxsize=4096)
def varint(n: int) -> bytes:
    """Protobuf base-128 varint of a non-negative int (negative ints as their 64-bit two's complement)."""
    n &= (1 << 64) - 1
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _key(field: int, wire: int) -> bytes:
    return varint(field << 3 | wire)


class _Piece:
    """Bytes with the offsets of their slots, by slot group (a group is filled from one array, in order)."""

    def __init__(self, data: bytes = b"", slots: dict[str, list[int]] | None = None):
        self.data = bytes(data)
        self.slots = {k: list(v) for k, v in (slots or {}).items()}

    def __add__(self, other: _Piece) -> _Piece:
        n = len(self.data)
        slots = {k: list(v) for k, v in self.slots.items()}
        for k, v in other.slots.items():
            slots.setdefault(k, []).extend(o + n for o in v)
        return _Piece(self.data + other.data, slots)


def _join(pieces: Sequence[_Piece]) -> _Piece:
    """The pieces one after the other (in one pass: `+` in a loop would copy the slots again for every piece)."""
    data: list[bytes] = []
    slots: dict[str, list[int]] = {}
    n = 0
    for p in pieces:
        for k, v in p.slots.items():
            slots.setdefault(k, []).extend(o + n for o in v)
        data.append(p.data)
        n += len(p.data)
    return _Piece(b"".join(data), slots)


def _double(field: int, group: str) -> _Piece:
    k = _key(field, _WIRE_I64)
    return _Piece(k + bytes(8), {group: [len(k)]})


def _double_slot(group: str) -> _Piece:
    """8 bytes of a double whose key is written by the caller."""
    return _Piece(bytes(8), {group: [0]})


def _bool(field: int, group: str) -> _Piece:
    k = _key(field, _WIRE_VARINT)
    return _Piece(k + b"\x00", {group: [len(k)]})


def _string(field: int, text: str) -> _Piece:
    data = text.encode()
    return _Piece(_key(field, _WIRE_LEN) + varint(len(data)) + data)


def _sub(field: int, inner: _Piece) -> _Piece:
    return _Piece(_key(field, _WIRE_LEN) + varint(len(inner.data))) + inner


def _raw(group: str, size: int) -> _Piece:
    """A placeholder of `size` bytes written per frame (a varint header such as the time stamp)."""
    return _Piece(bytes(size), {group: [0]})


def timestamp(t_ns: int) -> bytes:
    """A `google.protobuf.Timestamp`'s fields (seconds = 1, nanos = 2) for a time in ns."""
    seconds, nanos = divmod(int(t_ns), 1_000_000_000)
    return b"\x08" + varint(seconds) + b"\x10" + varint(nanos)


class _Template:
    """A compiled template: its bytes and, per slot group, the byte indices of its slots.

    `width` gives the bytes per slot of each group (8 for doubles, 1 for bools, the size of a raw field)."""

    def __init__(self, piece: _Piece, width: dict[str, int]):
        self.base = np.frombuffer(piece.data, np.uint8).copy()
        self.index = {g: (np.asarray(v, np.intp)[:, None] + np.arange(width[g])).reshape(-1)
                      for g, v in piece.slots.items()}
        self.repeat = {g: len(v) for g, v in piece.slots.items()}

    def fill(self, doubles: dict[str, np.ndarray], flags: dict[str, np.ndarray] | None = None,
             raws: dict[str, bytes] | None = None) -> bytes:
        buf = self.base.copy()
        index = self.index
        for g, values in doubles.items():
            buf[index[g]] = np.asarray(values, dtype=np.float64).ravel().view(np.uint8)
        for g, values in (flags or {}).items():
            buf[index[g]] = values
        for g, value in (raws or {}).items():
            buf[index[g]] = np.frombuffer(value * self.repeat[g], np.uint8)
        return buf.tobytes()


class FrameTransformsEncoder:
    """`foxglove.FrameTransforms` of fixed (parent, child) pairs, each transform with the frame's time stamp."""

    def __init__(self, frames: Sequence[tuple[str, str]]):
        self.frames = list(frames)
        self._cache: dict[int, _Template] = {}
        self._bodies: list[_Piece] | None = None

    def _transform_bodies(self) -> list[_Piece]:
        """Each transform's fields after its time stamp (names, translation, rotation): the same for every
        `ts_len`, so built once (a session compiles a template per time-stamp length and layout)."""
        if self._bodies is None:
            translation = _join([_double(f, "t") for f in (1, 2, 3)])
            rotation = _join([_double(f, "q") for f in (4, 1, 2, 3)])  # w, x, y, z: the arrays' order
            tail = _join([_sub(4, translation), _sub(5, rotation)])
            self._bodies = [_join([_string(2, parent), _string(3, child), tail]) for parent, child in self.frames]
        return self._bodies

    def piece(self, ts_len: int) -> _Piece:
        """The message with slot groups "t" (trans), "q" (quat) and "ts" (the time stamp, `ts_len` bytes)."""
        stamp = _sub(1, _raw("ts", ts_len))
        return _join([_sub(1, _join([stamp, body])) for body in self._transform_bodies()])

    def _template(self, ts_len: int) -> _Template:
        t = self._cache.get(ts_len)
        if t is None:
            t = self._cache[ts_len] = _Template(self.piece(ts_len), {"t": 8, "q": 8, "ts": ts_len})
        return t

    def encode(self, t_ns: int, trans: np.ndarray, quat_wxyz: np.ndarray) -> bytes:
        """trans (n, 3) m and quat (n, 4) wxyz of each child in its parent."""
        ts = timestamp(t_ns)
        return self._template(len(ts)).fill({"t": trans, "q": quat_wxyz}, raws={"ts": ts})


class JointStatesEncoder:
    """`foxglove.JointStates` of fixed joints: position, and velocity and effort unless `position_only`."""

    def __init__(self, names: Sequence[str], *, position_only: bool = False):
        self.names = list(names)
        self.position_only = position_only
        self._cache: dict[int, _Template] = {}
        self._joints: _Piece | None = None

    def piece(self, ts_len: int) -> _Piece:
        """The message with slot groups "p", "v", "e" (position, velocity, effort) and "ts"."""
        if self._joints is None:  # the joints' fields do not depend on the time stamp: built once
            fields = ((2, "p"),) if self.position_only else ((2, "p"), (3, "v"), (5, "e"))
            self._joints = _join([_sub(2, _join([_string(1, n), *(_double(f, g) for f, g in fields)]))
                                  for n in self.names])
        return _join([_sub(1, _raw("ts", ts_len)), self._joints])

    def _template(self, ts_len: int) -> _Template:
        t = self._cache.get(ts_len)
        if t is None:
            t = self._cache[ts_len] = _Template(self.piece(ts_len), {"p": 8, "v": 8, "e": 8, "ts": ts_len})
        return t

    def encode(self, t_ns: int, position: np.ndarray, velocity: np.ndarray | None = None,
               effort: np.ndarray | None = None) -> bytes:
        """(J,) rad, rad/s and N·m (velocity and effort unless `position_only`)."""
        ts = timestamp(t_ns)
        doubles = {"p": position} if self.position_only else {"p": position, "v": velocity, "e": effort}
        return self._template(len(ts)).fill(doubles, raws={"ts": ts})

    @staticmethod
    def empty(t_ns: int) -> bytes:
        """A `JointStates` with no joints (nothing commanded)."""
        ts = timestamp(t_ns)
        return b"\x0a" + varint(len(ts)) + ts

    @staticmethod
    def empty_piece(ts_len: int) -> _Piece:
        """`empty` as a piece with the slot group "ts"."""
        return _sub(1, _raw("ts", ts_len))


class MarkerObservationsEncoder:
    """`sensorimotor.MarkerObservations` of fixed marker ids, in the frame `frame_id`."""

    def __init__(self, ids: Sequence[str], frame_id: str):
        self.ids = list(ids)
        self.frame_id = frame_id
        self._cache: dict[tuple[int, int], _Template] = {}
        self._markers: _Piece | None = None

    def piece(self, ts_len: int, frame_len: int) -> _Piece:
        """The message with slot groups "det", "img" (bools), "uv", "xyz", "true" (doubles), "ts" and "frame"."""
        if self._markers is None:  # the markers' fields do not depend on the time stamp: built once
            markers = []
            for mid in self.ids:
                inner = _join([_string(1, mid), _bool(2, "det"), _double(3, "uv"), _double(4, "uv"),
                               *(_double(f, "xyz") for f in (5, 6, 7)), *(_double(f, "true") for f in (8, 9, 10)),
                               _bool(11, "img")])
                markers.append(_sub(4, inner))
            self._markers = _join(markers)
        head = _join([_sub(1, _raw("ts", ts_len)), _string(2, self.frame_id),
                      _Piece(_key(3, _WIRE_VARINT)) + _raw("frame", frame_len)])
        return _join([head, self._markers])

    def _template(self, ts_len: int, frame_len: int) -> _Template:
        key = (ts_len, frame_len)
        t = self._cache.get(key)
        if t is None:
            t = self._cache[key] = _Template(self.piece(ts_len, frame_len), {
                "det": 1, "img": 1, "uv": 8, "xyz": 8, "true": 8, "ts": ts_len, "frame": frame_len})
        return t

    def encode(self, t_ns: int, frame: int, detected: np.ndarray, in_image: np.ndarray, uv: np.ndarray,
               xyz: np.ndarray, xyz_true: np.ndarray) -> bytes:
        """detected, in_image (m,) bool; uv (m, 2) px; xyz, xyz_true (m, 3) m."""
        ts, fr = timestamp(t_ns), varint(int(frame))
        return self._template(len(ts), len(fr)).fill({"uv": uv, "xyz": xyz, "true": xyz_true},
                                                     {"det": detected, "img": in_image}, {"ts": ts, "frame": fr})


class PosesInFrameEncoder:
    """`foxglove.PosesInFrame`: the positions of the markers detected this frame (orientation w = 1)."""

    def __init__(self, frame_id: str):
        self.head = _string(2, frame_id).data
        position = _key(1, _WIRE_LEN) + varint(27)
        orientation = _key(2, _WIRE_LEN) + varint(9) + _key(4, _WIRE_I64) + struct.pack("<d", 1.0)
        body = len(position) + 27 + len(orientation)
        prefix = _key(3, _WIRE_LEN) + varint(body) + position
        self._pose = struct.Struct(f"<{len(prefix)}sBdBdBd{len(orientation)}s")
        self._parts = (prefix, orientation)

    def piece(self, ts_len: int, n_points: int) -> _Piece:
        """The message of `n_points` poses with slot groups "xyz" (3 doubles per pose) and "ts"."""
        prefix, orientation = self._parts
        pose = _join([_Piece(prefix + b"\x09"), _double_slot("xyz"), _Piece(b"\x11"), _double_slot("xyz"),
                      _Piece(b"\x19"), _double_slot("xyz"), _Piece(orientation)])
        return _join([_sub(1, _raw("ts", ts_len)), _Piece(self.head), *[pose] * n_points])

    def encode(self, t_ns: int, points: Sequence[tuple[float, float, float]]) -> bytes:
        ts = timestamp(t_ns)
        out = [b"\x0a", varint(len(ts)), ts, self.head]
        prefix, orientation = self._parts
        for x, y, z in points:
            out.append(self._pose.pack(prefix, 0x09, x, 0x11, y, 0x19, z, orientation))
        return b"".join(out)
