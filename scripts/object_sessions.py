"""The numbers quoted in README.md and docs/objects.md for the object sessions, measured from a converted dataset.

Records a mixed demonstration on two objects (20 episodes) and 5 simulated minutes of mixed exploration (seed 1
each, as `record demo` / `record explore` would), converts them, and prints per session and action, from the
dataset's marker positions: segments, frames, the true hand–object distance at the start and end of the
segments, how the object follows the hand while displaced, the hand's speed at the segment boundaries, the share
of frames with both markers detected, and the transitions the recognition experiments get; then the recording
time and what a session the size of the thesis' (15,679 samples per action) takes.

    .venv/bin/python scripts/object_sessions.py [--out DIR] [--minutes 5]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from sensorimotor.datasets import ConvertConfig, convert, open_dataset
from sensorimotor.datasets.dataset import fsl_to_numpy
from sensorimotor.recorder.behaviours.demonstration import DemoConfig
from sensorimotor.recorder.behaviours.exploration import ExploreConfig
from sensorimotor.recorder.loop.frame_loop import record

ACTIONS = ("approach", "displace", "withdraw")
SETS = {"demo": ("hand_object", "hand_velocity"), "explore": ("hand_object_d+arm_joints", "joint_displacement")}


def markers(ds, sid: str, n: int) -> tuple[dict, dict, dict]:
    t = ds.markers(sid)
    frame = np.asarray(t.column("frame"))
    name = np.asarray(t.column("marker").to_pylist())
    det = np.asarray(t.column("detected"))
    true, est = fsl_to_numpy(t.column("xyz_true"), 3), fsl_to_numpy(t.column("xyz"), 3)
    out_t, out_e, out_d = {}, {}, {}
    for m in set(name):
        rows = np.flatnonzero(name == m)
        rows = rows[np.argsort(frame[rows])]
        out_t[m], out_e[m], out_d[m] = true[rows], est[rows], det[rows]
    return out_t, out_e, out_d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=None, help="keep the files here (default: a temporary folder)")
    ap.add_argument("--minutes", type=float, default=5.0, help="simulated minutes of exploration")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        runs = {"demo": DemoConfig(action="mixed", objects=2, episodes=20, seed=1),
                "explore": ExploreConfig(action="mixed", duration=60 * args.minutes, seed=1)}
        files, timing = [], {}
        for name, cfg in runs.items():
            files.append(root / f"{name}.mcap")
            t0, c0 = time.perf_counter(), time.process_time()
            s = record(cfg, files[-1])
            timing[name] = (time.perf_counter() - t0, s.duration, s.wall_time, time.process_time() - c0)
        convert(ConvertConfig(tuple(files), root / "ds"))
        ds = open_dataset(root / "ds")
        per_action: dict[str, int] = {}
        for row in ds.sessions.to_pylist():
            kind, sid, n, hand = row["kind"], row["session"], row["frames"], row["effector"]
            true, est, det = markers(ds, sid, n)
            segs = [s for s in ds.segments.to_pylist() if s["session"] == sid]
            v = np.linalg.norm(np.diff(true[hand], axis=0), axis=1) * row["fps"]
            total, sim, loop, cpu = timing[kind]
            print(f"\n{kind}: {n} frames ({row['duration']:.1f} s simulated), {len(segs)} segments on "
                  f"{sorted({s['target'] for s in segs})}; recorded in {total:.1f} s wall, {cpu:.1f} s CPU "
                  f"({sim / total:.1f}x real time; planning {total - loop:.1f} s, frame loop {loop:.1f} s = "
                  f"{sim / loop:.1f}x)")
            state, motor = SETS[kind]
            for action in ACTIONS:
                mine = [s for s in segs if s["action"] == action]
                if not mine:
                    continue
                d0, d1, both, ratio, follow, dstd, drop = [], [], [], [], [], [], []
                for s in mine:
                    a, b, o = s["start_frame"], s["end_frame"], s["target"]
                    d = np.linalg.norm(true[o][a:b] - true[hand][a:b], axis=1)
                    d0.append(d[0])
                    d1.append(d[-1])
                    ok = det[o][a:b] & det[hand][a:b]
                    both.append(ok.mean())
                    peak = v[a:b].max()
                    ratio.append(max(v[a - 1], v[b - 1]) / peak)
                    if action == "displace":
                        if b + 1 < n:
                            drop.append(np.linalg.norm(true[o][b + 1] - true[o][b]))
                        rel = true[o][a:b] - true[hand][a:b]
                        follow.append(np.abs(rel - rel[0]).max())
                        e = np.linalg.norm(est[o][a:b] - est[hand][a:b], axis=1)[ok]
                        if len(e) > 5:
                            dstd.append(e.std())
                # each target's segments with that target's relation (as the recognition experiment pairs them)
                count = sum(len(ds.transitions(state, motor, history=1, object=o,
                                               where=f"kind = '{kind}' AND action = '{action}' AND target = '{o}'"))
                            for o in sorted({s["target"] for s in mine}))
                if kind == "explore":
                    per_action[action] = count
                frames = sum(s["end_frame"] - s["start_frame"] for s in mine)
                line = (f"  {action:9s} {len(mine):3d} segments, {frames:5d} frames; true distance "
                        f"{np.mean(d0) * 1000:5.1f} -> {np.mean(d1) * 1000:5.1f} mm; both markers seen "
                        f"{np.mean(both):.0%}; boundary speed <= {max(ratio):.1%} of the peak")
                if follow:
                    line += (f"; object-hand offset varies by <= {max(follow) * 1000:.4f} mm, estimated distance "
                             f"std {np.mean(dstd) * 1000:.2f} mm; let go <= {max(drop) * 1000:.1f} mm above the "
                             "table")
                print(line + f"; {count} transitions ({state} / {motor})")
            if kind == "explore":
                low = min(per_action.values())
                minutes = args.minutes * 15679 / low
                rate = sim / total
                print(f"  fewest transitions per action: {low} in {args.minutes:g} min; the thesis' largest set "
                      f"(15,679) needs about {minutes:.0f} simulated min, recorded in about "
                      f"{minutes * 60 / rate / 60:.1f} min at {rate:.0f}x")


if __name__ == "__main__":
    main()
