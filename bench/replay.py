"""Replay throughput: our bulk replay (`send_columns`) vs a per-frame `rr.log` loop of the same content.

A 30-minute babbling session (45,000 frames at 25 fps) is recorded, converted, and a 5-NN pair
(hand_xyz <- arm_targets, k = 1) trained on it; its simulation is computed once. Both writers then log the
same session data and the same overlay into an .rrd file in the system temp dir:

- ours: `scene.log_scene` + `overlays.log_overlays` (one `send_columns` per entity);
- baseline: for each frame, `set_time` and one `rr.log` per entity (body transforms, markers, camera
  points, trail, joint and detection scalars, overlay error / predicted point / link / state series).

The baseline runs on the first `--baseline-frames` frames (default: all) and its time is scaled to the
full session when fewer are given (its cost per frame is constant). Prints ``ratio=X.XX`` and the sizes.

    .venv/bin/python bench/replay.py [--minutes 30] [--baseline-frames N]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr

from sensorimotor.datasets import ConvertConfig, convert, open_dataset
from sensorimotor.recorder.loop.session import BabbleConfig, record_session
from sensorimotor.replay import overlays as ov
from sensorimotor.replay import scene
from sensorimotor.replay.sources import load_dataset_session
from sensorimotor.training import ModelPair


def ours(data, overlays, path: Path) -> float:
    t0 = time.perf_counter()
    rec = rr.RecordingStream("bench_replay", recording_id="ours")
    rec.save(path)
    scene.log_scene(rec, data)
    ov.log_overlays(rec, overlays, None)
    rec.flush()
    rec.disconnect()
    return time.perf_counter() - t0


def baseline(data, overlays, path: Path, frames: int) -> float:
    """The same entities and values, logged frame by frame."""
    from sensorimotor.replay.geometry import load_model, robot_geometry

    t0 = time.perf_counter()
    rec = rr.RecordingStream("bench_replay", recording_id="baseline")
    rec.save(path)
    geo = robot_geometry(load_model(data.mjcf))
    paths = scene._body_paths(data, geo)
    scene._log_geoms(rec, geo, paths)
    cam = f"{paths['Head']}/bottom_camera"
    eff = data.markers.index(data.effector)
    strips, alpha, counts = scene.trail_strips(data.xyz_true[:, eff], 25)
    starts = np.concatenate([[0], np.cumsum(counts)])
    o = overlays[0]
    row_of = {int(f): i for i, f in enumerate(o.frame)}
    names = np.asarray(data.markers, dtype=object)
    for i in range(frames):
        rec.set_time(scene.TIMELINE_FRAME, sequence=int(data.frame[i]))
        rec.set_time(scene.TIMELINE_TIME, duration=np.timedelta64(int(data.t_ns[i]), "ns"))
        for b, (_p, child) in enumerate(data.bodies):
            rec.log(paths[child], rr.Transform3D(translation=data.body_trans[i, b], quaternion=data.body_quat[i, b]))
        det = data.detected[i]
        rec.log(scene.MARKERS, rr.Points3D(data.xyz[i, det], radii=0.012, labels=names[det].tolist()))
        rec.log(f"{cam}/markers", rr.Points2D(data.uv[i, det], radii=3.0, labels=names[det].tolist()))
        s = strips[starts[i]:starts[i + 1]]
        rec.log(scene.TRAIL, rr.LineStrips3D(s, radii=0.003))
        for j, name in enumerate(data.joints):
            rec.log(f"{scene.JOINTS}/{name}/measured", rr.Scalars(data.q[i, j]))
            rec.log(f"{scene.JOINTS}/{name}/command", rr.Scalars(data.cmd[i, j]))
        for m, name in enumerate(data.markers):
            rec.log(f"{scene.DETECTED}/{name}", rr.Scalars(float(det[m])))
        r = row_of.get(int(data.frame[i]))
        if r is not None:
            root = f"{ov.OVERLAYS}/{o.path}"
            rec.log(f"{root}/error", rr.Scalars(o.error[r]))
            for d, dim in enumerate(o.state_names):
                rec.log(f"{root}/state/{dim}/predicted", rr.Scalars(o.predicted[r, d]))
                rec.log(f"{root}/state/{dim}/observed", rr.Scalars(o.observed[r, d]))
            rec.log(f"{ov.WORLD_OVERLAYS}/{o.path}/predicted", rr.Points3D([o.predicted[r, :3]], radii=0.01))
            rec.log(f"{ov.WORLD_OVERLAYS}/{o.path}/link",
                    rr.LineStrips3D([[o.observed[r, :3], o.predicted[r, :3]]], radii=0.002))
    rec.flush()
    rec.disconnect()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--baseline-frames", type=int, default=0, help="0 = every frame")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-replay-"))
    try:
        t0 = time.perf_counter()
        mcap = tmp / "s.mcap"
        record_session(BabbleConfig(arm="left", strategy="rw", duration=args.minutes * 60, seed=0), mcap)
        convert(ConvertConfig(inputs=(mcap,), out=tmp / "ds"))
        ds = open_dataset(tmp / "ds")
        sid = ds.session_ids[0]
        pair = ModelPair.fit(ds.transitions(state="hand_xyz", motor="arm_targets", history=1), backend="knn",
                             params={"n_neighbors": 5}, name="xyz_targets")
        data = load_dataset_session(ds, sid)
        overlays, _ = ov.compute_overlays(ds, sid, [pair], ["bench"], (data.frame, data.t_ns))
        print(f"setup: {data.n} frames, {len(overlays[0].frame)} overlay frames, "
              f"{time.perf_counter() - t0:.1f} s (record, convert, train, FK, simulate)")
        t_ours = ours(data, overlays, tmp / "ours.rrd")
        nb = args.baseline_frames or data.n
        t_base = baseline(data, overlays, tmp / "baseline.rrd", min(nb, data.n)) * data.n / min(nb, data.n)
        note = "" if nb >= data.n else f" (measured on {nb} frames, scaled to {data.n})"
        print(f"ours: {t_ours:.2f} s   baseline per-frame rr.log: {t_base:.2f} s{note}")
        print(f"rrd size: ours {(tmp / 'ours.rrd').stat().st_size / 1e6:.1f} MB, "
              f"baseline {(tmp / 'baseline.rrd').stat().st_size / 1e6:.1f} MB")
        print(f"ratio={t_base / t_ours:.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
