"""Readers of the earlier dataset formats (1 and 2), which open read-only, and `upgrade` to the current one.

Format 1 (`sensorimotor-dataset/1`) holds the Nao's joints only; format 2 holds the Nao's and the PUMA's in
every frames file (nulls where a session has no PUMA). Neither has the sessions' `robots` column: it is derived
here (format 1: the Nao; format 2: each robot whose joints the session's `sim_joints` hold, as the session's own
model had them). Their robots and joint names are frozen in `format.legacy_robots`, never taken from the code's
robot list, so adding a robot to the recorder leaves them readable.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from sensorimotor.datasets import format as fmt
from sensorimotor.errors import DatasetError


def session_robots(table: pa.Table, info: fmt.DatasetInfo) -> pa.Table:
    """A format-1/2 sessions table with its `robots` column filled in."""
    rows = []
    for sim in table.column("sim_joints").to_pylist():
        if info.version == 1:
            rows.append([fmt.NAO])
            continue
        joints = set(sim or fmt.LEGACY_NAO_JOINTS)
        rows.append([r for r, e in info.robots.items() if set(e["joints"]) <= joints] or [fmt.NAO])
    i = table.schema.get_field_index("robots")
    return table.set_column(i, table.schema.field(i), pa.array(rows, pa.list_(pa.string())))


def upgrade_dataset(source: str | Path, out: str | Path, *, force: bool = False) -> fmt.DatasetInfo:
    """Rewrite the dataset `source` (any format this code opens) as a current-format dataset `out`.

    Every session keeps its rows; each frames file is rewritten with only its session's robots' columns (the
    current format's rule), the other tables and the models are copied. Built in a temp folder beside `out`
    and renamed into place, so `out` is either absent/unchanged or complete.

    Raises:
        DatasetError: `source` is not a dataset, or damaged. OutputExistsError / UsageError: as `merge`.
    """
    from sensorimotor.datasets import store
    from sensorimotor.datasets.dataset import open_dataset
    from sensorimotor.paths import check_replace, replace_folder, temp_dir_beside

    ds = open_dataset(source)
    out = check_replace(out, force=force, kind="dataset", is_kind=fmt.is_dataset_folder, inputs=[source],
                        folder=True)
    real = out.resolve()
    tmp = temp_dir_beside(real)  # created exclusively: nothing planted at a guessed name is written into
    try:
        sessions = ds.sessions
        used: fmt.Robots = {}
        for sid, names in zip(ds.session_ids, sessions.column("robots").to_pylist()):
            own = {r: ds.info.robots[r] for r in names or [] if r in ds.info.robots}
            used = fmt.union_robots(used, own, f"session {sid}")
            schema = fmt.frames_schema(fmt.union_robots({}, own, f"session {sid}"))
            frames = ds.frames(sid).select(schema.names).cast(schema)
            dst = fmt.partition_dir(tmp, fmt.FRAMES_DIR, sid) / fmt.PART_FILE
            dst.parent.mkdir(parents=True)
            pq.write_table(frames, dst, compression="zstd")
            markers = fmt.partition_dir(tmp, fmt.MARKERS_DIR, sid) / fmt.PART_FILE
            markers.parent.mkdir(parents=True)
            shutil.copyfile(ds.part_file(fmt.MARKERS_DIR, sid), markers)
            model = ds.model_file(sid)
            if model is not None and model.is_file() and not model.is_symlink() \
                    and not (tmp / fmt.MODELS_DIR / model.name).exists():
                (tmp / fmt.MODELS_DIR).mkdir(exist_ok=True)
                shutil.copyfile(model, tmp / fmt.MODELS_DIR / model.name)
        # Keep every robot the source names (its columns were part of its schema), even one no session has.
        robots = fmt.union_robots(used, ds.info.robots, str(source))
        info = store.write_tables(tmp, sessions, ds.segments, robots)
        replace_folder(tmp, real)  # atomic: the old folder or the new one, never neither
    except OSError as exc:
        raise DatasetError(f"cannot upgrade {str(source)!r} to {str(out)!r}: {exc}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return info
