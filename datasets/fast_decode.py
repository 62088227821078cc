"""Bulk decoding of our own per-frame messages: a chunk's messages of one topic at once, with numpy.

Our writer lays out `/robot/joint_states`, `/robot/joint_command` and `/vision/markers` the same way in every
frame of a session (`recorder.log.pb_encode`): only the doubles, the flags and a few varints (the time stamp,
the frame number) change. So for a session's joints and markers we compile that layout once per message length
(the varints take 1 to 9 bytes each): which bytes are constant (field tags, lengths, names) and where each number
sits. A chunk's messages of one length are gathered into one (n, length) byte matrix; a message matches when
every constant byte is the template's, every flag byte is 0 or 1 and every varint is well formed, and its
numbers are then read with one `view` per array. A message that does not match (an older writer, the protobuf
library's serializer, a damaged byte) is left to the general protobuf decoder (`None` in `BulkDecoder.decode`),
so the output is the same either way: a matching message is, byte for byte, one the template encoder writes,
which the protobuf decoder reads to the same values (tests/datasets/test_fast_decode.py checks both paths).

The time stamp is checked for form (two varints under tags 1 and 2) but not decoded: the converter uses the
record's log time. `SessionReader` (the one read path) still checks CRCs, record and message sizes first.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.log.metadata import SessionMeta
from sensorimotor.recorder.log.pb_encode import (
    FrameTransformsEncoder, JointStatesEncoder, MarkerObservationsEncoder, _Piece,
)

#: varint lengths the templates cover: a time stamp is tag + seconds + tag + nanos (2 to 10 bytes each varint
#: would be legal; ours take 1-5 for seconds and 1-5 for nanos), a frame number 1 to 9 bytes (< 2**63).
_TS_LENGTHS = range(4, 13)
_FRAME_LENGTHS = range(1, 10)


@dataclass
class _Layout:
    """One message length's template: constant bytes, and the byte columns of each slot group."""

    length: int
    word_mask: np.ndarray           # uint64 per 8 bytes: 0xFF in the bytes that are fixed
    word_const: np.ndarray          # uint64, those bytes (0 elsewhere)
    tail_at: np.ndarray             # intp, the fixed bytes after the last whole word
    tail: np.ndarray                # uint8, their bytes
    doubles: dict[str, np.ndarray]  # group -> intp columns, 8 per value, values in slot order
    flags: dict[str, np.ndarray]    # group -> intp columns, 1 per value
    stamps: list[tuple[int, int]] = field(default_factory=list)  # (start, length) of each time stamp
    frame: tuple[int, int] | None = None  # (start, length) of the frame number varint


def _layout(piece: _Piece, widths: dict[str, int]) -> _Layout:
    data = np.frombuffer(piece.data, np.uint8)
    variable = np.zeros(len(data), bool)
    doubles: dict[str, np.ndarray] = {}
    flags: dict[str, np.ndarray] = {}
    stamps: list[tuple[int, int]] = []
    frame = None
    for group, offsets in piece.slots.items():
        w = widths[group]
        cols = (np.asarray(offsets, np.intp)[:, None] + np.arange(w)).reshape(-1)
        variable[cols] = True
        if group == "ts":
            stamps.extend((o, w) for o in offsets)
        elif group == "frame":
            (o,) = offsets
            frame = (o, w)
        elif w == 1:
            flags[group] = cols
        else:
            doubles[group] = cols
    words = len(data) // 8
    mask = np.where(variable, 0, 0xFF).astype(np.uint8)
    word_mask = mask[:8 * words].view("<u8").copy()
    tail_at = 8 * words + np.flatnonzero(~variable[8 * words:])
    return _Layout(len(data), word_mask, word_mask & data[:8 * words].view("<u8"), tail_at, data[tail_at].copy(),
                   doubles, flags, stamps, frame)


def gather(buf: np.ndarray, starts: np.ndarray, length: int) -> np.ndarray:
    """(n, length) uint8: the `length` bytes at each of `starts` in `buf` (each within it). One memcpy per message:
    `buf` is viewed as overlapping `length`-byte items, one at each byte, and indexed (numpy's fancy indexing of
    a strided window view copies byte by byte, and a join of slices costs a Python step per message)."""
    if length == 0 or not len(starts):
        return np.zeros((len(starts), length), np.uint8)
    items = np.ndarray((max(len(buf) - length + 1, 0),), np.dtype((np.void, length)), buf, 0, (1,))
    return items[starts].view(np.uint8).reshape(-1, length)


def read_doubles(mat: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(n, k) float64 of the little-endian doubles of each row of `mat` (n, L) uint8 whose bytes are `cols`
    (8 per value): read through an unaligned float64 view at byte strides, one element per value."""
    n, length = mat.shape
    if length < 8 or not len(cols):
        return np.zeros((n, 0))
    mat = np.ascontiguousarray(mat)
    every = np.ndarray((n, length - 7), np.dtype("<f8"), mat, 0, (length, 1))  # the double at every byte offset
    return every[:, cols[::8]]


def _varint_ok(r: np.ndarray) -> np.ndarray:
    """(n,) whether each row of (n, w) bytes is exactly one varint (continuation bit on all but the last)."""
    hb = (r & 0x80) != 0
    return hb[:, :-1].all(axis=1) & ~hb[:, -1]


def _varint_value(r: np.ndarray) -> np.ndarray:
    """(n,) int64 values of (n, w <= 9) well-formed varints."""
    v = np.zeros(len(r), np.int64)
    for i in range(r.shape[1]):
        v |= (r[:, i] & 0x7F).astype(np.int64) << (7 * i)
    return v


def _stamp_ok(r: np.ndarray) -> np.ndarray:
    """(n,) whether each row of (n, w) bytes is `08 <varint> 10 <varint>` (a Timestamp's seconds and nanos)."""
    n, w = r.shape
    hb = (r & 0x80) != 0
    # The bytes without continuation bit after the first: the seconds' last byte, the 0x10 tag, the nanos' last.
    ends = ~hb[:, 1:]
    e = np.argmax(ends, axis=1) + 1  # the seconds' last byte
    tag_at = np.minimum(e + 1, w - 1)
    return ((r[:, 0] == 0x08) & (ends.sum(axis=1) == 3) & ~hb[:, -1] & (e + 1 < w - 1)
            & (r[np.arange(n), tag_at] == 0x10))


@dataclass
class JointBatch:
    """Joint messages decoded in bulk: (n, J) rad, rad/s, N·m in `names` order (J = 0: no joints)."""

    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray | None = None
    effort: np.ndarray | None = None

    def values(self, attr: str) -> np.ndarray:
        """(n, J) of "position", "velocity" or "effort" (zeros for a command, which has positions only)."""
        v = getattr(self, attr)
        return np.zeros_like(self.position) if v is None else v


@dataclass
class MarkerBatch:
    """Marker messages decoded in bulk: frame (n,); detected, in_image (n, m); uv (n, m, 2); xyz, xyz_true (n, m, 3)."""

    ids: tuple[str, ...]
    frame: np.ndarray
    detected: np.ndarray
    in_image: np.ndarray
    uv: np.ndarray
    xyz: np.ndarray
    xyz_true: np.ndarray


class Row:
    """Message `index` of a bulk-decoded `batch` (what the reader yields in place of a protobuf message)."""

    __slots__ = ("batch", "index")

    def __init__(self, batch: Any, index: int):
        self.batch, self.index = batch, index


class BulkDecoder:
    """Decodes one topic's messages of a chunk together, for one session's layout.

    Args:
        topic: `/robot/joint_states`, `/robot/joint_command` or `/vision/markers`.
        joints: the session's joint names in message order; markers: its marker ids; frame_id: the markers' frame.
    """

    def __init__(self, topic: str, joints: Sequence[str], markers: Sequence[str], frame_id: str = S.FRAME_TORSO):
        self.topic = topic
        self.joints, self.markers = tuple(joints), tuple(markers)
        self.layouts: dict[int, list[tuple[str, _Layout]]] = {}  # length -> (kind, layout), made when first seen
        self._enc_mk = MarkerObservationsEncoder(self.markers, frame_id)
        self._enc_js = JointStatesEncoder(self.joints, position_only=topic == S.TOPIC_JOINT_COMMAND)
        #: (kind, fixed bytes: the message's length less its varints') of each layout family
        self._fixed = ([("markers", len(self._enc_mk.piece(0, 0).data))] if topic == S.TOPIC_MARKERS else
                       [("joints", len(self._enc_js.piece(0).data))]
                       + ([("empty", len(JointStatesEncoder.empty_piece(0).data))]
                          if topic == S.TOPIC_JOINT_COMMAND else []))

    def _candidates(self, length: int) -> list[tuple[str, _Layout]]:
        """The layouts of messages of `length` bytes (for markers, one per split between the varints)."""
        out = self.layouts.get(length)
        if out is not None:
            return out
        out = self.layouts[length] = []
        for kind, fixed in self._fixed:
            var = length - fixed
            if kind == "markers":
                for ts in _TS_LENGTHS:
                    if var - ts in _FRAME_LENGTHS:
                        out.append((kind, _layout(self._enc_mk.piece(ts, var - ts), {
                            "det": 1, "img": 1, "uv": 8, "xyz": 8, "true": 8, "ts": ts, "frame": var - ts})))
            elif var in _TS_LENGTHS:
                piece = self._enc_js.piece(var) if kind == "joints" else JointStatesEncoder.empty_piece(var)
                out.append((kind, _layout(piece, {"p": 8, "v": 8, "e": 8, "ts": var})))
        return out

    def decode(self, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> list[Row | None]:
        """The messages `buf[starts[i]:ends[i]]` (uint8 buffer, intp bounds), each a `Row` or None (not of the
        layout: decode it the general way)."""
        batches, which, index = self.decode_indexed(buf, starts, ends)
        return [Row(batches[w], i) if w >= 0 else None for w, i in zip(which.tolist(), index.tolist())]

    def decode_indexed(self, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray
                       ) -> tuple[list[JointBatch | MarkerBatch], np.ndarray, np.ndarray]:
        """`decode` as arrays (no object per message): (batches, which (n,) intp batch of each message or -1
        (the general way), index (n,) intp its row in that batch)."""
        batches: list[JointBatch | MarkerBatch] = []
        which_b = np.full(len(starts), -1, np.intp)
        index = np.zeros(len(starts), np.intp)
        lengths = ends - starts
        for length in np.unique(lengths).tolist():
            candidates = self._candidates(length)
            if not candidates:
                continue
            which = np.flatnonzero(lengths == length)
            mat = gather(buf, starts[which], length)
            for c, (kind, lay) in enumerate(candidates):
                ok = self._match(mat, lay)
                if not ok.any():
                    continue
                if c:  # the layout of the last hit first (lengths of several layouts: time stamp vs frame number)
                    candidates.insert(0, candidates.pop(c))
                which_b[which[ok]] = len(batches)
                index[which[ok]] = np.arange(int(ok.sum()))
                batches.append(self._batch(kind, mat[ok], lay))
                if ok.all():
                    break
                which, mat = which[~ok], mat[~ok]
        return batches, which_b, index

    @staticmethod
    def _match(mat: np.ndarray, lay: _Layout) -> np.ndarray:
        # The fixed bytes, 8 at a time (masked 64-bit words), then the tail's one by one.
        words = lay.length // 8
        ok = ((mat[:, :8 * words].view("<u8") & lay.word_mask) == lay.word_const).all(axis=1)
        ok &= (mat[:, lay.tail_at] == lay.tail).all(axis=1)
        for cols in lay.flags.values():
            ok &= (mat[:, cols] <= 1).all(axis=1)
        for start, w in lay.stamps:
            ok &= _stamp_ok(mat[:, start:start + w])
        if lay.frame is not None:
            start, w = lay.frame
            ok &= _varint_ok(mat[:, start:start + w])
        return ok

    def _batch(self, kind: str, mat: np.ndarray, lay: _Layout) -> JointBatch | MarkerBatch:
        n = len(mat)

        def doubles(group: str, *shape: int) -> np.ndarray:
            return read_doubles(mat, lay.doubles[group]).reshape(n, *shape)

        if kind == "empty":
            return JointBatch((), np.zeros((n, 0)))
        if kind == "joints":
            j = len(self.joints)
            if "v" not in lay.doubles:
                return JointBatch(self.joints, doubles("p", j))
            return JointBatch(self.joints, doubles("p", j), doubles("v", j), doubles("e", j))
        m = len(self.markers)
        assert lay.frame is not None
        start, w = lay.frame
        return MarkerBatch(self.markers, _varint_value(mat[:, start:start + w]), mat[:, lay.flags["det"]] == 1,
                           mat[:, lay.flags["img"]] == 1, doubles("uv", m, 2), doubles("xyz", m, 3),
                           doubles("true", m, 3))


@dataclass
class TfBatch:
    """/tf messages decoded in bulk: trans (n, F, 3) m and quat (n, F, 4) wxyz of the children (F,) in their
    parents, in message order."""

    children: tuple[str, ...]
    trans: np.ndarray
    quat: np.ndarray


#: the frame lists a /tf decoder learns at most (a session's /tf has one)
_TF_LAYOUTS = 4


class TfBulkDecoder:
    """Decodes a chunk's /tf messages together. Our writer sends the same (parent, child) transforms in every
    frame of a session (`pb_encode.FrameTransformsEncoder`) but the session record does not list them: the
    layout is learnt from the first message of a length no layout takes, decoded by the general decoder, and a
    message is taken only when its bytes are that layout's (so the general decoder would read the same)."""

    def __init__(self, general: Any):
        self.general = general
        self.encoders: list[FrameTransformsEncoder] = []
        self.children: list[tuple[str, ...]] = []
        self.layouts: dict[int, list[tuple[int, _Layout]]] = {}  # length -> (encoder, layout)
        self.tried = 0

    def _candidates(self, length: int) -> list[tuple[int, _Layout]]:
        out = self.layouts.get(length)
        if out is None:
            out = self.layouts[length] = []
            for e, enc in enumerate(self.encoders):
                for ts in _TS_LENGTHS:
                    piece = enc.piece(ts)
                    if len(piece.data) == length:
                        out.append((e, _layout(piece, {"t": 8, "q": 8, "ts": ts})))
        return out

    def _learn(self, message: bytes) -> bool:
        """A new layout from a message (its transforms' frames), if the general decoder reads it."""
        if self.tried >= _TF_LAYOUTS:
            return False
        self.tried += 1
        try:
            msg = self.general(message)
            frames = [(tr.parent_frame_id, tr.child_frame_id) for tr in msg.transforms]
        except Exception:  # (refused at its place by the general decoder)
            return False
        if not frames or any(enc.frames == frames for enc in self.encoders):
            return False
        self.encoders.append(FrameTransformsEncoder(frames))
        self.children.append(tuple(c for _, c in frames))  # (one tuple per layout: batches of it share it)
        self.layouts.clear()
        return True

    def decode(self, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> list[Row | None]:
        batches, which, index = self.decode_indexed(buf, starts, ends)
        return [Row(batches[w], i) if w >= 0 else None for w, i in zip(which.tolist(), index.tolist())]

    def decode_indexed(self, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray
                       ) -> tuple[list[TfBatch], np.ndarray, np.ndarray]:
        """As `BulkDecoder.decode_indexed`."""
        batches: list[TfBatch] = []
        which_b = np.full(len(starts), -1, np.intp)
        index = np.zeros(len(starts), np.intp)
        lengths = ends - starts
        for length in np.unique(lengths).tolist():
            which = np.flatnonzero(lengths == length)
            mat = gather(buf, starts[which], length)
            learnt = False
            while len(which):
                for e, lay in self._candidates(length):
                    ok = BulkDecoder._match(mat, lay)
                    if ok.any():
                        which_b[which[ok]] = len(batches)
                        index[which[ok]] = np.arange(int(ok.sum()))
                        batches.append(self._batch(e, mat[ok], lay))
                        which, mat = which[~ok], mat[~ok]
                if not len(which) or learnt or not self._learn(mat[0].tobytes()):
                    break
                learnt = True  # (one new layout per length and chunk batch)
        return batches, which_b, index

    def _batch(self, e: int, mat: np.ndarray, lay: _Layout) -> TfBatch:
        n, f = len(mat), len(self.encoders[e].frames)
        return TfBatch(self.children[e], read_doubles(mat, lay.doubles["t"]).reshape(n, f, 3),
                       read_doubles(mat, lay.doubles["q"]).reshape(n, f, 4))


#: the topics `bulk_decoder` handles
BULK_TOPICS = (S.TOPIC_JOINT_STATES, S.TOPIC_JOINT_COMMAND, S.TOPIC_MARKERS, S.TOPIC_TF)


def bulk_decoder(channel: Any, schema: Any, session: SessionMeta | None, general: Any = None
                 ) -> BulkDecoder | TfBulkDecoder | None:
    """The session's bulk decoder of a channel (a `SessionReader` bulk factory), or None (not one of ours, no
    session record yet, or nothing to lay out)."""
    topic = channel.topic
    if session is None or topic not in BULK_TOPICS or channel.message_encoding != "protobuf":
        return None
    if topic == S.TOPIC_TF:
        return TfBulkDecoder(general) if general is not None else None
    if topic == S.TOPIC_MARKERS and not session.markers:
        return None
    if topic != S.TOPIC_MARKERS and not session.joints:
        return None
    return BulkDecoder(topic, session.joints, session.markers)


# -- gathering rows (the converter's row groups mix bulk rows and protobuf messages) ---------------------------
def _runs(rows: Sequence[object]) -> list[tuple[int, int]]:
    """[start, stop) of each run of consecutive rows: a run of `Row`s of one batch, or a single other row."""
    # One key per row (its batch's id, or a unique negative number), runs where the key changes: in numpy,
    # since a row group holds thousands of rows.
    keys = np.array([id(r.batch) if r.__class__ is Row else -1 - i  # type: ignore[attr-defined]
                     for i, r in enumerate(rows)], np.int64)
    if not len(keys):
        return []
    cuts = np.flatnonzero(keys[1:] != keys[:-1]) + 1
    bounds = [0, *cuts.tolist(), len(keys)]
    return list(zip(bounds[:-1], bounds[1:]))


def joint_values(rows: Sequence[object], attr: str, width: int) -> np.ndarray:
    """(len(rows), width) float64: `attr` ("position", "velocity", "effort") of each joints message, a `Row` of
    a `JointBatch` or a decoded protobuf joints container (`width` joints each)."""
    parts = []
    for i, j in _runs(rows):
        r = rows[i]
        if isinstance(r, Row):
            batch = r.batch
            assert isinstance(batch, JointBatch)
            first = r.index
            if rows[j - 1].index - first == j - 1 - i:  # type: ignore[attr-defined]  # consecutive: a slice
                parts.append(batch.values(attr)[first:first + j - i])
            else:
                parts.append(batch.values(attr)[[rows[k].index for k in range(i, j)]])  # type: ignore[attr-defined]
        else:
            parts.append(np.array([getattr(x, attr) for x in r], np.float64).reshape(1, width))  # type: ignore
    return np.concatenate(parts) if parts else np.zeros((0, width))


@dataclass
class MarkerColumns:
    """The marker table's columns of a row group: counts (frames,) entries per frame; the rest (entries, ...)."""

    counts: np.ndarray
    ids: list[str]
    detected: np.ndarray
    in_image: np.ndarray
    uv: np.ndarray
    xyz: np.ndarray
    xyz_true: np.ndarray


def marker_columns(rows: Sequence[object]) -> MarkerColumns:
    """Each frame's markers (a `Row` of a `MarkerBatch`, a list of protobuf observations, or None) as columns."""
    counts = np.zeros(len(rows), np.int64)
    ids: list[str] = []
    det, img, uv, xyz, true = [], [], [], [], []
    for i, j in _runs(rows):
        r = rows[i]
        if isinstance(r, Row):
            b = r.batch
            assert isinstance(b, MarkerBatch)
            idx = [rows[k].index for k in range(i, j)]  # type: ignore[attr-defined]
            m = len(b.ids)
            counts[i:j] = m
            ids.extend(b.ids * (j - i))
            det.append(b.detected[idx].reshape(-1))
            img.append(b.in_image[idx].reshape(-1))
            uv.append(b.uv[idx].reshape(-1, 2))
            xyz.append(b.xyz[idx].reshape(-1, 3))
            true.append(b.xyz_true[idx].reshape(-1, 3))
        elif r:
            obs = list(r)  # type: ignore[call-overload]
            counts[i] = len(obs)
            ids.extend(o.id for o in obs)
            det.append(np.array([o.detected for o in obs], bool))
            img.append(np.array([o.in_image for o in obs], bool))
            uv.append(np.array([(o.u, o.v) for o in obs], np.float64).reshape(-1, 2))
            xyz.append(np.array([(o.x, o.y, o.z) for o in obs], np.float64).reshape(-1, 3))
            true.append(np.array([(o.x_true, o.y_true, o.z_true) for o in obs], np.float64).reshape(-1, 3))

    def cat(parts: list[np.ndarray], shape: tuple[int, ...], dtype: type) -> np.ndarray:
        return np.concatenate(parts) if parts else np.zeros(shape, dtype)

    return MarkerColumns(counts, ids, cat(det, (0,), bool), cat(img, (0,), bool), cat(uv, (0, 2), float),
                         cat(xyz, (0, 3), float), cat(true, (0, 3), float))
