"""Camera images: JPEG of the calibrated size on /camera/image at the asked rate; the calibration checked against
MuJoCo's own ray casting (an independent computation); bad --camera-rate values are one line."""

from __future__ import annotations

import json
import math
import os

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.errors import UsageError
from sensorimotor.recorder.perception.camera import (CameraImager, ImageConfig, check_camera_rate, decode_jpeg,
                                          image_frames)
from sensorimotor.recorder.loop.frame_loop import build_world, record
from sensorimotor.recorder.behaviours.registry import BEHAVIOURS
from sensorimotor.recorder.loop.session import BabbleConfig
from sensorimotor.recorder.perception.vision import Camera

os.environ.setdefault("MUJOCO_GL", "egl")


def _messages(path, topic):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(m.log_time, p) for _, _, m, p in reader.iter_decoded_messages(topics=[topic])]


def test_image_frames_follow_the_rate():
    assert image_frames(5, 25, 26).tolist() == [0, 5, 10, 15, 20, 25]
    assert image_frames(25, 25, 4).tolist() == [0, 1, 2, 3]
    # 10 Hz at 25 fps: periods of 2.5 frames, the frame at or after each period start
    assert image_frames(10, 25, 10).tolist() == [0, 3, 5, 8]
    assert image_frames(0.5, 25, 100).tolist() == [0, 50]


@pytest.mark.parametrize("rate", [0, -1, 1000, 26, math.nan])
def test_bad_rates_are_refused(rate):
    with pytest.raises(UsageError, match=r"invalid --camera-rate .*: use a rate above 0 and at most 25 Hz"):
        check_camera_rate(rate, 25)


def test_a_session_with_images(tmp_path):
    path = tmp_path / "cam.mcap"
    cfg = BabbleConfig(arm="left", strategy="rw", duration=1.0, seed=3)
    summary = record(cfg, path, images=ImageConfig(5))
    assert summary.frames == 25
    images = _messages(path, "/camera/image")
    cals = _messages(path, "/camera/calibration")
    assert [t for t, _ in images] == [int(i * 0.2e9) for i in range(5)]
    assert [t for t, _ in cals] == [t for t, _ in images]
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    vision = json.loads(meta["session"]["vision"])
    assert vision["images"] == {"rate": 5.0, "quality": 90, "format": "jpeg", "camera": "bottom_camera"}
    for (_, img), (_, cal) in zip(images, cals):
        assert img.format == "jpeg" and img.frame_id == cal.frame_id == "bottom_camera"
        rgb = decode_jpeg(img.data)
        assert rgb.shape == (cal.height, cal.width, 3) == (vision["height"], vision["width"], 3)
        assert list(cal.K) == pytest.approx([vision["fx"], 0, vision["cx"], 0, vision["fy"], vision["cy"], 0, 0, 1])
        assert rgb.std() > 5  # a scene, not a blank frame
    # the babbling hand, tracked by the head, stays in view: the images change from one to the next
    first, last = decode_jpeg(images[0][1].data).astype(float), decode_jpeg(images[-1][1].data).astype(float)
    assert np.abs(first - last).mean() > 1


def test_the_calibration_is_what_the_renderer_draws():
    """Depth rendered by OpenGL at a grid of pixels vs MuJoCo's `mj_ray` cast through the same pixels with
    the calibration's pinhole model (camera frame: x right, y up, looking along -z)."""
    cfg = BabbleConfig(arm="left", strategy="rw", duration=1.0, seed=3).validate()
    behaviour = BEHAVIOURS[cfg.kind](cfg)
    world = build_world(behaviour)
    setup = behaviour.reset(world, np.random.default_rng(0))
    world.set_pose(np.asarray(setup.q0, float))
    camera = Camera(world, cfg.vision)
    k = camera.intrinsics
    imager = CameraImager(world, k.width, k.height, cfg.vision.fov_v_deg)
    imager._renderer.enable_depth_rendering()
    depth = imager.render()
    imager.close()
    assert depth.shape == (k.height, k.width)
    pos, rot = camera.pose()
    geomid = np.zeros(1, np.int32)
    errors = []
    for v in range(4, k.height, 12):
        for u in range(4, k.width, 16):
            # pixel centre (u + 0.5, v + 0.5) -> ray in camera coordinates, then world
            ray_c = np.array([(u + 0.5 - k.cx) / k.fx, -(v + 0.5 - k.cy) / k.fy, -1.0])
            ray_w = rot @ ray_c
            dist = mujoco.mj_ray(world.model, world.data, pos, ray_w / np.linalg.norm(ray_w), None, 1, -1, geomid)
            if dist < 0 or depth[v, u] > 5:
                continue
            z = dist / np.linalg.norm(ray_c)  # distance along the ray -> depth along the optical axis
            errors.append(abs(z - depth[v, u]))
    errors = np.array(errors)
    assert len(errors) > 100
    # silhouettes may differ by a pixel; inside surfaces the two agree to well under a millimetre
    assert np.median(errors) < 1e-3
    assert np.mean(errors < 5e-3) > 0.95


@pytest.mark.parametrize("rate", ["0", "-1", "1000"])
def test_cli_bad_camera_rate_is_one_line(tmp_path, one_line, rate):
    res = CliRunner().invoke(app, ["record", "babble", "--duration", "1s", "--camera-rate", rate,
                                   "-o", str(tmp_path / "a.mcap")])
    one_line(res, 2, f"invalid --camera-rate {float(rate):g}", "at most 25 Hz")
    assert not (tmp_path / "a.mcap").exists()


def test_rerun_mcap_loader_gives_image_rows(tmp_path):
    """The raw file through Rerun's own MCAP loader (`rerun mcap convert`): the JPEGs as EncodedImage rows."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    path = tmp_path / "cam.mcap"
    record(BabbleConfig(arm="left", strategy="rw", duration=0.4, seed=1), path, images=ImageConfig(5))
    rerun = Path(sys.executable).parent / "rerun"
    if not rerun.exists():
        rerun = Path(shutil.which("rerun") or "rerun")
    out = tmp_path / "x.rrd"
    subprocess.run([str(rerun), "mcap", "convert", str(path), "-o", str(out)], check=True, capture_output=True,
                   env={"CI": "true", "PATH": ""})
    from rerun.chunk import RrdReader

    blobs, pinholes = [], 0
    for chunk in RrdReader(out).stream():
        batch = chunk.to_record_batch()
        if chunk.entity_path == "/camera/image" and "EncodedImage:blob" in batch.schema.names:
            blobs += [bytes(b[0]) for b in batch.column("EncodedImage:blob").to_pylist() if b]
        if chunk.entity_path == "/camera/calibration":
            pinholes += sum(1 for n in batch.schema.names if n.startswith("Pinhole:image_from_camera"))
    assert len(blobs) == 2  # frames 0 and 5 of 10
    assert all(decode_jpeg(b).shape == (240, 320, 3) for b in blobs)
    assert pinholes >= 1


def test_same_seed_same_images_and_gaze(tmp_path):
    """Determinism with images on: the JPEG payloads and the joint states (the gaze follows the image motion)."""
    paths = [tmp_path / f"{i}.mcap" for i in range(2)]
    for p in paths:
        record(BabbleConfig(arm="left", strategy="pr", duration=1.2, seed=5), p, images=ImageConfig(10))
    a, b = (_messages(p, "/camera/image") for p in paths)
    assert [m.data for _, m in a] == [m.data for _, m in b] and len(a) == 12
    ja, jb = (_messages(p, "/robot/joint_states") for p in paths)
    assert [m.SerializeToString() for _, m in ja] == [m.SerializeToString() for _, m in jb]
