"""The session log: topics, one message per frame, embedded schemas, metadata, determinism, Rerun import."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as PbDecoders
from mcap_ros2.decoder import DecoderFactory as Ros2Decoders

from sensorimotor.recorder.log import schemas as S

FRAMES = 100  # 4 s at 25 fps


def messages(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f, validate_crcs=True).iter_messages():
            out.setdefault(channel.topic, []).append(message)
    return out


def test_one_message_per_frame_on_every_per_frame_topic(record):
    msgs = messages(record())
    for topic in S.PER_FRAME_TOPICS:
        assert len(msgs[topic]) == FRAMES, topic
        assert [m.log_time for m in msgs[topic]] == [i * 40_000_000 for i in range(FRAMES)]
    assert len(msgs[S.TOPIC_ROBOT_DESCRIPTION]) == 1 and msgs[S.TOPIC_ROBOT_DESCRIPTION][0].log_time == 0


def test_decodes_from_embedded_schemas_alone(record):
    path = record()
    decoded: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[PbDecoders(), Ros2Decoders()])
        schemas = {ch.topic: sch.name for sch, ch, _m in reader.iter_messages()}
        f.seek(0)
        for _s, ch, m, obj in make_reader(f, decoder_factories=[PbDecoders(), Ros2Decoders()]).iter_decoded_messages():
            decoded.setdefault(ch.topic, []).append((m.log_time, obj))
    assert schemas[S.TOPIC_TF] == "foxglove.FrameTransforms"
    assert schemas[S.TOPIC_JOINT_STATES] == "foxglove.JointStates"
    assert schemas[S.TOPIC_MARKERS] == "sensorimotor.MarkerObservations"
    assert schemas[S.TOPIC_MARKER_POSES] == "foxglove.PosesInFrame"
    assert schemas[S.TOPIC_ROBOT_DESCRIPTION] == "std_msgs/msg/String"
    urdf = decoded[S.TOPIC_ROBOT_DESCRIPTION][0][1].data
    t, tf = decoded[S.TOPIC_TF][10]
    children = [tr.child_frame_id for tr in tf.transforms]
    assert len(children) == 13 and "LHand" in children
    for tr in tf.transforms:
        assert tr.timestamp.seconds * 10**9 + tr.timestamp.nanos == t  # Rerun drops transforms without it
        assert f'<link name="{tr.child_frame_id}">' in urdf
    _, js = decoded[S.TOPIC_JOINT_STATES][10]
    assert [j.name for j in js.joints][:3] == ["HeadYaw", "HeadPitch", "LShoulderPitch"]
    _, mk = decoded[S.TOPIC_MARKERS][10]
    assert [m.id for m in mk.markers] == ["hand_left", "hand_right"] and mk.frame == 10
    _, poses = decoded[S.TOPIC_MARKER_POSES][10]
    assert len(poses.poses) == sum(m.detected for m in mk.markers)


def test_metadata_and_mjcf_attachment(record):
    path = record()
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = list(reader.iter_attachments())
        summary = reader.get_summary()
    session = meta[S.METADATA_SESSION]
    assert set(S.SESSION_KEYS) <= set(session)
    assert session["kind"] == "babble" and session["behaviour"] == "rw" and session["arm"] == "left"
    assert session["effector"] == "hand_left" and session["seed"] == "0" and session["fps"] == "25"
    params = json.loads(session["params"])
    assert params["babble"]["step_deg"] == 10.0 and params["babble"]["period_s"] == 0.1
    end = meta[S.METADATA_SESSION_END]
    assert end["interrupted"] == "false" and end["frames"] == str(FRAMES)
    (mjcf,) = attachments
    assert mjcf.name == "model.xml" and hashlib.sha256(mjcf.data).hexdigest() == session["mjcf_sha256"]
    # Chunks are flushed at least once per simulated second.
    assert summary.statistics.chunk_count >= 4


def test_same_seed_same_payloads_different_seed_differs(record, tmp_path):
    from sensorimotor.recorder.loop.session import BabbleConfig, record_session

    again = tmp_path / "again.mcap"
    record_session(BabbleConfig(arm="left", strategy="rw", duration=4.0, seed=0), again)
    other = tmp_path / "other.mcap"
    record_session(BabbleConfig(arm="left", strategy="rw", duration=4.0, seed=1), other)
    a, b, c = messages(record()), messages(again), messages(other)
    for topic in S.PER_FRAME_TOPICS:
        assert [m.data for m in a[topic]] == [m.data for m in b[topic]], topic
    assert [m.data for m in a[S.TOPIC_JOINT_COMMAND]] != [m.data for m in c[S.TOPIC_JOINT_COMMAND]]


def test_tool_session_uses_the_tool_tip_as_effector(record):
    path = record(tool=True)
    with open(path, "rb") as f:
        session = {m.name: m.metadata for m in make_reader(f).iter_metadata()}[S.METADATA_SESSION]
    assert session["effector"] == "tool_tip" and session["tool"] == "true"
    assert json.loads(session["markers"]) == ["hand_left", "hand_right", "tool_tip"]


def test_rerun_maps_tf_and_urdf_natively(record, tmp_path):
    rerun = Path(sys.executable).parent / "rerun"
    if not rerun.exists():
        rerun = Path(shutil.which("rerun") or "rerun")
    out = tmp_path / "x.rrd"
    subprocess.run([str(rerun), "mcap", "convert", str(record()), "-o", str(out)], check=True,
                   capture_output=True, env={"CI": "true", "PATH": ""})
    from rerun.chunk import RrdReader

    entities: dict[str, set] = {}
    child_frames = set()
    for chunk in RrdReader(out).stream():
        batch = chunk.to_record_batch()
        entities.setdefault(chunk.entity_path, set()).update(batch.schema.names)
        if chunk.entity_path == "/tf" and "Transform3D:child_frame" in batch.schema.names:
            for row in batch.column("Transform3D:child_frame").to_pylist():
                child_frames.update(row or [])
    assert "Transform3D:translation" in entities["/tf"]
    assert len(child_frames) == 13
    geometry = [e for e in entities if "/visual_geometries/" in e]
    assert any("LBiceps" in e for e in geometry) and any("Head" in e for e in geometry)
    assert any("Boxes3D:half_sizes" in entities[e] for e in geometry)
