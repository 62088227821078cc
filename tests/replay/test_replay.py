"""Replays read back from the .rrd: entities, per-frame series, overlay values, several sessions, verify."""

from __future__ import annotations

import numpy as np
import pytest

from sensorimotor.replay.recording import ReplayConfig, replay
from sensorimotor.replay.sources import load_dataset_session, load_mcap

BODY = "/world/torso/LShoulder/LBiceps/LElbow/LForeArm/LHand"


@pytest.fixture(autouse=True)
def _strict():
    import rerun as rr

    rr.set_strict_mode(True)  # bad input raises instead of being dropped with a warning
    yield
    rr.set_strict_mode(False)


def test_mcap_scene_entities_and_series(replay_data, rrd, tmp_path):
    a, _, _, _ = replay_data
    out = tmp_path / "a.rrd"
    res = replay(ReplayConfig(a, out=out))
    data = load_mcap(a)
    assert res.out == out and res.sessions == [data.session] and rrd.recordings(out) == [data.session]
    paths = rrd.entity_paths(out)
    for p in ("/world", "/world/torso", BODY, f"{BODY}/geom_boxes", "/world/torso/LShoulder/LBiceps/geom_capsules",
              "/world/torso/HeadYawLink/Head/geom_spheres", "/world/torso/HeadYawLink/Head/bottom_camera",
              "/world/torso/HeadYawLink/Head/bottom_camera/markers", "/world/markers", "/world/effector/trail",
              "/joints/LShoulderPitch/measured", "/joints/LShoulderPitch/command", "/vision/detected/hand_left",
              "/log"):
        assert p in paths, p
    # one value per frame on the per-frame series, equal to the log
    frame, q = rrd.scalars(out, "/joints/LShoulderPitch/measured")
    np.testing.assert_array_equal(frame, data.frame)
    np.testing.assert_allclose(q, data.q[:, data.joints.index("LShoulderPitch")])
    frame, det = rrd.scalars(out, "/vision/detected/hand_left")
    np.testing.assert_array_equal(frame, data.frame)
    np.testing.assert_array_equal(det, data.detected[:, 0].astype(float))
    frame, tr = rrd.column(out, BODY, "Transform3D:translation")
    np.testing.assert_array_equal(frame, data.frame)
    assert rrd.verify(out).returncode == 0


def test_dataset_fk_matches_tf(replay_data):
    """Forward kinematics of the stored joints gives the poses the recorder logged on /tf."""
    from sensorimotor.datasets import open_dataset

    a, _, ds_dir, _ = replay_data
    logged = load_mcap(a)
    rebuilt = load_dataset_session(open_dataset(ds_dir), logged.session)
    assert rebuilt.bodies == logged.bodies
    np.testing.assert_allclose(rebuilt.body_trans, logged.body_trans, atol=1e-9)
    # q and -q are the same rotation; the recorder recomputes kinematics after each frame's physics, so /tf
    # and the joint positions logged with it describe one state.
    dots = np.clip(np.abs(np.einsum("nbi,nbi->nb", rebuilt.body_quat, logged.body_quat)), 0, 1)
    assert (2 * np.arccos(dots)).max() < 1e-6
    np.testing.assert_array_equal(rebuilt.detected, logged.detected)


def test_overlays_equal_simulate_and_compete(replay_data, rrd, tmp_path):
    from sensorimotor.datasets import open_dataset
    from sensorimotor.training import compete, load_pair

    a, b, ds_dir, models = replay_data
    ds = open_dataset(ds_dir)
    out = tmp_path / "ds.rrd"
    res = replay(ReplayConfig(ds_dir, models=tuple(models), out=out))
    assert sorted(res.sessions) == sorted(ds.session_ids) == sorted(rrd.recordings(out))
    assert rrd.verify(out).returncode == 0
    pairs = [load_pair(m) for m in models]
    for sid in ds.session_ids:
        trs = []
        for pair in pairs:
            tr = ds.transitions(state=pair.spec.state, motor=pair.spec.motor, history=pair.spec.history,
                                where=f"session = '{sid}'")
            sim = pair.simulate(tr.state_hist, tr.state_next)
            frame, err = rrd.scalars(out, f"/overlays/{pair.name}/error", sid)
            np.testing.assert_array_equal(frame, tr.frame)
            np.testing.assert_array_equal(err, sim.error)
            frame, pz = rrd.scalars(out, f"/overlays/{pair.name}/state/z/predicted", sid)
            np.testing.assert_array_equal(pz, sim.predicted[:, 2])
            frame, pts = rrd.column(out, f"/world/overlays/{pair.name}/predicted", "Points3D:positions", sid)
            np.testing.assert_allclose(np.array([p[0] for p in pts]), sim.predicted, rtol=1e-6, atol=1e-7)
            trs.append(tr)
        common = np.intersect1d(trs[0].frame, trs[1].frame)
        comp = compete(pairs, [(t.state_hist[np.isin(t.frame, common)], t.state_next[np.isin(t.frame, common)])
                               for t in trs], names=[p.name for p in pairs])
        for i, pair in enumerate(pairs):
            frame, p = rrd.scalars(out, f"/competition/probability/{pair.name}", sid)
            np.testing.assert_array_equal(frame, common)
            np.testing.assert_array_equal(p, comp.probabilities[:, i])
        frame, texts = rrd.column(out, "/competition/winner", "TextLog:text", sid)
        change = np.flatnonzero(np.r_[True, comp.winner[1:] != comp.winner[:-1]])
        np.testing.assert_array_equal(frame, common[change])
        assert [t[0] for t in texts] == [f"winner: {comp.names[w]}" for w in comp.winner[change]]


def test_mcap_with_model_converts_in_temp(replay_data, rrd, tmp_path):
    """An MCAP input with models goes through a temporary dataset; the overlay equals simulate's."""
    from sensorimotor.datasets import open_dataset
    from sensorimotor.training import load_pair

    a, _, ds_dir, models = replay_data
    out = tmp_path / "a.rrd"
    res = replay(ReplayConfig(a, models=(models[0],), out=out))
    pair = load_pair(models[0])
    tr = open_dataset(ds_dir).transitions(state="hand_xyz", motor="arm_targets", history=1,
                                          where=f"session = '{res.sessions[0]}'")
    _, err = rrd.scalars(out, f"/overlays/{pair.name}/error")
    np.testing.assert_array_equal(err, pair.simulate(tr.state_hist, tr.state_next).error)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.rrd"]


def test_trail_strips_fade():
    from sensorimotor.replay.scene import trail_strips

    pts = np.arange(30, dtype=float)[:, None] * np.ones(3)
    strips, alpha, counts = trail_strips(pts, length=10, pieces=5)
    assert counts[0] == 0 and counts[-1] == 5 and len(strips) == counts.sum()
    last = strips[-5:]
    assert last[0][-1, 0] == 29 and alpha[-5] == 255 and alpha[-1] < alpha[-5]


def test_annotations_are_logged_static_with_their_values(replay_data, rrd, tmp_path):
    import pyarrow as pa

    from sensorimotor.replay import Annotation

    a, _, _, _ = replay_data
    pts = np.array([[0.1, 0.2, 0.0], [0.15, -0.1, 0.05]])
    segs = np.stack([pts, pts + 0.1], axis=1)
    out = tmp_path / "ann.rrd"
    replay(ReplayConfig(a, out=out, annotations=(
        Annotation("targets", points=pts, colors=np.array([[255, 0, 0], [0, 0, 255]], np.uint8), labels=("a", "b")),
        Annotation("rays", segments=segs))))
    static = [c for c in rrd_chunks(out) if c.entity_path == "/world/annotations/targets" and c.is_static]
    tbl = pa.Table.from_batches([c.to_record_batch() for c in static])
    col = next(n for n in tbl.column_names if n.endswith("Points3D:positions"))
    np.testing.assert_allclose(np.array(tbl[col].to_pylist()[0]), pts, atol=1e-6)
    assert "/world/annotations/rays" in rrd.entity_paths(out)


def test_bad_annotation_is_refused_before_writing(replay_data, tmp_path):
    from sensorimotor.errors import ReplayError
    from sensorimotor.replay import Annotation

    a, _, _, _ = replay_data
    with pytest.raises(ReplayError, match=r"annotation 'x' has shape \(2,\), expected \(n, 3\)"):
        replay(ReplayConfig(a, out=tmp_path / "bad.rrd", annotations=(Annotation("x", points=np.zeros(2)),)))
    assert not (tmp_path / "bad.rrd").exists()


def rrd_chunks(path):
    from rerun.chunk import RrdReader

    return list(RrdReader(str(path)).stream())
