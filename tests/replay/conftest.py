"""Fixtures: two short recordings, their dataset, two model pairs (built once per test session)."""

from __future__ import annotations

import subprocess
import types
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest


@pytest.fixture(scope="session")
def replay_data(tmp_path_factory, record):
    """(mcap_a, mcap_b, dataset dir, [model dir 1, model dir 2]) with kNN pairs trained on the dataset."""
    from sensorimotor.datasets import ConvertConfig, convert, open_dataset
    from sensorimotor.training import ModelPair, save_pair

    a = record(arm="left", strategy="rw", duration=4.0, seed=0)
    b = record(arm="left", strategy="irw", duration=4.0, seed=1)
    root = tmp_path_factory.mktemp("replay")
    ds_dir = root / "ds"
    report = convert(ConvertConfig(inputs=(a, b), out=ds_dir))
    assert not report.failed, report.failed
    ds = open_dataset(ds_dir)
    models = []
    for name, motor, k in (("targets", "arm_targets", 1), ("displacement", "joint_displacement", 2)):
        tr = ds.transitions(state="hand_xyz", motor=motor, history=k)
        pair = ModelPair.fit(tr, backend="knn", params={"n_neighbors": 5}, name=name)
        models.append(save_pair(pair, root / name))
    return Path(a), Path(b), ds_dir, models

# -- reading a replay .rrd back (rerun.chunk.RrdReader) ------------------------------------------


def recordings(path: Path) -> list[str]:
    from rerun.chunk import RrdReader

    return [r.recording_id for r in RrdReader(str(path)).recordings() if r.kind == "recording"]


def chunks(path: Path, recording: str | None = None) -> list:
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    store = None
    if recording is not None:
        store = next(r for r in reader.recordings() if r.recording_id == recording)
    return list(reader.stream(store=store) if store is not None else reader.stream())


def entity_paths(path: Path, recording: str | None = None) -> set[str]:
    return {c.entity_path for c in chunks(path, recording)}


def column(path: Path, entity: str, component: str, recording: str | None = None
           ) -> tuple[np.ndarray, list]:
    """(frame (n,), values per row) of a temporal component (e.g. ``Scalars:scalars``), sorted by frame."""
    batches = [c.to_record_batch() for c in chunks(path, recording)
               if c.entity_path == entity and not c.is_static]
    tbl = pa.Table.from_batches(batches) if batches else None
    assert tbl is not None, f"no temporal data at {entity}"
    cols = [n for n in tbl.column_names if n.endswith(component)]
    assert cols, f"{entity} has no {component}: {tbl.column_names}"
    frame = np.asarray(tbl["frame"])
    order = np.argsort(frame, kind="stable")
    values = tbl[cols[0]].to_pylist()
    return frame[order], [values[i] for i in order]


def scalars(path: Path, entity: str, recording: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    frame, values = column(path, entity, "Scalars:scalars", recording)
    assert all(len(v) == 1 for v in values)
    return frame, np.array([v[0] for v in values], dtype=np.float64)


def verify(path: Path) -> subprocess.CompletedProcess:
    from sensorimotor.replay.recording import rerun_executable

    return subprocess.run([rerun_executable(), "rrd", "verify", str(path)], capture_output=True, text=True,
                          env={"CI": "true", "PATH": "/usr/bin:/bin"})


@pytest.fixture(scope="session")
def rrd():
    """Helpers to read an .rrd back: recordings, entity_paths, column, scalars, verify."""
    return types.SimpleNamespace(recordings=recordings, entity_paths=entity_paths, column=column, scalars=scalars,
                                 verify=verify)
