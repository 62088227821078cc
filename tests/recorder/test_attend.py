"""`record attend` (thesis 3.4): motion saliency from the camera's flow on the ego-sphere, the head attending its
most salient node, the saliency topic and its replay; the pieces against independent computations."""

from __future__ import annotations

import json
import re
import math
import os

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.recorder.behaviours.attention import TOPIC_SALIENCY, AttendConfig, AttendParams, plan, positions
from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.loop.frame_loop import record
from sensorimotor.recorder.perception.egosphere import AttentionConfig, EgoSphere, icosphere
from sensorimotor.recorder.perception.saliency import pixel_rays

os.environ.setdefault("MUJOCO_GL", "egl")
runner = CliRunner()


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    path = tmp_path_factory.mktemp("attend") / "a.mcap"
    record(AttendConfig(duration=12.0, seed=1, attention=AttentionConfig(depth=3)), path)
    return path


def _messages(path, topic):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(m.log_time, m.data) for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def _joint_states(path, topic="/robot/joint_states"):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        return [{j.name: j.position for j in p.joints} for _, _, _, p in
                r.iter_decoded_messages(topics=[topic])]


def test_the_head_turns_to_the_attended_node(session):
    from mcap.reader import make_reader

    msgs = [json.loads(d) for _, d in _messages(session, TOPIC_SALIENCY)]
    assert [m["frame"] for m in msgs] == list(range(0, 300, 5))  # 5 Hz for 12 s at 25 fps
    with open(session, "rb") as f:
        meta = next(m for m in make_reader(f).iter_metadata() if m.name == S.METADATA_SESSION).metadata
    params = json.loads(meta["params"])
    assert params["attention"] == {"depth": 3, "habituation_weight": 0.7, "inhibition_weight": 0.15,
                                   "habituation_threshold": 0.9, "decay": 0.2, "forget_below": 0.05}
    assert params["motion"]["min_magnitude"] == 3.0 and params["saliency"]["rate"] == 5.0
    seen = [m for m in msgs if m["blobs"]]
    assert len(seen) >= 3  # the moving stimuli are seen
    for m in msgs:  # every listed node is reported saliency in (0, 1], the attended one is the largest
        if m["nodes"]:
            assert all(0 < s <= 1 for s in m["saliency"])
            assert m["attended"] == m["nodes"][int(np.argmax(m["saliency"]))]
    # The head is sent to look at the attended node: the camera's axis, by forward kinematics of the commanded
    # head joints at the next iteration, points within 0.5° of the node's direction from the neck (unless the
    # joint limits stop it); the servos are within 5° of it 0.2 s later (measured joints; a long saccade is not over yet)
    q = _joint_states(session, "/robot/joint_command")
    measured = _joint_states(session)
    nodes = icosphere(3)[0]
    m_ = mujoco.MjModel.from_xml_string(_mjcf(session))
    d = mujoco.MjData(m_)
    checked = 0
    for a, b in zip(msgs, msgs[1:]):
        if a["attended"] < 0 or b["attended"] != a["attended"]:
            continue
        yaw, pitch = q[b["frame"]]["HeadYaw"], q[b["frame"]]["HeadPitch"]
        limited = min(abs(pitch - m_.joint("HeadPitch").range[0]), abs(pitch - m_.joint("HeadPitch").range[1]),
                      abs(abs(yaw) - m_.joint("HeadYaw").range[1])) < 0.02
        if limited:
            continue
        for joints, bound in ((q, 0.5), (measured, 5.0)):
            for name, v in joints[b["frame"]].items():
                d.qpos[m_.jnt_qposadr[m_.joint(name).id]] = v
            mujoco.mj_kinematics(m_, d)
            mujoco.mj_camlight(m_, d)
            target = d.xpos[m_.body("HeadYawLink").id] + 2.0 * nodes[a["attended"]]
            axis = -d.cam_xmat[0].reshape(3, 3)[:, 2]
            ray = (target - d.cam_xpos[0]) / np.linalg.norm(target - d.cam_xpos[0])
            assert math.degrees(math.acos(np.clip(axis @ ray, -1, 1))) < bound
        checked += 1
    assert checked >= 2


def _mjcf(path):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return next(a for a in make_reader(f).iter_attachments() if a.name == S.ATTACHMENT_MJCF).data.decode()


def test_saliency_replays_as_coloured_points(session, tmp_path):
    """The .rrd read back: per iteration, the listed nodes at their places on the drawn sphere."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    from sensorimotor.replay.recording import ReplayConfig, replay

    out = tmp_path / "a.rrd"
    replay(ReplayConfig(session, out=out))
    msgs = [json.loads(d) for _, d in _messages(session, TOPIC_SALIENCY)]
    batches = [c.to_record_batch() for c in RrdReader(str(out)).stream()
               if c.entity_path == "/world/torso/egosphere/saliency" and not c.is_static]
    tbl = pa.Table.from_batches(batches)
    col = next(n for n in tbl.column_names if n.endswith("Points3D:positions"))
    by_frame = dict(zip(tbl["frame"].to_pylist(), tbl[col].to_pylist()))
    nodes = icosphere(3)[0] * 0.35
    assert sum(1 for m in msgs if m["nodes"]) >= 3
    for m in msgs:
        got = np.array(by_frame.get(m["frame"]) or np.zeros((0, 3)), float).reshape(-1, 3)
        np.testing.assert_allclose(got, nodes[m["nodes"]], atol=1e-6)


def test_pixel_rays_against_projection():
    """A ray through a pixel, projected back with the pinhole model, lands on that pixel (any camera turn)."""
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    uv = rng.uniform([0, 0], [320, 240], (50, 2))
    rays = pixel_rays(uv, 271.8, 271.8, 160, 120, q)
    pc = rays @ q  # camera frame: x right, y up, looking along -z
    back = np.column_stack([160 + 271.8 * pc[:, 0] / -pc[:, 2], 120 - 271.8 * pc[:, 1] / -pc[:, 2]])
    np.testing.assert_allclose(back, uv, atol=1e-9)


def test_stimuli_stay_in_their_sectors_and_rest_after_moving():
    p = AttendParams(objects=2)
    eps = plan(np.random.default_rng(0), p, 3, np.array([0, 0, 0.1265]), 30.0)
    for k, stim in enumerate(eps):
        lo = -100 + k * 200 / 3
        for e in stim:
            c = np.array(e.centre) - [0, 0, 0.1265]
            az = math.degrees(math.atan2(c[1], c[0]))
            assert lo <= az <= lo + 200 / 3 and p.distance[0] - 1e-9 <= np.linalg.norm(c) <= p.distance[1] + 1e-9
        e = stim[0]
        t = np.array([e.start + e.move + 0.01, e.end - 0.01])
        still = positions(stim, t)
        assert np.allclose(still[0], still[1])  # at rest after the movement


def test_a_constant_stimulus_loses_attention_when_the_rules_predict():
    """At 5 Hz, a constant motion (1.0) and a weaker one (0.6): by hand, h = 0.7 then 0.91 > 0.9, so the strong
    one is attended for 2 iterations (0.4 s), inhibited, and the weak one attended at the 3rd (t = 0.4 s)."""
    sphere = EgoSphere(AttentionConfig(depth=3))
    a, b = sphere.nodes[10], sphere.nodes[200]
    rate = 5.0
    att = [sphere.update(np.array([a, b]), np.array([1.0, 0.6])) for _ in range(4)]
    shift = next(i for i, x in enumerate(att) if x != 10) / rate
    assert att[:2] == [10, 10] and att[2] == 200 and shift == pytest.approx(0.4)


@pytest.mark.parametrize(("args", "needle"), [
    (["--objects", "9"], "invalid --objects 9: use 0 to 4"),
    (["--depth", "9"], "invalid ego-sphere depth 9: use 0 to 7"),
    (["--attention-rate", "0"], "invalid attention rate 0: use a rate above 0 and at most 25 Hz"),
    (["--duration", "ten"], "invalid duration 'ten'"),
    (["--camera-rate", "1000"], "invalid --camera-rate 1000"),
])
def test_bad_input_is_one_line(tmp_path, args, needle):
    out = tmp_path / "a.mcap"
    result = runner.invoke(app, ["record", "attend", "-o", str(out), *args])
    lines = [ln for ln in result.output.strip().splitlines() if ln.strip()]
    assert result.exit_code != 0 and len(lines) == 1 and needle in lines[0], result.output
    assert "Traceback" not in result.output and not out.exists()


@pytest.mark.parametrize(("message", "needle"), [
    (b'{"frame": 0, "attended": 5, "nodes": [1, 700], "saliency": [0.5, 0.5]}', "nodes outside 0..641"),
    (b'{"frame": 0, "attended": -1, "nodes": [1], "saliency": [1.5]}', "saliency outside [0, 1]"),
    (b'{"frame": 0, "nodes": [1], "saliency": [0.5]}', "is malformed"),
    (b'[[[[[[1]]]]]]', "is malformed"),
    (b"x" * 30_000, "not JSON of at most 20,800 bytes"),
])
def test_a_bad_saliency_message_is_one_error(message, needle):
    """The topic is data from a file: bounded before parsing, node indices and values checked (depth 3)."""
    from sensorimotor.errors import InputFileError
    from sensorimotor.replay.egosphere import load_saliency

    meta = {"kind": "attend", "params": json.dumps({"attention": {"depth": 3}})}
    with pytest.raises(InputFileError, match=re.escape(needle)):
        load_saliency("a.mcap", meta, [(0, message)])
    ok = load_saliency("a.mcap", meta, [(0, b'{"frame": 5, "attended": 1, "nodes": [1], "saliency": [0.5]}')])
    assert ok.frame.tolist() == [5] and ok.attended.tolist() == [1]
    with pytest.raises(InputFileError, match="depth 9 is beyond what replay draws"):
        load_saliency("a.mcap", {"kind": "attend", "params": '{"attention": {"depth": 9}}'}, [(0, message)])
