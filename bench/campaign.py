"""Benchmark: campaign throughput, sessions per wall-minute, local --jobs 1 and 2 and Ray with 2 workers.

Run: ``.venv/bin/python bench/campaign.py [--duration 60] [--no-ray]``

The same 6-session grid (babble pr/rw/irw x seeds 1, 2, `--duration` simulated seconds each) is recorded:

1. one session at a time, each by its own ``sensorimotor record babble`` (the sum of these wall times is the
   baseline: what a user running them one after another waits);
2. as a campaign with ``--jobs 1``, ``--jobs 2``, ``--jobs 2 --convert-into DS`` (each session converted as it lands)
   and ``--engine ray --jobs 2`` (skipped when Ray is not installed), each from a fresh folder.

For each it prints the wall time, sessions per wall-minute and ``ratio`` = sum of single-session times / the
campaign's wall time (target >= 1.7 with two workers on two cores; it includes each command's start-up, which
a campaign pays once per worker), and the speed-up against the campaign with ``--jobs 1``. It also times converting one session
into a dataset, for the 10,000-session plan in docs/scale.md. Everything goes to a temp folder, deleted at
the end.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SM = str(Path(sys.executable).parent / "sensorimotor")
STRATEGIES, SEEDS = ("pr", "rw", "irw"), (1, 2)


def _timed(args: list[str]) -> float:
    t = time.perf_counter()
    res = subprocess.run(args, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"failed: {' '.join(args)}\n{res.stdout}{res.stderr}")
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0, help="simulated seconds per session")
    ap.add_argument("--no-ray", action="store_true", help="skip the Ray run")
    a = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    tmp = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    try:
        grid = tmp / "grid.toml"
        grid.write_text(f'[grid]\nstrategy = {list(STRATEGIES)}\nseed = {list(SEEDS)}\nduration = [{a.duration}]\n')
        singles = []
        for st in STRATEGIES:
            for seed in SEEDS:
                singles.append(_timed([SM, "record", "babble", "--strategy", st, "--seed", str(seed), "--duration",
                                       str(a.duration), "-o", str(tmp / f"single-{st}-{seed}.mcap"), "-q"]))
        base = sum(singles)
        n = len(singles)
        print(f"6 sessions of {a.duration:g} s simulated; cores: {os.cpu_count()}")
        print(f"single sessions one after another: {base:.1f} s (each {min(singles):.1f}-{max(singles):.1f} s), "
              f"{n / base * 60:.1f} sessions/min")
        runs = [("campaign --jobs 1", ["--jobs", "1"]), ("campaign --jobs 2", ["--jobs", "2"]),
                ("campaign --jobs 2 --convert-into", ["--jobs", "2", "--convert-into", str(tmp / "ds")])]
        if not a.no_ray and importlib.util.find_spec("ray") is not None:
            runs.append(("campaign --engine ray --jobs 2", ["--engine", "ray", "--jobs", "2"]))
        elif not a.no_ray:
            print("ray is not installed: the Ray run is skipped (pip install 'sensorimotor[ray]')")
        jobs1 = None
        for i, (label, extra) in enumerate(runs):
            wall = _timed([SM, "record", "campaign", str(grid), "-o", str(tmp / f"c{i}"), "-q", *extra])
            jobs1 = jobs1 or wall
            print(f"{label:32s} {wall:6.1f} s  {n / wall * 60:5.1f} sessions/min  ratio={base / wall:.2f}  "
                  f"vs --jobs 1: {jobs1 / wall:.2f}")
        t = time.perf_counter()
        from sensorimotor.datasets import ConvertConfig, convert

        convert(ConvertConfig((tmp / "single-rw-1.mcap",), tmp / "ds1"))
        print(f"convert one {a.duration:g} s session (in process): {time.perf_counter() - t:.2f} s")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
