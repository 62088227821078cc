"""Replay shows the camera images: from an MCAP file and from a dataset's camera table, the same JPEG bytes
under the camera entity at their frames (beside the detected markers' pixels)."""

from __future__ import annotations

import os

import numpy as np

from sensorimotor.datasets import ConvertConfig, convert
from sensorimotor.recorder.perception.camera import ImageConfig
from sensorimotor.recorder.loop.frame_loop import record
from sensorimotor.recorder.loop.session import BabbleConfig
from sensorimotor.replay.recording import ReplayConfig, replay

os.environ.setdefault("MUJOCO_GL", "egl")
CAMERA = "/world/torso/HeadYawLink/Head/bottom_camera"


def _images(path):
    from rerun.chunk import RrdReader

    frames, blobs = [], []
    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path != f"{CAMERA}/image":
            continue
        batch = chunk.to_record_batch()
        if "EncodedImage:blob" not in batch.schema.names:
            continue
        frames += batch.column("frame").to_pylist()
        blobs += [bytes(b[0]) for b in batch.column("EncodedImage:blob").to_pylist()]
    order = np.argsort(frames)
    return [frames[i] for i in order], [blobs[i] for i in order]


def test_images_in_replays_of_a_file_and_a_dataset(tmp_path):
    path = tmp_path / "cam.mcap"
    record(BabbleConfig(arm="left", strategy="rw", duration=1.0, seed=4), path, images=ImageConfig(5))
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        logged = [bytes(p.data) for _, _, _, p in make_reader(f, decoder_factories=[DecoderFactory()])
                  .iter_decoded_messages(topics=["/camera/image"])]
    replay(ReplayConfig(path, out=tmp_path / "file.rrd"))
    frames, blobs = _images(tmp_path / "file.rrd")
    assert frames == [0, 5, 10, 15, 20] and blobs == logged
    convert(ConvertConfig((path,), tmp_path / "ds"))
    replay(ReplayConfig(tmp_path / "ds", out=tmp_path / "ds.rrd"))
    frames, blobs = _images(tmp_path / "ds.rrd")
    assert frames == [0, 5, 10, 15, 20] and blobs == logged
