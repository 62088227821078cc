"""The speed-profile statistics quoted in README.md, measured from converted datasets.

Records kinesthetic teaching (60 s, seeds 1-3) and the 3-cycle back-and-forth test trajectories of the Nao and the
PUMA, converts them into one dataset, and prints per session kind the statistics of `datasets.profiles` (true hand
positions): where the speed peaks in each movement, how its rise and fall compare, how constant it is, and how it
correlates with the path's radius of curvature.

    .venv/bin/python scripts/speed_profiles.py [--out DIR]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from sensorimotor.datasets import ConvertConfig, convert, open_dataset
from sensorimotor.datasets.profiles import segment_profiles
from sensorimotor.recorder.loop.frame_loop import record
from sensorimotor.recorder.behaviours.teaching import TeachConfig
from sensorimotor.recorder.behaviours.trajectory import TrajectoryConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=None, help="keep the files here (default: a temporary folder)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        configs = {f"teach-{s}": TeachConfig(duration=60, seed=s) for s in (1, 2, 3)}
        configs |= {"nao": TrajectoryConfig(robot="nao", cycles=3), "puma": TrajectoryConfig(robot="puma", cycles=3)}
        files = []
        for name, cfg in configs.items():
            files.append(root / f"{name}.mcap")
            record(cfg, files[-1])
        convert(ConvertConfig(tuple(files), root / "ds"))
        ds = open_dataset(root / "ds")
        groups: dict[str, list] = {}
        for row in ds.sessions.to_pylist():
            who = row["kind"] if row["kind"] == "teach" else f"{row['robot']} trajectory"
            for p in segment_profiles(ds, row["session"]):
                groups.setdefault(f"{who}, {p.action}", []).append(p)
        for name, ps in sorted(groups.items()):
            peak = np.array([p.peak_at for p in ps])
            asym = np.array([abs(p.rise_s - p.fall_s) / max(p.rise_s, p.fall_s) for p in ps])
            var = np.array([p.variation for p in ps])
            corr = np.array([p.curvature_corr for p in ps if p.curvature_corr is not None])
            print(f"{name}: {len(ps)} segments; peak at {peak.min():.2f}-{peak.max():.2f} of the movement "
                  f"({np.mean((peak >= 1 / 3) & (peak <= 2 / 3)):.0%} in the middle third); |rise - fall| / max "
                  f"{asym.mean():.2f} mean, {asym.max():.2f} max; speed variation {np.median(var):.3f} median, "
                  f"{var.max():.3f} max; Spearman(speed, radius) {np.median(corr):.2f} median, "
                  f"{corr.min():.2f} min; peak speed {np.mean([p.speed.max() for p in ps]) * 1000:.0f} mm/s")


if __name__ == "__main__":
    main()
