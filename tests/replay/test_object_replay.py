"""Replays of a demonstration, read back from the .rrd: the objects move while displaced and rest otherwise, the
demonstrator's hand is drawn, the segments are labelled on the timeline; from the MCAP file and from the dataset."""

from __future__ import annotations

import numpy as np
import pytest

from sensorimotor.replay.recording import ReplayConfig, replay


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    from sensorimotor.datasets import ConvertConfig, convert, open_dataset
    from sensorimotor.recorder.behaviours.demonstration import DemoConfig
    from sensorimotor.recorder.loop.frame_loop import record

    root = tmp_path_factory.mktemp("object-replay")
    path = root / "demo.mcap"
    record(DemoConfig(action="mixed", objects=2, episodes=6, seed=2), path)
    report = convert(ConvertConfig((path,), root / "ds"))
    assert not report.failed, report.failed
    ds = open_dataset(root / "ds")
    return path, root / "ds", ds.session_ids[0], ds.segments.to_pylist()


@pytest.mark.parametrize("source", ["mcap", "dataset"])
def test_replay_moves_the_objects_and_labels_the_segments(demo, rrd, tmp_path, source):
    path, ds_dir, sid, segments = demo
    out = tmp_path / f"{source}.rrd"
    replay(ReplayConfig(path if source == "mcap" else ds_dir, out=out))
    paths = rrd.entity_paths(out)
    assert {"/world/table/geom_boxes", "/world/object_1/geom_boxes", "/world/object_2/geom_boxes",
            "/world/demonstrator_hand/geom_spheres"} <= paths
    for name in ("object_1", "object_2"):
        frame, trans = rrd.column(out, f"/world/{name}", "Transform3D:translation")
        xyz = np.array([t[0] for t in trans])
        moved = np.linalg.norm(np.diff(xyz, axis=0), axis=1) > 1e-9
        carried = np.zeros(len(frame) - 1, bool)
        for seg in segments:
            if seg["action"] == "displace" and seg["target"] == name:
                carried[seg["start_frame"]:seg["end_frame"]] = True
        assert moved.any() and not moved[~carried].any()  # it moves while carried, and only then
    frame, hand = rrd.column(out, "/world/demonstrator_hand", "Transform3D:translation")
    assert np.ptp(np.array([t[0] for t in hand]), axis=0).max() > 0.1
    frame, texts = rrd.column(out, "/segments", "TextLog:text")
    labels = [t[0] for t in texts]
    for seg in segments:
        label = f"{seg['action']} on {seg['target']} (episode {seg['episode']})"
        assert f"start: {label}" in labels and f"end: {label}" in labels
        assert frame[labels.index(f"start: {label}")] == seg["start_frame"]
    assert rrd.verify(out).returncode == 0
