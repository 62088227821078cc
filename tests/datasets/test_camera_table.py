"""The dataset's camera table: the logged JPEG bytes, one row per image, only for sessions with images;
readable by a plain hive glob; removed and merged with their session."""

from __future__ import annotations

import os

import pyarrow.dataset as pads
import pytest

from sensorimotor.datasets import ConvertConfig, convert, merge_datasets, open_dataset, remove_sessions
from sensorimotor.datasets import format as fmt
from sensorimotor.recorder.perception.camera import ImageConfig, decode_jpeg
from sensorimotor.recorder.loop.frame_loop import record
from sensorimotor.recorder.loop.session import BabbleConfig

os.environ.setdefault("MUJOCO_GL", "egl")


def _mcap_images(path):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(m.log_time, bytes(p.data)) for _, _, m, p in reader.iter_decoded_messages(topics=["/camera/image"])]


@pytest.fixture(scope="module")
def two(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cam")
    with_images, without = folder / "img.mcap", folder / "plain.mcap"
    record(BabbleConfig(arm="left", strategy="rw", duration=1.0, seed=2), with_images, images=ImageConfig(5))
    record(BabbleConfig(arm="left", strategy="rw", duration=1.0, seed=3), without)
    root = folder / "ds"
    report = convert(ConvertConfig((with_images, without), root))
    assert len(report.added) == 2
    return root, with_images, without


def test_camera_rows_are_the_logged_images(two):
    root, with_images, _ = two
    ds = open_dataset(root)
    sid = next(s for s in ds.session_ids if ds.camera(s).num_rows)
    table = ds.camera(sid)
    logged = _mcap_images(with_images)
    assert table.column("t").to_pylist() == [t for t, _ in logged]
    assert table.column("frame").to_pylist() == [0, 5, 10, 15, 20]
    assert table.column("data").to_pylist() == [b for _, b in logged]
    assert set(table.column("format").to_pylist()) == {"jpeg"}
    assert set(zip(table.column("width").to_pylist(), table.column("height").to_pylist())) == {(320, 240)}
    assert decode_jpeg(table.column("data")[0].as_py()).shape == (240, 320, 3)
    # frames and images line up: the frame's time is the image's
    frames = ds.frames(sid, columns=["frame", "t"]).to_pydict()
    t_of = dict(zip(frames["frame"], frames["t"]))
    assert [t_of[f] for f in table.column("frame").to_pylist()] == table.column("t").to_pylist()


def test_sessions_without_images_have_no_partition_and_read_empty(two):
    root, _, _ = two
    ds = open_dataset(root)
    empty = [s for s in ds.session_ids if ds.camera(s).num_rows == 0]
    assert len(empty) == 1
    assert not fmt.partition_dir(root, fmt.CAMERA_DIR, empty[0]).exists()
    glob = pads.dataset(root / fmt.CAMERA_DIR, format="parquet", partitioning="hive").to_table()
    assert glob.num_rows == 5 and set(glob.column("session").to_pylist()) == set(ds.session_ids) - set(empty)


def test_remove_and_merge_carry_the_camera_partition(two, tmp_path):
    import shutil

    root, _, _ = two
    copy = tmp_path / "copy"
    shutil.copytree(root, copy)
    ds = open_dataset(copy)
    sid = next(s for s in ds.session_ids if ds.camera(s).num_rows)
    merged = tmp_path / "merged"
    merge_datasets(copy, copy, merged)
    assert open_dataset(merged).camera(sid).num_rows == 5
    remove_sessions(copy, [sid])
    assert not fmt.partition_dir(copy, fmt.CAMERA_DIR, sid).exists()


def test_lerobot_export_has_the_image_feature(two, tmp_path):
    import json

    import numpy as np
    import pyarrow.parquet as pq

    from sensorimotor.datasets import export_lerobot

    root, with_images, _ = two
    out = tmp_path / "lr"
    info = export_lerobot(root, out, fps=25)
    feat = info["features"]["observation.images.camera"]
    assert feat == {"dtype": "image", "shape": [240, 320, 3], "names": ["height", "width", "channels"]}
    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    assert set(data.column_names) == set(info["features"])
    ds = open_dataset(root)
    order = [r["session"] for r in ds.sessions.to_pylist()]
    col = data.column("observation.images.camera").to_pylist()
    ep = data.column("episode_index").to_numpy()
    fi = data.column("frame_index").to_numpy()
    logged = [b for _, b in _mcap_images(with_images)]
    for e, sid in enumerate(order):
        rows = np.flatnonzero(ep == e)
        if ds.camera(sid).num_rows:
            # frame f holds the image of frame 5 * (f // 5): the latest at or before it
            assert [col[i]["bytes"] for i in rows] == [logged[f // 5] for f in fi[rows]]
        else:
            assert all(col[i] is None for i in rows)
    stats = json.loads((out / "meta/stats.json").read_text())["observation.images.camera"]
    assert np.array(stats["mean"]).shape == (3, 1, 1)
    pixels = np.concatenate([decode_jpeg(b)[::4, ::4].reshape(-1, 3) for b in logged]) / 255
    assert np.allclose(np.array(stats["mean"]).ravel(), pixels.mean(0), atol=1e-6)
    assert 0 <= np.min(stats["min"]) and np.max(stats["max"]) <= 1
    # Hugging Face `datasets` (what LeRobot reads with) decodes the column as images with LeRobot's features
    import datasets as hf

    features = hf.Features({k: hf.Image() if k == "observation.images.camera" else None
                            for k in data.column_names if k == "observation.images.camera"})
    loaded = hf.Dataset.from_parquet(str(out / "data/chunk-000/file-000.parquet"), cache_dir=str(tmp_path / "hf"))
    loaded = loaded.cast_column("observation.images.camera", features["observation.images.camera"])
    first = next(r for r in loaded if r["observation.images.camera"] is not None)["observation.images.camera"]
    assert first.size == (320, 240)
