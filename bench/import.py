"""Benchmark: importing a ROS 2 bag (`convert --mapping`) vs a plain `mcap` read of the same file, and memory.

Run: ``.venv/bin/python bench/import.py [--seconds 60] [--long 240]``

1. Writes a bag of the test arm (tests/datasets/rosbag_factory.py: ~100 Hz joint states, 30 Hz tf) of
   `--seconds` s, converts it through the mapping, and times a plain read of the same file
   (`mcap.reader.make_reader` + `mcap_ros2` `iter_decoded_messages`, every message decoded, nothing kept); prints
   ``ratio=X.XX`` (ours / plain read: the cost of resampling and writing on top of the decode) and
   ``throughput`` (MB of bag per second; target >= 50), then the import by stage (read, decompress, decode,
   collect, compute, write) and the machine's floor (a plain decompression of the same chunks and a pyarrow
   write of the same rows), wall and CPU time.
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
from pathlib import Path

import _stages as stages  # bench/_stages.py (this script's folder is on the path)
from _stages import _clock, _since

ROOT = Path(__file__).resolve().parent.parent


def _mapping(out: str) -> Path:
    import rosbag_factory as rf

    m = Path(out).parent / "map.toml"
    m.write_text(rf.MAPPING)
    return m


def _child(kind: str, bag: str, out: str) -> dict:
    sys.path.insert(0, str(ROOT / "tests" / "datasets"))
    t0 = _clock()
    extra: dict = {}
    if kind == "ours":
        from sensorimotor.datasets.convert import ConvertConfig, convert

        with stages.parquet_write_timer() as spent:
            t0 = _clock()
            rep = convert(ConvertConfig((Path(bag),), Path(out), mapping=_mapping(out)))
        frames = rep.files[0].frames
        extra = {"write": spent[0], "write_cpu": spent[1]}
    elif kind == "stages":  # cumulative passes: read; walk (inflate, CRC); decode the mapped topics; collect samples
        from sensorimotor.datasets.cdr_bulk import cdr_bulk_decoder
        from sensorimotor.datasets.ros_mapping import load_mapping
        from sensorimotor.datasets.ros_read import read_bag
        from sensorimotor.recorder.log.log_reader import SessionReader

        mapping = load_mapping(_mapping(out))
        import numpy  # noqa: F401  (imports outside the passes)
        import zstandard  # noqa: F401

        t0 = _clock()
        with open(bag, "rb") as f:
            while f.read(1 << 20):
                pass
        extra["read"] = _since(t0)
        t0 = _clock()
        SessionReader(bag, foreign=True).read_all()
        extra["walk"] = _since(t0)
        t0 = _clock()
        frames = sum(1 for _ in SessionReader(bag, decode=mapping.topics, foreign=True,
                                              bulk=cdr_bulk_decoder).messages())
        extra["decode"] = _since(t0)
        t0 = _clock()
        read_bag(Path(bag), mapping, joints=("joint1", "joint2"))
        extra["collect"] = _since(t0)
    elif kind == "floor":
        return stages.floor(bag, out)
    else:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        frames = 0
        with open(bag, "rb") as f:
            for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                frames += 1
    wall, cpu = _since(t0)
    return {"seconds": wall, "cpu": cpu, "frames": frames,
            "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, **extra}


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
        print(f"before: {stages.load()}", flush=True)
        plain = _run("plain", short, tmp / "unused")
        ours = _run("ours", short, tmp / "ds-short")
        passes = _run("stages", short, tmp / "unused")
        floor = _run("floor", short, tmp / "ds-short")
        mb = short.stat().st_size / 1e6
        print(f"bag {args.seconds:g} s, {mb:.1f} MB ({floor['chunks']} chunks, {floor['compression']}, "
              f"{floor['inflated_mib']:.1f} MiB inflated); after: {stages.load()}")
        print(f"  {'':<24} {'wall s':>8} {'cpu s':>8}")
        print(f"  {'plain mcap read':<24} {plain['seconds']:8.2f} {plain['cpu']:8.2f}   ({plain['frames']} messages)")
        print(f"  {'import (ours)':<24} {ours['seconds']:8.2f} {ours['cpu']:8.2f}   ({ours['frames']} frames)")
        print(f"ratio={ours['seconds'] / plain['seconds']:.2f} (ours / plain read, wall), "
              f"ratio_cpu={ours['cpu'] / plain['cpu']:.2f}")
        print(f"throughput={mb / ours['seconds']:.1f} MB/s of bag (wall; target >= 50), "
              f"{mb / ours['cpu']:.1f} MB/s per CPU second")
        read, walk, decode, collect = (passes[k] for k in ("read", "walk", "decode", "collect"))
        parts = {"read": read, "decompress": [walk[i] - read[i] for i in (0, 1)],
                 "decode": [decode[i] - walk[i] for i in (0, 1)],
                 "collect": [collect[i] - decode[i] for i in (0, 1)],
                 "write": [ours["write"], ours["write_cpu"]]}
        parts["compute"] = [(ours["seconds"], ours["cpu"])[i] - collect[i] - parts["write"][i] for i in (0, 1)]
        print("import by stage, wall / cpu s (decompress: inflate, CRC, record walk; collect: samples from the decoded "
              "messages; compute: description, resampling, kinematics, columns, stats, hashing, commit):")
        print("  " + ", ".join(f"{k} {v[0]:.2f} / {v[1]:.2f}" for k, v in parts.items()))
        total = [floor["zstd"][i] + floor["write"][i] for i in (0, 1)]
        print(f"floor of this machine, wall / cpu s: decompression of the chunks {floor['zstd'][0]:.2f} / "
              f"{floor['zstd'][1]:.2f}, pyarrow write of the same {floor['rows']} rows {floor['write'][0]:.2f} / "
              f"{floor['write'][1]:.2f}; total {total[0]:.2f} / {total[1]:.2f}")
        print(f"floor_ratio={ours['seconds'] / total[0]:.2f} (ours / floor, wall), "
              f"floor_ratio_cpu={ours['cpu'] / total[1]:.2f}")
        long = rf.write_bag(tmp / "long.mcap", args.long, gap=None)
        ours_long = _run("ours", long, tmp / "ds-long")
        print(f"peak RSS: {args.seconds:g} s bag {ours['rss_mb']:.0f} MB, {args.long:g} s bag "
              f"{ours_long['rss_mb']:.0f} MB")
        print(f"memory_ratio={ours_long['rss_mb'] / ours['rss_mb']:.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
