"""Benchmark: importing a ROS 2 bag (`convert --mapping`) vs a plain `mcap` read of the same file, and memory.

Run: ``.venv/bin/python bench/import.py [--seconds 60] [--long 240]`` or ``bench/import.py --size-mb 300``

1. Writes a bag of the test arm (tests/datasets/rosbag_factory.py: ~100 Hz joint states, 30 Hz tf) of
   `--seconds` s, converts it through the mapping, and times a plain read of the same file
   (`mcap.reader.make_reader` + `mcap_ros2` `iter_decoded_messages`, every message decoded, nothing kept) and
   `mcap`'s plain record iteration (`iter_messages`, no decoding: the floor of any Python MCAP reader); prints
   ``ratio=X.XX`` (ours / plain decoded read), ``ratio_records`` (ours / record iteration) and
   ``throughput`` (MB of bag per second; target >= 50), then the import by stage (read, decompress, decode,
   collect, compute, write) and the machine's floor (a plain decompression of the same chunks and a pyarrow
   write of the same rows), wall and CPU time.
2. Converts a bag of `--long` s too, each convert in a fresh subprocess, and prints both peak RSS values
   and ``memory_ratio=X.XX`` (long / short).

3. ``--size-mb N`` (large mode, instead of 1 and 2): writes one bag of about N MB in the temp folder (the same
   streams, by patching the stamps and values into pre-serialised messages: writing 1 GB takes ~1 min, not an
   hour; ``--zstd``: compressed chunks), converts it and reads it plainly (``--no-plain``: only `mcap`'s record
   iteration), each in a fresh subprocess, and prints MB/s, wall and CPU, peak RSS, the import by stage;
   ``--compare-mb M`` then imports a bag of M MB too and prints both peak RSS and ``memory_ratio``.
   ``--filler-kb K`` adds an unmapped ``/camera/image`` topic of K KB messages at 10 Hz (a real bag's bulk,
   which the importer never decodes); default 0: only mapped streams.
   Check ``df -h /tmp`` first.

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
    elif kind == "stages":  # passes, each doing more of the import's read: see `_parts`
        from sensorimotor.datasets.cdr_bulk import cdr_bulk_decoder
        from sensorimotor.datasets.ros_ingest import bag_sha256
        from sensorimotor.datasets.ros_mapping import load_mapping
        from sensorimotor.datasets.ros_read import read_bag
        from sensorimotor.recorder.log.log_reader import SessionReader

        mapping = load_mapping(_mapping(out))
        import numpy  # noqa: F401  (imports outside the passes)
        import zstandard  # noqa: F401

        t0 = _clock()
        with open(bag, "rb") as f:  # the file's bytes only
            while f.read(1 << 20):
                pass
        extra["read"] = _since(t0)
        t0 = _clock()
        reader = SessionReader(bag, foreign=True)
        with open(bag, "rb") as f:  # + every chunk inflated and CRC-checked (one thread)
            for op, body, offset in reader._top_level(f):
                if op == 0x06:
                    reader._inflate(body, offset)
        extra["inflate"] = _since(t0)
        t0 = _clock()  # + the record walk of the import (message indexes, read-ahead thread), nothing decoded
        SessionReader(bag, foreign=True, bulk=cdr_bulk_decoder).read_all()
        extra["walk"] = _since(t0)
        t0 = _clock()
        reader = SessionReader(bag, decode=mapping.topics, foreign=True, bulk=cdr_bulk_decoder)
        reader.bulk_runs = True  # as read_bag reads: a topic's bulk rows of one batch at once
        frames = sum(1 for _ in reader.messages())
        extra["decode"] = _since(t0)
        # collect: read_bag's own work, timed directly in the same pass (the time outside the reader's message
        # iterator, on this thread): the difference of two passes went negative with their noise.
        outside = _outside_messages(SessionReader)
        read_bag(Path(bag), mapping, joints=("joint1", "joint2"))
        extra["collect"] = tuple(outside)
        t0 = _clock()
        bag_sha256(Path(bag), mapping)
        extra["hash"] = _since(t0)
    elif kind == "floor":
        return stages.floor(bag, out)
    elif kind == "records":  # the floor of any MCAP reader in Python: mcap's own record iteration, no decoding
        from mcap.reader import make_reader

        frames = 0
        with open(bag, "rb") as f:
            for _ in make_reader(f).iter_messages():
                frames += 1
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


def _outside_messages(reader_cls: type) -> list[float]:
    """[wall, thread CPU] seconds the calling thread spends outside `reader_cls.messages()`'s iterators, between
    their first and last message (patches `messages` for the rest of this child process)."""
    spent = [0.0, 0.0]
    inner = reader_cls.messages

    def messages(self):
        it = inner(self)
        last = None
        while True:
            t = (time.perf_counter(), time.thread_time())
            if last is not None:  # the consumer's time since the message before
                spent[0] += t[0] - last[0]
                spent[1] += t[1] - last[1]
            try:
                m = next(it)
            except StopIteration:
                return
            last = (time.perf_counter(), time.thread_time())
            yield m

    reader_cls.messages = messages
    return spent


def write_large_bag(path: Path, size_mb: float, filler_kb: int = 0, zstd: bool = False) -> tuple[Path, float]:
    """A bag of about `size_mb` MB: /joint_states (100 Hz, 2 joints), /tf (30 Hz, 2 edges), /tf_static,
    /robot_description, and `filler_kb` KB /camera/image messages at 10 Hz. Each message type is serialised once
    by `mcap_ros2` with sentinel values whose byte offsets are then patched (stamps, positions): the bytes are what
    `mcap_ros2` itself writes. Returns (path, simulated seconds)."""
    import struct

    import numpy as np
    from mcap.writer import CompressionType, Writer
    from mcap_ros2._dynamic import serialize_dynamic

    sys.path.insert(0, str(ROOT / "tests" / "datasets"))
    import rosbag_factory as rf

    def encoder(name: str, text: str):
        return serialize_dynamic(name, text)[name]

    js_enc, tf_enc, st_enc = (encoder("sensor_msgs/msg/JointState", rf.JOINT_STATE),
                              encoder("tf2_msgs/msg/TFMessage", rf.TF_MESSAGE), encoder("std_msgs/msg/String", rf.STRING))
    S = [1.2345678e-300 * (i + 1) for i in range(8)]  # float sentinels
    sec_s, ns_s = 0x5EC0_0001, 0x0ABC_0001

    def offsets(data: bytes, values: list, fmt: str) -> list[int]:
        out = []
        for v in values:
            k = data.find(struct.pack(fmt, v))
            assert k >= 0 and data.find(struct.pack(fmt, v), k + 1) < 0
            out.append(k)
        return out

    stamp = {"sec": sec_s, "nanosec": ns_s}
    js_t = bytes(js_enc({"header": {"stamp": stamp, "frame_id": ""}, "name": ["joint1", "joint2"],
                         "position": S[:2], "velocity": [0.0, 0.0], "effort": [0.0, 0.0]}))
    js_sec, js_ns = offsets(js_t, [sec_s], "<i")[0], offsets(js_t, [ns_s], "<I")[0]
    js_q = offsets(js_t, S[:2], "<d")

    def tf(parent, child, xyz, k):
        return {"header": {"stamp": {"sec": sec_s + k, "nanosec": ns_s + k}, "frame_id": parent},
                "child_frame_id": child, "transform": {"translation": dict(zip("xyz", xyz)),
                                                       "rotation": {"x": 0.0, "y": 0.0, "z": S[2 + 2 * k],
                                                                    "w": S[3 + 2 * k]}}}
    tf_t = bytes(tf_enc({"transforms": [tf("base_link", "link1", (0.0, 0.0, rf.H), 0),
                                        tf("link1", "link2", (rf.L1, 0.0, 0.0), 1)]}))
    tf_sec = offsets(tf_t, [sec_s, sec_s + 1], "<i")
    tf_ns = offsets(tf_t, [ns_s, ns_s + 1], "<I")
    tf_q = offsets(tf_t, S[2:6], "<d")
    filler = bytes(st_enc({"data": "x" * (filler_kb * 1024)})) if filler_kb else b""
    target = size_mb * 1e6
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=1 << 20, compression=CompressionType.ZSTD if zstd else CompressionType.NONE)
        w.start("ros2", "bench")
        ids = {}
        for topic, name, text in (("/joint_states", "sensor_msgs/msg/JointState", rf.JOINT_STATE),
                                  ("/tf", "tf2_msgs/msg/TFMessage", rf.TF_MESSAGE),
                                  ("/tf_static", "tf2_msgs/msg/TFMessage", rf.TF_MESSAGE),
                                  ("/robot_description", "std_msgs/msg/String", rf.STRING),
                                  ("/camera/image", "std_msgs/msg/String", rf.STRING)):
            sid = w.register_schema(name, "ros2msg", text.encode())
            ids[topic] = w.register_channel(topic, "cdr", sid)
        w.add_message(ids["/robot_description"], rf.T0, bytes(st_enc({"data": rf.URDF})), rf.T0)
        w.add_message(ids["/tf_static"], rf.T0, bytes(tf_enc({"transforms": [
            {"header": {"stamp": rf._stamp(rf.T0), "frame_id": "link2"}, "child_frame_id": "tool0",
             "transform": {"translation": {"x": rf.L2, "y": 0.0, "z": 0.0},
                           "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}]})), rf.T0)
        js_b, tf_b = bytearray(js_t), bytearray(tf_t)
        written, i, block = 0, 0, 3000  # 30 s per block: 3000 joint states, 900 tf, 300 images
        while written < target:
            t = (i + np.arange(block)) / 100.0
            q = rf.q_true(t)
            for k in range(block):
                ns = rf.T0 + (i + k) * 10_000_000
                sec, nsec = divmod(ns, 1_000_000_000)
                struct.pack_into("<i", js_b, js_sec, sec)
                struct.pack_into("<I", js_b, js_ns, nsec)
                struct.pack_into("<d", js_b, js_q[0], q[k, 0])
                struct.pack_into("<d", js_b, js_q[1], q[k, 1])
                w.add_message(ids["/joint_states"], ns + 4_000_000, bytes(js_b), ns + 4_000_000)
                written += len(js_b)
                if (i + k) % 10 == 0 and filler:
                    w.add_message(ids["/camera/image"], ns + 1_000_000, filler, ns + 1_000_000)
                    written += len(filler)
                if (i + k) % 10 in (0, 3, 7):  # ~30 Hz
                    for e in range(2):
                        struct.pack_into("<i", tf_b, tf_sec[e], sec)
                        struct.pack_into("<I", tf_b, tf_ns[e], nsec)
                        struct.pack_into("<d", tf_b, tf_q[2 * e], float(np.sin(q[k, e] / 2)))
                        struct.pack_into("<d", tf_b, tf_q[2 * e + 1], float(np.cos(q[k, e] / 2)))
                    w.add_message(ids["/tf"], ns + 4_000_000, bytes(tf_b), ns + 4_000_000)
                    written += len(tf_b)
            i += block
        w.finish()
    return path, i / 100.0


def _parts(ours: dict, passes: dict) -> dict[str, list[float]]:
    """The import by stage, [wall, cpu] s, from the stage passes (each doing more than the one before) and the
    import's own total and Parquet write time: read (the file's bytes), decompress (inflate + CRC), record walk,
    decode (bulk CDR + runs), collect (samples into columns: `read_bag`'s time outside the reader's iterator, measured
    directly in its own pass, never negative), hash (the bag's content sha256), write (pyarrow),
    compute (the rest: resampling, kinematics, columns, stats, commit, imports)."""
    read, inflate, walk, decode, collect, hashed = (passes[k] for k in ("read", "inflate", "walk", "decode",
                                                                        "collect", "hash"))
    parts = {"read": list(read), "decompress": [inflate[i] - read[i] for i in (0, 1)],
             "record walk": [walk[i] - inflate[i] for i in (0, 1)],
             "decode": [decode[i] - walk[i] for i in (0, 1)], "collect": list(collect),
             "hash": list(hashed), "write": [ours["write"], ours["write_cpu"]]}
    parts["compute"] = [(ours["seconds"], ours["cpu"])[i] - decode[i] - collect[i] - hashed[i] - parts["write"][i]
                        for i in (0, 1)]
    return parts


def _print_parts(parts: dict[str, list[float]]) -> None:
    print("import by stage, wall / cpu s (the walk's read-ahead thread and DuckDB's threads make cpu > wall):")
    print("  " + ", ".join(f"{k} {v[0]:.2f} / {v[1]:.2f}" for k, v in parts.items()))


def _run(kind: str, bag: Path, out: Path) -> dict:
    res = subprocess.run([sys.executable, __file__, "--child", kind, str(bag), str(out)], check=True,
                         capture_output=True, text=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--long", type=float, default=240.0)
    ap.add_argument("--size-mb", type=float, default=0.0, help="large mode: one bag of about this many MB")
    ap.add_argument("--filler-kb", type=int, default=0, help="large mode: unmapped 10 Hz messages of this size")
    ap.add_argument("--no-plain", action="store_true", help="large mode: skip the plain decoded read (~4 min/GB)")
    ap.add_argument("--compare-mb", type=float, default=0.0, help="large mode: also import a bag of this size "
                    "(peak RSS of both: memory flat in the bag's length)")
    ap.add_argument("--zstd", action="store_true", help="large mode: zstd-compressed chunks (default: none)")
    ap.add_argument("--child", nargs=3)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(_child(*args.child)))
        return
    sys.path.insert(0, str(ROOT / "tests" / "datasets"))
    import rosbag_factory as rf

    tmp = Path(tempfile.mkdtemp(prefix="bench-import-"))
    if args.size_mb:
        try:
            t = time.perf_counter()
            bag, seconds = write_large_bag(tmp / "large.mcap", args.size_mb, args.filler_kb, args.zstd)
            mb = bag.stat().st_size / 1e6
            print(f"wrote {mb:.0f} MB ({seconds:g} s of data, filler {args.filler_kb} KB) in "
                  f"{time.perf_counter() - t:.0f} s", flush=True)
            print(f"before: {stages.load()}", flush=True)
            records = _run("records", bag, tmp / "unused")
            print(f"mcap record iteration (no decoding): {records['seconds']:.1f} s (cpu {records['cpu']:.1f}), "
                  f"{mb / records['seconds']:.1f} MB/s, peak RSS {records['rss_mb']:.0f} MB", flush=True)
            plain = None
            if not args.no_plain:
                plain = _run("plain", bag, tmp / "unused")
                print(f"plain mcap read (every message decoded): {plain['seconds']:.1f} s (cpu {plain['cpu']:.1f}), "
                      f"{mb / plain['seconds']:.1f} MB/s, peak RSS {plain['rss_mb']:.0f} MB "
                      f"({plain['frames']} messages)", flush=True)
            ours = _run("ours", bag, tmp / "ds")
            print(f"import: {ours['seconds']:.1f} s (cpu {ours['cpu']:.1f}), {mb / ours['seconds']:.1f} MB/s "
                  f"({mb / ours['cpu']:.1f} MB per CPU s), peak RSS {ours['rss_mb']:.0f} MB ({ours['frames']} frames)")
            print(f"throughput={mb / ours['seconds']:.1f} MB/s of bag (wall; target >= 50) "
                  + (f"ratio={ours['seconds'] / plain['seconds']:.2f} (ours / plain decoded read) " if plain else "")
                  + f"ratio_records={ours['seconds'] / records['seconds']:.2f} "
                  f"ratio_records_cpu={ours['cpu'] / records['cpu']:.2f} (ours / record iteration); "
                  f"after: {stages.load()}", flush=True)
            _print_parts(_parts(ours, _run("stages", bag, tmp / "unused")))
            if args.compare_mb:  # memory flat in the bag's length: a second bag of another size
                shutil.rmtree(tmp / "ds", ignore_errors=True)
                bag.unlink()
                other, _ = write_large_bag(tmp / "other.mcap", args.compare_mb, args.filler_kb, args.zstd)
                omb = other.stat().st_size / 1e6
                o = _run("ours", other, tmp / "ds-other")
                print(f"second bag {omb:.0f} MB: import {o['seconds']:.1f} s (cpu {o['cpu']:.1f}), "
                      f"{omb / o['seconds']:.1f} MB/s, peak RSS {o['rss_mb']:.0f} MB vs {ours['rss_mb']:.0f} MB for "
                      f"{mb:.0f} MB: memory_ratio={ours['rss_mb'] / o['rss_mb']:.2f}; after: {stages.load()}")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return
    try:
        short = rf.write_bag(tmp / "short.mcap", args.seconds, gap=None)
        print(f"before: {stages.load()}", flush=True)
        plain = _run("plain", short, tmp / "unused")
        records = _run("records", short, tmp / "unused")
        ours = _run("ours", short, tmp / "ds-short")
        passes = _run("stages", short, tmp / "unused")
        floor = _run("floor", short, tmp / "ds-short")
        mb = short.stat().st_size / 1e6
        print(f"bag {args.seconds:g} s, {mb:.1f} MB ({floor['chunks']} chunks, {floor['compression']}, "
              f"{floor['inflated_mib']:.1f} MiB inflated); after: {stages.load()}")
        print(f"  {'':<24} {'wall s':>8} {'cpu s':>8}")
        print(f"  {'plain mcap read':<24} {plain['seconds']:8.2f} {plain['cpu']:8.2f}   ({plain['frames']} messages)")
        print(f"  {'mcap record iteration':<24} {records['seconds']:8.2f} {records['cpu']:8.2f}   (no decoding)")
        print(f"  {'import (ours)':<24} {ours['seconds']:8.2f} {ours['cpu']:8.2f}   ({ours['frames']} frames)")
        print(f"ratio={ours['seconds'] / plain['seconds']:.2f} (ours / plain decoded read, wall), "
              f"ratio_cpu={ours['cpu'] / plain['cpu']:.2f}; ratio_records={ours['seconds'] / records['seconds']:.2f} "
              f"(ours / record iteration, wall), ratio_records_cpu={ours['cpu'] / records['cpu']:.2f}")
        print(f"throughput={mb / ours['seconds']:.1f} MB/s of bag (wall; target >= 50), "
              f"{mb / ours['cpu']:.1f} MB/s per CPU second")
        _print_parts(_parts(ours, passes))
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
