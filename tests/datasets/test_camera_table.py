"""The dataset's camera table: the logged JPEG bytes, one row per image, only for sessions with images;
readable by a plain hive glob; removed and merged with their session."""

from __future__ import annotations

import os

import pyarrow.dataset as pads
import pytest

from sensorimotor.datasets import ConvertConfig, convert, merge_datasets, open_dataset, remove_sessions
from sensorimotor.datasets import format as fmt
from sensorimotor.recorder.camera import ImageConfig, decode_jpeg
from sensorimotor.recorder.frame_loop import record
from sensorimotor.recorder.session import BabbleConfig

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
