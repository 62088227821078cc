"""Benchmark: importing a ROS 2 bag (`convert --mapping`) vs a plain `mcap` read of the same file, and memory.

Run: ``.venv/bin/python bench/import.py [--seconds 60] [--long 240]``

1. Writes a bag of the test arm (tests/datasets/rosbag_factory.py: ~100 Hz joint states, 30 Hz tf) of
   `--seconds` s, converts it through the mapping, and times a plain read of the same file
   (`mcap.reader.make_reader` + `mcap_ros2` `iter_decoded_messages`, every message decoded, nothing kept); prints
   ``ratio=X.XX`` (ours / plain read: the cost of resampling and writing on top of the decode).
2. Converts a bag of `--long` s too, each convert in a fresh subprocess, and prints both peak RSS values
   and ``memory_ratio=X.XX`` (long / short).

Everything is written to a temp folder that is deleted at the end.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _child(kind: str, bag: str, out: str) -> dict:
    sys.path.insert(0, str(ROOT / "tests" / "datasets"))
    t = time.perf_counter()
    if kind == "ours":
        import rosbag_factory as rf

        from sensorimotor.datasets.convert import ConvertConfig, convert

        m = Path(out).parent / "map.toml"
        m.write_text(rf.MAPPING)
        rep = convert(ConvertConfig((Path(bag),), Path(out), mapping=m))
        frames = rep.files[0].frames
    else:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        frames = 0
        with open(bag, "rb") as f:
            for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                frames += 1
    return {"seconds": time.perf_counter() - t, "frames": frames,
            "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def _run(kind: str, bag: Path, out: Path) -> dict:
    res = subprocess.run([sys.executable, __file__, "--child", kind, str(bag), str(out)], check=True,
                         capture_output=True, text=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--long", type=float, default=240.0)
    ap.add_argument("--child", nargs=3)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(_child(*args.child)))
        return
    sys.path.insert(0, str(ROOT / "tests" / "datasets"))
    import rosbag_factory as rf

    tmp = Path(tempfile.mkdtemp(prefix="bench-import-"))
    try:
        short = rf.write_bag(tmp / "short.mcap", args.seconds, gap=None)
        plain = _run("plain", short, tmp / "unused")
        ours = _run("ours", short, tmp / "ds-short")
        print(f"bag {args.seconds:g} s, {short.stat().st_size / 1e6:.1f} MB: plain mcap read {plain['seconds']:.2f} s "
              f"({plain['frames']} messages), import {ours['seconds']:.2f} s ({ours['frames']} frames)")
        print(f"ratio={ours['seconds'] / plain['seconds']:.2f}")
        long = rf.write_bag(tmp / "long.mcap", args.long, gap=None)
        ours_long = _run("ours", long, tmp / "ds-long")
        print(f"peak RSS: {args.seconds:g} s bag {ours['rss_mb']:.0f} MB, {args.long:g} s bag "
              f"{ours_long['rss_mb']:.0f} MB")
        print(f"memory_ratio={ours_long['rss_mb'] / ours['rss_mb']:.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
