"""The dataset's `attention` table: an attention session's `/attention/saliency` kept row for row, described in
dataset.json (features and the ego-sphere's node directions), carried by remove/merge, replayed from the dataset;
other sessions and older datasets have none and still open."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pyarrow.dataset as pads
import pytest

from sensorimotor.datasets import ConvertConfig, convert, merge_datasets, open_dataset, remove_sessions
from sensorimotor.datasets import format as fmt
from sensorimotor.datasets.attention import AttentionWriter
from sensorimotor.datasets.ingest import ingest_file
from sensorimotor.errors import DatasetError, InputFileError
from sensorimotor.paths import file_sha256
from sensorimotor.recorder.behaviours.attention import AttendConfig
from sensorimotor.recorder.loop.frame_loop import record
from sensorimotor.recorder.loop.session import BabbleConfig
from sensorimotor.recorder.perception.egosphere import AttentionConfig, icosphere

os.environ.setdefault("MUJOCO_GL", "egl")
DATA = Path(__file__).resolve().parents[1] / "data" / "datasets"


def _logged(path):
    """(log time, parsed JSON) of every `/attention/saliency` message, read with the `mcap` package's reader."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(m.log_time, json.loads(m.data)) for _, _, m in
                make_reader(f).iter_messages(topics=["/attention/saliency"])]


@pytest.fixture(scope="module")
def two(tmp_path_factory):
    """An 8 s attention session (depth 3: 642 nodes; ~10 s to record) and a 1 s babbling one, converted."""
    folder = tmp_path_factory.mktemp("att")
    att, babble = folder / "att.mcap", folder / "babble.mcap"
    record(AttendConfig(duration=8.0, seed=1, attention=AttentionConfig(depth=3)), att)
    record(BabbleConfig(arm="left", strategy="rw", duration=1.0, seed=3), babble)
    root = folder / "ds"
    assert len(convert(ConvertConfig((att, babble), root)).added) == 2
    return root, att


def _sid(ds):
    return next(s for s in ds.session_ids if s.startswith("attend-"))


def _as_messages(table):
    return [(r["t"], {"frame": r["frame"], "depth": r["depth"], "attended": r["attended"], "blobs": r["blobs"],
                      "nodes": r["nodes"], "saliency": r["saliency"]}) for r in table.to_pylist()]


def test_the_rows_are_the_logged_messages(two):
    root, att = two
    ds = open_dataset(root)
    table = ds.attention(_sid(ds))
    logged = _logged(att)
    assert len(logged) == 40 and sum(1 for _, m in logged if m["nodes"]) >= 5  # 5 Hz for 8 s; salient nodes seen
    assert _as_messages(table) == logged  # every value exactly as logged, the time of each message too
    frames = ds.frames(_sid(ds), columns=["frame", "t"]).to_pydict()
    t_of = dict(zip(frames["frame"], frames["t"]))
    assert [t_of[f] for f in table.column("frame").to_pylist()] == table.column("t").to_pylist()


def test_the_protobuf_decoder_path_gives_the_same_table(two, tmp_path):
    """`fast=False` (each message decoded on its own: the converter's oracle path) keeps the same rows."""
    from sensorimotor.datasets.attention import read_attention

    _, att = two
    staged = ingest_file(att, file_sha256(att), tmp_path / "stage", fast=False)
    part = fmt.partition_dir(staged.staging, fmt.ATTENTION_DIR, staged.session) / fmt.PART_FILE
    assert _as_messages(read_attention(part)) == _logged(att)


def test_dataset_json_describes_the_table_and_the_sphere(two):
    root, _ = two
    info = json.loads((root / fmt.INFO_FILE).read_text())
    feats = {k: v for k, v in info["features"].items() if v["table"] == "attention"}
    assert set(feats) == {"attention.depth", "attention.attended", "attention.blobs", "attention.nodes",
                          "attention.saliency"}
    assert feats["attention.nodes"]["shape"] == [-1] and feats["attention.saliency"]["dtype"] == "float64"
    assert info["counts"]["attention"] == 40
    assert set(info["egospheres"]) == {"3"}
    sphere = info["egospheres"]["3"]
    assert sphere["nodes"] == 642
    np.testing.assert_allclose(sphere["directions"], icosphere(3)[0], atol=1e-7)  # the recorder's tessellation
    ds = open_dataset(root)
    np.testing.assert_allclose(ds.egosphere(3), icosphere(3)[0], atol=1e-7)
    assert ds.egosphere(4) is None
    glob = pads.dataset(root / fmt.ATTENTION_DIR, format="parquet", partitioning="hive").to_table()
    assert glob.num_rows == 40 and set(glob.column("session").to_pylist()) == {_sid(ds)}
    from sensorimotor.datasets.validate import validate_dataset

    assert validate_dataset(root) == []


def test_other_sessions_and_older_datasets_have_none(two, tmp_path):
    root, _ = two
    ds = open_dataset(root)
    babble = next(s for s in ds.session_ids if s.startswith("babble-"))
    assert ds.attention(babble).num_rows == 0
    assert not fmt.partition_dir(root, fmt.ATTENTION_DIR, babble).exists()
    only_babble = tmp_path / "b"
    shutil.copytree(root, only_babble)
    remove_sessions(only_babble, [_sid(ds)])
    info = json.loads((only_babble / fmt.INFO_FILE).read_text())
    assert "egospheres" not in info and not any(k.startswith("attention.") for k in info["features"])
    assert not (only_babble / fmt.ATTENTION_DIR / f"session={_sid(ds)}").exists()
    for rel in ("format1/babble", "format2/mixed"):  # written before the table existed: they open, read empty
        old = open_dataset(DATA / rel)
        assert old.info.egospheres == {}
        assert all(old.attention(s).num_rows == 0 for s in old.session_ids)


def test_merge_carries_the_attention_partition(two, tmp_path):
    root, _ = two
    merged = tmp_path / "merged"
    merge_datasets(root, root, merged)
    a, m = open_dataset(root), open_dataset(merged)
    assert m.attention(_sid(m)) == a.attention(_sid(a))
    assert m.info.egospheres == a.info.egospheres


def test_replay_of_the_dataset_draws_the_sphere(two, tmp_path):
    """`replay DATASET`: per iteration the listed nodes at dataset.json's directions on the drawn sphere, the same
    points as the replay of the MCAP file."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    from sensorimotor.replay.recording import ReplayConfig, replay

    root, att = two
    points = {}
    for name, src in (("dataset", root), ("mcap", att)):
        out = tmp_path / f"{name}.rrd"
        ds = open_dataset(root)
        replay(ReplayConfig(src, sessions=(_sid(ds),) if name == "dataset" else (), out=out))
        batches = [c.to_record_batch() for c in RrdReader(str(out)).stream()
                   if c.entity_path == "/world/torso/egosphere/saliency" and not c.is_static]
        tbl = pa.Table.from_batches(batches)
        col = next(n for n in tbl.column_names if n.endswith("Points3D:positions"))
        points[name] = dict(zip(tbl["frame"].to_pylist(), tbl[col].to_pylist()))
    nodes = np.asarray(json.loads((root / fmt.INFO_FILE).read_text())["egospheres"]["3"]["directions"]) * 0.35
    logged = _logged(att)
    for _, m in logged:
        got = np.array(points["dataset"].get(m["frame"]) or np.zeros((0, 3)), float).reshape(-1, 3)
        np.testing.assert_allclose(got, nodes[m["nodes"]], atol=1e-6)
        mc = np.array(points["mcap"].get(m["frame"]) or np.zeros((0, 3)), float).reshape(-1, 3)
        np.testing.assert_allclose(got, mc, atol=1e-6)
    assert sum(len(m["nodes"]) for _, m in logged) > 0


@pytest.mark.parametrize("message, needle", [
    (b'{"frame": 0, "depth": 2, "attended": -1, "blobs": 0, "nodes": [162], "saliency": [0.5]}', "outside 0..161"),
    (b'{"frame": 0, "depth": 2, "attended": -1, "blobs": 0, "nodes": [1], "saliency": [1.5]}', "outside [0, 1]"),
    (b'{"frame": 0, "depth": 9, "attended": -1, "blobs": 0, "nodes": [], "saliency": []}', "depth 9"),
    (b'{"frame": 0, "depth": 2, "attended": -1, "nodes": [], "saliency": []}', "malformed"),
    (b'[1, 2', "malformed"),
    (b'{"frame": 0, "depth": 0, "attended": -1, "blobs": 0, "nodes": [' + b"1, " * 400 + b'1], "saliency": []}',
     "more than a depth-0 sphere needs"),
])
def test_a_bad_message_is_one_line(tmp_path, message, needle):
    w = AttentionWriter(tmp_path, "x.mcap")
    with pytest.raises(InputFileError) as exc:
        w.message(0, message)
    assert needle in str(exc.value) and "\n" not in str(exc.value) and str(exc.value).startswith("x.mcap: ")


def test_a_bad_egosphere_in_dataset_json_is_one_line(two, tmp_path):
    root, _ = two
    copy = tmp_path / "c"
    shutil.copytree(root, copy)
    info = json.loads((copy / fmt.INFO_FILE).read_text())
    info["egospheres"]["3"]["directions"] = info["egospheres"]["3"]["directions"][:-1]
    (copy / fmt.INFO_FILE).write_text(json.dumps(info))
    with pytest.raises(DatasetError, match="egosphere 3 must hold 642 unit directions"):
        open_dataset(copy)


def test_validate_finds_a_broken_attention_partition(two, tmp_path):
    """`validate`: nodes outside the sphere, a depth dataset.json does not describe, an unlisted partition."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from sensorimotor.datasets.validate import validate_dataset

    root, _ = two
    copy = tmp_path / "c"
    shutil.copytree(root, copy)
    sid = _sid(open_dataset(copy))
    part = fmt.partition_dir(copy, fmt.ATTENTION_DIR, sid) / fmt.PART_FILE
    t = pq.read_table(part)
    bad = t.set_column(t.schema.get_field_index("nodes"), "nodes",
                       pa.array([[642]] * t.num_rows, pa.list_(pa.int32())))
    pq.write_table(bad.cast(fmt.ATTENTION_SCHEMA), part)
    assert any("nodes outside 0..641 of the depth-3 sphere" in p for p in validate_dataset(copy))
    deeper = t.set_column(t.schema.get_field_index("depth"), "depth", pa.array([4] * t.num_rows, pa.int32()))
    pq.write_table(deeper.cast(fmt.ATTENTION_SCHEMA), part)
    assert any("depth 4 is not described" in p for p in validate_dataset(copy))
    stray = copy / fmt.ATTENTION_DIR / "session=babble-000000000000"
    stray.mkdir()
    assert any("session=babble-000000000000: partition not listed" in p for p in validate_dataset(copy))
