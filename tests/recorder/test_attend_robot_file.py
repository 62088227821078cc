"""`record attend --robot-file`: an arm without a head, watched by its scene camera: the ego-sphere centred at the
camera, the stimuli in its view, attention on the moving stimuli with nothing turning; the dataset and its replay
draw the sphere there; a campaign runs attend sessions."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.recorder.behaviours.attention import AttendConfig, Episode, positions, view_frame
from sensorimotor.recorder.perception.egosphere import AttentionConfig, icosphere
from sensorimotor.recorder.loop.frame_loop import record

os.environ.setdefault("MUJOCO_GL", "egl")
URDF = Path(__file__).resolve().parents[1] / "data" / "low_cost_robot" / "low_cost_robot.urdf"


def _read(path):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        meta = next(m for m in r.iter_metadata() if m.name == "session").metadata
    with open(path, "rb") as f:
        msgs = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/attention/saliency"])]
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        commands = [[j.position for j in p.joints] for *_, p in r.iter_decoded_messages(topics=["/robot/joint_command"])]
    return meta, msgs, np.array(commands)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """8 s around the low-cost arm (depth 3), ~8 s to record."""
    path = tmp_path_factory.mktemp("arm") / "arm.mcap"
    record(AttendConfig(duration=8.0, seed=1, attention=AttentionConfig(depth=3), robot_file=str(URDF)), path)
    return path


def test_the_sphere_is_at_the_scene_camera_and_attention_follows_the_stimuli(session):
    meta, msgs, commands = _read(session)
    params = json.loads(meta["params"])
    cam = params["scene_camera"]
    assert params["neck"] is None
    np.testing.assert_allclose(params["egosphere_centre"], cam["pos"], atol=1e-6)
    centre = np.array(cam["pos"])
    assert len(msgs) == 40 and sum(m["blobs"] > 0 for m in msgs) >= 10  # 5 Hz; nothing turns: flow every time
    assert np.ptp(commands, axis=0).max() == 0  # the arm holds its rest pose: no head, nothing is commanded
    # The stimuli were placed in the camera's view: their resting places project inside the image (the pinhole
    # of the vision metadata, the camera looking from `pos` at `target`).
    vision = json.loads(meta["vision"])
    fwd = np.subtract(cam["target"], cam["pos"])
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    eps = {k: [Episode(**{**e, "centre": tuple(e["centre"]), "axis": tuple(e["axis"])}) for e in v]
           for k, v in params["stimuli"].items()}
    for stim in eps.values():
        for e in stim:
            d = np.subtract(e.centre, centre)
            u = vision["cx"] + vision["fx"] * (d @ right) / (d @ fwd)
            v = vision["cy"] - vision["fy"] * (d @ up) / (d @ fwd)
            assert 0 < u < vision["width"] and 0 < v < vision["height"] and d @ fwd > 0
    # Each attended node points at a stimulus (its centre, some time in the last second: a memory may be a
    # little older than the image): within 30° (a 15 cm box at 0.5 m spans ~17°; depth-3 nodes are ~5° apart),
    # 12° in the median. Nodes drawn at random over the sphere would be ~90° off.
    nodes = icosphere(3)[0]
    angles = []
    for m in msgs:
        if m["attended"] < 0:
            continue
        ts = np.linspace(max(0.0, m["frame"] / 25 - 1.0), m["frame"] / 25, 11)
        best = 180.0
        for stim in eps.values():
            d = positions(stim, ts) - centre
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            best = min(best, float(np.degrees(np.arccos(np.clip(d @ nodes[m["attended"]], -1, 1))).min()))
        angles.append(best)
    assert len(angles) >= 20 and max(angles) < 30 and np.median(angles) < 12, np.round(angles, 1)
    assert len({m["attended"] for m in msgs if m["attended"] >= 0}) >= 5  # attention moves between them


def test_the_dataset_and_its_replay_put_the_sphere_at_the_camera(session, tmp_path):
    from rerun.chunk import RrdReader

    from sensorimotor.datasets import ConvertConfig, convert, open_dataset
    from sensorimotor.replay.recording import ReplayConfig, replay

    meta, msgs, _ = _read(session)
    root = tmp_path / "ds"
    convert(ConvertConfig((session,), root))
    ds = open_dataset(root)
    sid = ds.session_ids[0]
    assert ds.attention(sid).column("attended").to_pylist() == [m["attended"] for m in msgs]
    out = tmp_path / "arm.rrd"
    replay(ReplayConfig(root, out=out))
    static = {c.entity_path: c.to_record_batch() for c in RrdReader(str(out)).stream() if c.is_static}
    path = next(p for p in static if p.endswith("/egosphere"))
    got = np.array(static[path]["Transform3D:translation"].to_pylist()[0]).reshape(3)
    # the base link sits at the world's origin, so the sphere's offset is the camera's position
    np.testing.assert_allclose(got, json.loads(meta["params"])["scene_camera"]["pos"], atol=1e-6)


def test_view_frame_of_a_camera():
    """Columns forward, left, up of a MuJoCo camera (looking along its -z, image up +y)."""
    xmat = np.column_stack([[0, -1.0, 0], [0, 0, 1.0], [-1.0, 0, 0]])  # right = -y, up = +z, back = -x
    np.testing.assert_allclose(view_frame(xmat.reshape(-1)), np.eye(3), atol=1e-12)


def test_robot_options_without_a_robot_file_are_one_line(tmp_path, one_line):
    res = CliRunner().invoke(app, ["record", "attend", "--camera-pos", "1,0,1", "-o", str(tmp_path / "a.mcap")])
    one_line(res, 2, "--camera-pos is for a robot from a file", "--robot-file")  # a usage error: exit 2


def test_a_campaign_runs_attend_sessions(tmp_path):
    from sensorimotor.campaign import normalise
    from sensorimotor.campaign_run import build_config

    spec = normalise("attend", {"duration": "2s", "seed": 3, "objects": 1, "depth": 2,
                                "robot_file": str(URDF)}, "[[session]] #1", tmp_path)
    cfg = build_config(spec.kind, spec.options)
    assert isinstance(cfg, AttendConfig)
    assert (cfg.duration, cfg.seed, cfg.attend.objects, cfg.attention.depth, cfg.robot_file) == \
           (2.0, 3, 1, 2, str(URDF))
    from sensorimotor.errors import ConfigError

    with pytest.raises(ConfigError, match="attend sessions have no option 'strategy'"):
        normalise("attend", {"strategy": "rw"}, "[[session]] #1", tmp_path)
