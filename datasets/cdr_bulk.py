"""Bulk decoding of ROS 2 `sensor_msgs/msg/JointState` and `tf2_msgs/msg/TFMessage` (little-endian CDR).

For a fixed set of names (joint names; the transforms' parent and child frames) a bag's messages of these types
all have the same bytes except the time stamps and the doubles. So the first message of each length is parsed
here (CDR rules as `mcap_ros2` reads them: every field aligned to its size from the end of the 4-byte
encapsulation header) into a template of its fixed bytes and its variable slots, and the template is trusted only
if that message decodes, through the bag's own embedded definition (the general decoder), to the same values.
A chunk's messages of that length are then compared with the template (`fast_decode`'s masked 64-bit words) and
their numbers read with numpy views; any other message (other names, a big-endian or damaged one, another
length) is left to the general decoder (`None`).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sensorimotor.datasets.fast_decode import BulkDecoder as _Matcher
from sensorimotor.datasets.fast_decode import _layout, _Layout, read_doubles
from sensorimotor.recorder.log.pb_encode import _Piece
from sensorimotor.recorder.log.record_scan import distinct, gather

JOINT_STATE = "sensor_msgs/msg/JointState"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
#: templates learnt per message length (different name sets of one length); past it, the general decoder
_TEMPLATES_PER_LENGTH = 4
#: the most transforms / joints a template takes (more: the general decoder, bounded by the reader)
_MAX_ENTRIES = 4096


class _Cursor:
    """A walk over one little-endian CDR message that notes where the variable slots are."""

    def __init__(self, data: bytes):
        if len(data) < 4 or data[0] != 0 or data[1] != 1:  # CDR_LE
            raise ValueError("not little-endian CDR")
        self.d, self.p = data, 4
        self.slots: dict[str, list[int]] = {}

    def _align(self, n: int) -> None:
        self.p += (-(self.p - 4)) % n

    def _need(self, n: int) -> None:
        if self.p + n > len(self.d):
            raise ValueError("runs past the end")

    def u32(self) -> int:
        self._align(4)
        self._need(4)
        (v,) = struct.unpack_from("<I", self.d, self.p)
        self.p += 4
        return v

    def string(self) -> str:
        n = self.u32()
        self._need(n)
        s = self.d[self.p:self.p + n]
        self.p += n
        return s[:-1].decode() if n > 1 else ""  # as mcap_ros2: the last byte is the terminator

    def stamp(self) -> None:
        """builtin_interfaces/Time: int32 sec, uint32 nanosec (8 bytes, the slot group "stamp")."""
        self._align(4)
        self.slot("stamp", 8)

    def doubles(self, group: str, n: int) -> None:
        for _ in range(n):
            self._align(8)
            self.slot(group, 8)

    def slot(self, group: str, width: int) -> None:
        self._need(width)
        self.slots.setdefault(group, []).append(self.p)
        self.p += width

    def layout(self) -> _Layout:
        if self.p != len(self.d):
            raise ValueError("bytes after the message")
        return _layout(_Piece(self.d, self.slots), {g: 8 for g in self.slots})


@dataclass
class JointStateBatch:
    """JointState messages decoded in bulk: stamp (n,) ns; position (n, J), velocity, effort (n, 0 or J)."""

    names: list[str]
    frame_id: str
    stamp: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass
class TFBatch:
    """TFMessage messages decoded in bulk: edges (T,) of (parent, child); stamp (n, T) ns; values (n, T, 7) as
    x y z qx qy qz qw."""

    edges: list[tuple[str, str]]
    stamp: np.ndarray
    values: np.ndarray


class CdrRow:
    """Message `index` of a bulk-decoded batch (what the reader yields in place of the decoded message)."""

    __slots__ = ("batch", "index")

    def __init__(self, batch: JointStateBatch | TFBatch, index: int):
        self.batch, self.index = batch, index


def _bits(values: Any) -> bytes:
    return np.asarray(list(values), np.float64).tobytes()


def _ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class _Template:
    """One learnt layout: its bytes and what its messages share (names, counts)."""

    def __init__(self, layout: _Layout, info: Any):
        self.layout, self.info = layout, info


class CdrBulkDecoder:
    """Decodes a chunk's JointState or TFMessage messages of one channel at once.

    Args:
        schema_name: `JOINT_STATE` or `TF_MESSAGE`.
        general: the channel's general decoder (the bag's embedded definition), the oracle of each template.
    """

    def __init__(self, schema_name: str, general: Callable[[bytes], Any]):
        self.kind = schema_name
        self.general = general
        self.templates: dict[int, list[_Template]] = {}
        self.tried: dict[int, int] = {}  # length -> templates tried (learnt or refused)

    # -- learning ------------------------------------------------------------------------------------------
    def _learn(self, data: bytes) -> _Template | None:
        """The template of `data`, if it parses and decodes like the general decoder does."""
        try:
            cur = _Cursor(data)
            if self.kind == JOINT_STATE:
                cur.stamp()
                frame_id = cur.string()
                names = [cur.string() for _ in range(min(cur.u32(), _MAX_ENTRIES + 1))]
                counts = []
                for group in ("position", "velocity", "effort"):
                    n = cur.u32()
                    if n > _MAX_ENTRIES:
                        return None
                    counts.append(n)
                    cur.doubles(group, n)
                if len(names) > _MAX_ENTRIES or counts[0] != len(names) or any(c not in (0, len(names))
                                                                                for c in counts[1:]):
                    return None
                t = _Template(cur.layout(), (names, frame_id, counts))
            else:
                edges = []
                n = cur.u32()
                if n > _MAX_ENTRIES:
                    return None
                for _ in range(n):
                    cur.stamp()
                    parent = cur.string()
                    child = cur.string()
                    cur.doubles("values", 7)
                    edges.append((parent, child))
                t = _Template(cur.layout(), edges)
            msg = self.general(data)
        except Exception:  # not of the layout, or the general decoder refuses it: not a template
            return None
        row = CdrRow(self._batch(t, np.frombuffer(data, np.uint8)[None, :]), 0)
        return t if self._same(row, msg) else None

    def _same(self, row: CdrRow, msg: Any) -> bool:
        """Whether a bulk row holds what the general decoder read (the oracle check of a new template)."""
        b, i = row.batch, row.index
        if isinstance(b, JointStateBatch):
            return (list(msg.name) == b.names and msg.header.frame_id == b.frame_id
                    and _ns(msg.header.stamp) == int(b.stamp[i])
                    and _bits(msg.position) == b.position[i].tobytes()
                    and _bits(msg.velocity) == b.velocity[i].tobytes() and _bits(msg.effort) == b.effort[i].tobytes())
        trs = list(msg.transforms)
        if [(tr.header.frame_id, tr.child_frame_id) for tr in trs] != b.edges:
            return False
        for k, tr in enumerate(trs):
            t, r = tr.transform.translation, tr.transform.rotation
            if _ns(tr.header.stamp) != int(b.stamp[i, k]) or \
                    _bits([t.x, t.y, t.z, r.x, r.y, r.z, r.w]) != b.values[i, k].tobytes():
                return False
        return True

    # -- decoding ------------------------------------------------------------------------------------------
    def decode(self, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> list[CdrRow | None]:
        """The messages `buf[starts[i]:ends[i]]`, each a `CdrRow` or None (decode it the general way)."""
        batches, which, index = self.decode_indexed(buf, starts, ends)
        return [CdrRow(batches[w], i) if w >= 0 else None for w, i in zip(which.tolist(), index.tolist())]

    def decode_indexed(self, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray
                       ) -> tuple[list[JointStateBatch | TFBatch], np.ndarray, np.ndarray]:
        """`decode` as arrays: (batches, which (n,) batch of each message or -1 (the general way), index (n,)
        its row in that batch)."""
        batches: list[JointStateBatch | TFBatch] = []
        which_b = np.full(len(starts), -1, np.intp)
        index = np.zeros(len(starts), np.intp)
        lengths = ends - starts
        for length in distinct(lengths).tolist():
            which = np.flatnonzero(lengths == length)
            mat = gather(buf, starts[which], length)
            templates = self.templates.setdefault(length, [])
            k = 0
            while len(which):
                if k == len(templates):  # learn from the first message no template takes
                    if self.tried.get(length, 0) >= _TEMPLATES_PER_LENGTH:
                        break
                    self.tried[length] = self.tried.get(length, 0) + 1
                    t = self._learn(mat[0].tobytes())
                    if t is None:
                        which, mat = which[1:], mat[1:]
                        continue
                    templates.append(t)
                t = templates[k]
                ok = _Matcher._match(mat, t.layout)
                if ok.any():
                    which_b[which[ok]] = len(batches)
                    index[which[ok]] = np.arange(int(ok.sum()))
                    batches.append(self._batch(t, mat[ok]))
                    which, mat = which[~ok], mat[~ok]
                k += 1
        return batches, which_b, index

    def _batch(self, t: _Template, mat: np.ndarray) -> JointStateBatch | TFBatch:
        n = len(mat)
        lay = t.layout

        def doubles(group: str, *shape: int) -> np.ndarray:
            if group not in lay.doubles:
                return np.zeros((n, *shape))
            return read_doubles(mat, lay.doubles[group]).reshape(n, *shape)

        raw = np.ascontiguousarray(mat[:, lay.doubles["stamp"]]) if "stamp" in lay.doubles else np.zeros((n, 0),
                                                                                                          np.uint8)
        words = raw.view("<u4").reshape(n, -1, 2)
        stamp = words[..., 0].view("<i4").astype(np.int64) * 1_000_000_000 + words[..., 1].astype(np.int64)
        if self.kind == JOINT_STATE:
            names, frame_id, counts = t.info
            j = len(names)
            return JointStateBatch(names, frame_id, stamp[:, 0], doubles("position", j),
                                   doubles("velocity", counts[1]), doubles("effort", counts[2]))
        return TFBatch(t.info, stamp, doubles("values", len(t.info), 7))


def cdr_bulk_decoder(channel: Any, schema: Any, session: Any = None,
                     general: Callable[[bytes], Any] | None = None) -> CdrBulkDecoder | None:
    """The bulk decoder of a foreign channel (a `SessionReader` bulk factory), or None (not one of the two types)."""
    if general is None or channel.message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg" or \
            schema.name not in (JOINT_STATE, TF_MESSAGE):
        return None
    return CdrBulkDecoder(schema.name, general)
