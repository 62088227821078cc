"""`open_dataset(path) -> Dataset`: read access to a converted dataset (tables as `pyarrow.Table`)."""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from sensorimotor.datasets import format as fmt
from sensorimotor.datasets import store
from sensorimotor.datasets.features import SessionArrays
from sensorimotor.datasets.transitions import Transitions, build_transitions
from sensorimotor.errors import DatasetError, UsageError
from sensorimotor.paths import inside


def fsl_to_numpy(column: pa.ChunkedArray | pa.Array, width: int) -> np.ndarray:
    """A fixed-size-list column -> (n, width) float64, NaN where the list is null."""
    arr = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    n = len(arr)
    if n == 0:
        return np.empty((0, width))
    # .values keeps the slots of null lists (unlike .flatten()), so the reshape stays aligned.
    values = arr.values.slice(arr.offset * width, n * width)
    out = values.to_numpy(zero_copy_only=False).astype(np.float64, copy=True).reshape(n, width)
    if arr.null_count:
        out[np.asarray(arr.is_null())] = np.nan
    return out


def _read(path: Path, **kwargs: object) -> pa.Table:
    """A partition file, or one DatasetError line when it is damaged (never a traceback)."""
    try:
        return pq.read_table(path, **kwargs)  # type: ignore[arg-type]
    except (pa.ArrowException, OSError) as exc:
        raise DatasetError(f"{str(path)!r} cannot be read ({' '.join(str(exc).split())}): run `sensorimotor "
                           "dataset validate` on the dataset") from None


@dataclass(frozen=True)
class Dataset:
    """A dataset folder (DESIGN §5). Open it with `open_dataset`.

    Attributes:
        root: the folder.
        info: the content of dataset.json.
    """

    root: Path
    info: fmt.DatasetInfo

    @cached_property
    def sessions(self) -> pa.Table:
        """One row per session (see `format.SESSIONS_SCHEMA`; `robots` derived for formats 1 and 2)."""
        table = store.read_table(self.root, fmt.SESSIONS_FILE, fmt.SESSIONS_SCHEMA, counts=self.info.counts)
        if self.info.version < 3:
            from sensorimotor.datasets.legacy import session_robots

            table = session_robots(table, self.info)
        return table

    @cached_property
    def segments(self) -> pa.Table:
        """Labelled segments: session, segment, start_frame (incl.), end_frame (excl.), action, target, episode."""
        return store.read_table(self.root, fmt.SEGMENTS_FILE, fmt.SEGMENTS_SCHEMA, counts=self.info.counts)

    @property
    def session_ids(self) -> list[str]:
        return self.sessions.column("session").to_pylist()

    @property
    def features(self) -> dict[str, fmt.Feature]:
        """Declared columns: name -> Feature(dtype, shape, names, unit, frame)."""
        return dict(self.info.features)

    @property
    def fingerprint(self) -> str:
        """A stable hash of the contents: the format version and the sorted source sha256s (16 hex)."""
        h = hashlib.sha256(self.info.format_version.encode())
        for sha in sorted(self.sessions.column("source_sha256").to_pylist()):
            h.update(sha.encode())
        return h.hexdigest()[:16]

    def session_row(self, session: str) -> dict:
        rows = self.sessions.filter(pc.equal(self.sessions.column("session"), session)).to_pylist()
        if not rows:
            raise UsageError(f"unknown session {session!r}: the dataset has {', '.join(self.session_ids) or 'none'}")
        return rows[0]

    def part_file(self, table: str, session: str) -> Path:
        """The Parquet file of `session` in `table` (frames or markers), checked to lie inside the dataset."""
        self.session_row(session)
        fmt.partition_dir(self.root, table, session)  # checks the id
        # Resolved inside the dataset: a partition that is a link to elsewhere is refused, not read.
        return inside(self.root, f"{table}/{fmt.PARTITION_TEMPLATE.format(session=session)}/{fmt.PART_FILE}",
                      "partition file")

    def frames(self, session: str, columns: list[str] | None = None) -> pa.Table:
        """The frames of one session (one row per frame, sorted by frame), in the dataset's schema: the columns of a
        robot the session does not have are nulls."""
        return _read(self.part_file(fmt.FRAMES_DIR, session), columns=columns, schema=self.info.frames_schema)

    def markers(self, session: str, marker: str | list[str] | None = None) -> pa.Table:
        """The marker observations of one session (one row per frame and marker), optionally of some markers."""
        filters = None
        if marker is not None:
            filters = [("marker", "in", [marker] if isinstance(marker, str) else list(marker))]
        return _read(self.part_file(fmt.MARKERS_DIR, session), filters=filters, schema=fmt.MARKERS_SCHEMA)

    def camera(self, session: str) -> pa.Table:
        """The camera images of one session (one row per image, `format.CAMERA_SCHEMA`; empty without images)."""
        from sensorimotor.datasets.camera import read_camera

        return read_camera(self.part_file(fmt.CAMERA_DIR, session))

    def attention(self, session: str) -> pa.Table:
        """An attention session's node saliencies (one row per iteration, `format.ATTENTION_SCHEMA`; empty for
        other sessions and older datasets)."""
        from sensorimotor.datasets.attention import read_attention

        return read_attention(self.part_file(fmt.ATTENTION_DIR, session))

    def egosphere(self, depth: int) -> np.ndarray | None:
        """(N, 3) node directions of the depth-`depth` ego-sphere (torso axes, from dataset.json), or None when
        the dataset holds no attention session of that depth."""
        sphere = self.info.egospheres.get(str(depth))
        return None if sphere is None else np.asarray(sphere["directions"], dtype=np.float64)

    def frame_files(self) -> list[Path]:
        return [self.part_file(fmt.FRAMES_DIR, s) for s in self.session_ids]

    def marker_files(self) -> list[Path]:
        return [self.part_file(fmt.MARKERS_DIR, s) for s in self.session_ids]

    def model_file(self, session: str) -> Path | None:
        """The MJCF of `session` (``models/<mjcf_sha256>.xml``, checked to lie inside the dataset), or None."""
        sha = self.session_row(session).get("mjcf_sha256")
        if not sha:
            return None
        return inside(self.root, f"{fmt.MODELS_DIR}/{fmt.model_file(self.root, sha).name}", "model file")

    def where_columns(self) -> list[str]:
        """The columns a `where` expression may use (sessions', segments', and `frame`)."""
        seg = [n for n in fmt.SEGMENTS_SCHEMA.names if n != "session"]
        return [*fmt.SESSIONS_SCHEMA.names, *seg, "frame"]

    def select(self, where: str | None) -> dict[str, np.ndarray]:
        """session -> sorted frame indices whose session/segment columns satisfy `where` (DuckDB SQL).

        Raises:
            UsageError: unknown column (named, with the available columns) or invalid SQL.
        """
        if not self.session_ids:
            return {}
        import duckdb

        from sensorimotor.datasets import sql

        # The filter connection reads no file: the frame index (session, frame, segment) comes in as Arrow.
        parts = []
        for sid in self.session_ids:
            t = _read(self.part_file(fmt.FRAMES_DIR, sid), columns=["frame", "segment"],
                      schema=self.info.frames_schema)
            parts.append(t.append_column("session", pa.array([sid] * t.num_rows, pa.string())))
        frames = pa.concat_tables(parts)
        con = sql.connect({"sessions_t": self.sessions, "segments_t": self.segments, "frames_t": frames})
        try:
            seg_cols = ", ".join(f"g.{c}" for c in fmt.SEGMENTS_SCHEMA.names if c not in ("session", "segment"))
            ctx = (f"SELECT s.*, f.frame, f.segment, {seg_cols} FROM frames_t f "
                   "JOIN sessions_t s ON s.session = f.session "
                   "LEFT JOIN segments_t g ON g.session = f.session AND g.segment = f.segment")
            cond = where if where and where.strip() else "TRUE"
            query = f"WITH ctx AS ({ctx}) SELECT session, frame FROM ctx WHERE ({cond}) ORDER BY session, frame"
            sql.check_single_statement(con, query, where or "")
            sql.check_bounded(where or "")
            try:
                table = con.execute(query).fetchnumpy()
            except duckdb.BinderException as exc:
                m = re.search(r'column "?([^"\s]+)"? not found', str(exc))
                name = m.group(1) if m else "?"
                raise UsageError(f"unknown column {name!r} in where {where!r}: available columns are "
                                 f"{', '.join(self.where_columns())}") from None
            except duckdb.Error as exc:
                first = str(exc).strip().splitlines()[0]
                raise UsageError(f"invalid where {where!r}: {first}") from None
        finally:
            con.close()
        out: dict[str, np.ndarray] = {}
        sess = np.asarray(table["session"], dtype=object)
        frames = np.asarray(table["frame"], dtype=np.int64)
        for sid in np.unique(sess):
            out[str(sid)] = frames[sess == sid]
        return out

    def session_arrays(self, session: str, marker_ids: set[str], *, detected_only: bool = True) -> SessionArrays:
        """The per-frame arrays the feature sets are computed from."""
        row = self.session_row(session)
        robots = self.info.robots
        moving = row.get("robot") if row.get("robot") in robots else None
        wanted = {r for r in (fmt.NAO, moving) if r in robots}
        columns = ["frame"] + [fmt.robot_columns(robots, r)[q] for r in sorted(wanted)
                               for q in ("joint_position", "joint_velocity", "joint_command")]
        f = self.frames(session, columns)
        f = f.sort_by("frame")
        frame = f.column("frame").to_numpy()
        xyz: dict[str, np.ndarray] = {}
        det: dict[str, np.ndarray] = {}
        if marker_ids:
            m = self.markers(session, sorted(marker_ids))
            mf = m.column("frame").to_numpy()
            mid = m.column("marker").to_numpy(zero_copy_only=False)
            mxyz = fsl_to_numpy(m.column("xyz"), 3)
            mdet = m.column("detected").to_numpy(zero_copy_only=False)
            for name in marker_ids:
                sel = mid == name
                if not sel.any():
                    continue
                pos = np.searchsorted(frame, mf[sel])
                a = np.full((len(frame), 3), np.nan)
                d = np.zeros(len(frame), bool)
                good = (pos < len(frame)) & (frame[np.minimum(pos, len(frame) - 1)] == mf[sel])
                a[pos[good]] = mxyz[sel][good]
                d[pos[good]] = mdet[sel][good]
                xyz[name], det[name] = a, d

        def joints(robot: str | None, quantity: str) -> np.ndarray:
            if robot is None:
                return np.full((len(frame), 0), np.nan)
            return fsl_to_numpy(f.column(fmt.robot_columns(robots, robot)[quantity]), len(robots[robot]["joints"]))

        nao = fmt.NAO if fmt.NAO in robots else None
        return SessionArrays(session, frame, joints(nao, "joint_position"), joints(nao, "joint_velocity"),
                             joints(nao, "joint_command"), float(row["fps"] or 25.0),
                             row["arm"], row["effector"], xyz, det, detected_only,
                             nao_joints=tuple(robots[nao]["joints"]) if nao else (),
                             robot=moving, robot_joints=tuple(robots[moving]["joints"]) if moving else (),
                             robot_q=joints(moving, "joint_position"))

    def transitions(self, state: str, motor: str, history: int = 1, *, where: str | None = None,
                    object: str | None = None, detected_only: bool = True) -> Transitions:
        """Transitions [S(t-k..t-1), M(t-1), S(t)] over the sessions/segments selected by `where`.

        Args:
            state: state feature set name (see `FEATURE_SETS`).
            motor: motor feature set name.
            history: k >= 0 past states (0 = no past state).
            where: DuckDB SQL boolean over the sessions' and segments' columns, e.g.
                ``"arm = 'left' AND behaviour = 'rw'"``; every frame of a transition must satisfy it.
            object: marker id of the object for the hand_object sets.
            detected_only: leave out frames whose state/motor markers were not detected (else their
                values are NaN).

        Raises:
            FeatureError: unknown set, or a selected session cannot provide it.
            UsageError: bad `where` or history.
        """
        return build_transitions(self, state, motor, history, where=where, object=object,
                                 detected_only=detected_only)


def open_dataset(path: str | Path) -> Dataset:
    """Open the dataset at `path`, rolling back an interrupted change if no writer holds the lock.

    Raises:
        DatasetError: not a dataset. FormatVersionError: another format version (both versions named).
    """
    root = Path(path)
    if not root.is_dir():
        raise DatasetError(fmt.not_a_dataset_folder(root))
    info = fmt.read_info(root)
    if (root / fmt.TXN_DIR).exists():
        with store.locked(root, blocking=False):
            pass  # taking the lock rolls an abandoned transaction back; a live writer keeps it
        info = fmt.read_info(root)
    return Dataset(root, info)
