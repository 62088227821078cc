"""Benchmark: our MCAP -> Parquet converter vs a naive baseline, and peak memory vs session length.

Run: ``.venv/bin/python bench/convert.py [--minutes 30] [--short 10] [--long 60] [--source F] [--no-memory]``

1. Records a 30-minute RW babbling session (simulated time; or takes `--source`), converts it with
   `sensorimotor convert`, with a naive baseline (mcap `iter_decoded_messages` of every topic, one Python dict
   per message, a pandas DataFrame per topic, Parquet) and with a hand-tuned Python reader, each in its own
   subprocess, and prints ``ratio=X.XX`` (naive / ours; target >= 15) and ``ratio_handwritten`` (target >= 3),
   wall and CPU time (the CPU time is steadier on a shared machine). Then ours by stage (read, decompress,
   decode, compute, write) and the machine's floor: a plain zstd decompression of the same chunks and a pyarrow
   write of the same rows, and ``floor_ratio`` (ours / floor).
2. Records a 10- and a 60-minute session and converts each in a fresh subprocess, printing the peak RSS
   of each (``ru_maxrss``) and their ratio ``memory_ratio=X.XX`` (target < 1.5: streaming).

Everything is written to a temp folder that is deleted at the end. pandas is needed by the baseline
only: if it is missing, the bench installs it into this venv with pip and says so.
"""

from __future__ import annotations

import argparse
import importlib.util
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


def _child_ours(src: str, out: str) -> dict:
    """Our convert, with the time spent inside pyarrow's Parquet writer (the write stage) measured apart."""
    from sensorimotor.datasets import ConvertConfig, convert

    with stages.parquet_write_timer() as spent:
        t0 = _clock()
        report = convert(ConvertConfig((Path(src),), Path(out)))
        wall, cpu = _since(t0)
    return {"seconds": wall, "cpu": cpu, "write": spent[0], "write_cpu": spent[1], "frames": report.files[0].frames}


def _child_stages(src: str, out: str) -> dict:
    """Cumulative passes over the file: read it; walk it as the converter does (inflate + CRC + the records located
    from the message indexes, nothing decoded); walk and decode what the converter decodes (the bulk decoder on,
    bulk segments as `ingest` takes them). Each stage's time is its pass less the one before."""
    from sensorimotor.datasets import fast_decode
    from sensorimotor.datasets.ingest import DECODED_TOPICS
    from sensorimotor.recorder.log.log_reader import SessionReader

    times = {}
    t0 = _clock()
    with open(src, "rb") as f:
        while f.read(1 << 20):
            pass
    times["read"] = _since(t0)
    t0 = _clock()
    SessionReader(src, bulk=fast_decode.bulk_decoder).read_all()  # the converter's walk, nothing to decode
    times["walk"] = _since(t0)
    t0 = _clock()
    reader = SessionReader(src, decode=DECODED_TOPICS, bulk=fast_decode.bulk_decoder)
    reader.bulk_segments = True  # as ingest reads
    n = sum(1 for _ in reader.messages())
    times["decode"] = _since(t0)
    return {"stages": times, "messages": n}


def _to_dict(msg: object) -> dict:
    """A protobuf message as nested dicts/lists (its set fields), the generic way."""
    out = {}
    for field, value in msg.ListFields():  # type: ignore[attr-defined]
        if field.message_type is not None:
            repeated = field.is_repeated
            out[field.name] = [_to_dict(v) for v in value] if repeated else _to_dict(value)
        else:
            out[field.name] = list(value) if field.is_repeated else value
    return out


def _child_naive(src: str, out: str) -> dict:
    """The script people write first: decode everything, one dict per message, a DataFrame per topic."""
    import pandas as pd
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory
    from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

    t = time.perf_counter()
    c = time.process_time()
    rows: dict[str, list[dict]] = {}
    with open(src, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), Ros2DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages():
            if hasattr(msg, "DESCRIPTOR"):
                row = _to_dict(msg)
            else:  # the ROS 2 URDF string
                row = {"data": msg.data}
            row["log_time"] = message.log_time
            rows.setdefault(channel.topic, []).append(row)
    Path(out).mkdir(parents=True)
    for i, (topic, items) in enumerate(sorted(rows.items())):
        pd.DataFrame(items).to_parquet(Path(out) / f"{i}.parquet")
    return {"seconds": time.perf_counter() - t, "cpu": time.process_time() - c,
            "frames": len(rows.get("/robot/joint_states", []))}


def _child_handwritten(src: str, out: str) -> dict:
    """A tuned baseline: the same reader, but only the needed fields pulled out by hand (no generic dicts)."""
    import pandas as pd
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    t = time.perf_counter()
    c = time.process_time()
    joints: list[dict] = []
    markers: list[dict] = []
    wanted = ["/robot/joint_states", "/robot/joint_command", "/vision/markers"]
    with open(src, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages(topics=wanted, log_time_order=False):
            if channel.topic == "/vision/markers":
                for m in msg.markers:
                    markers.append({"t": message.log_time, "frame": msg.frame, "marker": m.id,
                                    "detected": m.detected, "x": m.x, "y": m.y, "z": m.z})
            else:
                joints.append({"topic": channel.topic, "t": message.log_time,
                               "position": [j.position for j in msg.joints],
                               "velocity": [j.velocity for j in msg.joints],
                               "effort": [j.effort for j in msg.joints]})
    Path(out).mkdir(parents=True)
    pd.DataFrame(joints).to_parquet(Path(out) / "joints.parquet")
    pd.DataFrame(markers).to_parquet(Path(out) / "markers.parquet")
    frames = sum(1 for r in joints if r["topic"] == "/robot/joint_states")
    return {"seconds": time.perf_counter() - t, "cpu": time.process_time() - c, "frames": frames}


def _run_child(kind: str, src: Path, out: Path) -> dict:
    """Run one conversion in a fresh interpreter; returns its time, frames and peak RSS (MiB)."""
    res = subprocess.run([sys.executable, __file__, "--child", kind, str(src), str(out)],
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def _record(path: Path, minutes: float, seed: int) -> None:
    from sensorimotor.recorder.loop.session import BabbleConfig, record_session

    t = time.perf_counter()
    summary = record_session(BabbleConfig(arm="left", strategy="rw", duration=minutes * 60, seed=seed), path)
    print(f"recorded {minutes:g} min: {summary.frames} frames, {summary.size / 2**20:.1f} MiB in "
          f"{time.perf_counter() - t:.1f} s", flush=True)


def _row(name: str, r: dict) -> str:
    return f"  {name:<12} {r['seconds']:8.2f} {r['cpu']:8.2f}"


def _speed(src: Path, tmp: Path, minutes: float) -> None:
    """Ours, the naive and the hand-tuned baselines, ours by stage, and the machine's floor."""
    print(f"before: {stages.load()}", flush=True)
    ours = _run_child("ours", src, tmp / "ours")
    naive = _run_child("naive", src, tmp / "naive")
    hand = _run_child("handwritten", src, tmp / "handwritten")
    passes = _run_child("stages", src, tmp / "unused")["stages"]
    floor = _run_child("floor", src, tmp / "ours")
    assert ours["frames"] == naive["frames"] == hand["frames"], (ours, naive, hand)
    mib = src.stat().st_size / 2**20
    print(f"{minutes:g}-minute session, {ours['frames']} frames, {mib:.1f} MiB of log "
          f"({floor['chunks']} chunks, {floor['inflated_mib']:.0f} MiB inflated); after: {stages.load()}")
    print(f"  {'':<12} {'wall s':>8} {'cpu s':>8}")
    for name, r in (("ours", ours), ("naive", naive), ("hand-tuned", hand)):
        print(_row(name, r))
    print(f"ours: {ours['frames'] / ours['seconds']:.0f} frames/s, {mib / ours['seconds']:.1f} MiB/s of log (wall)")
    print(f"ratio={naive['seconds'] / ours['seconds']:.2f} (naive / ours, wall; target >= 15), "
          f"ratio_cpu={naive['cpu'] / ours['cpu']:.2f}")
    print(f"ratio_handwritten={hand['seconds'] / ours['seconds']:.2f} (hand-tuned reader / ours, wall; target >= 3), "
          f"ratio_handwritten_cpu={hand['cpu'] / ours['cpu']:.2f}")
    read, walk, decode = passes["read"], passes["walk"], passes["decode"]
    parts = {"read": read, "decompress": [walk[i] - read[i] for i in (0, 1)],
             "decode": [decode[i] - walk[i] for i in (0, 1)],
             "write": [ours["write"], ours["write_cpu"]]}
    parts["compute"] = [(ours["seconds"], ours["cpu"])[i] - decode[i] - parts["write"][i] for i in (0, 1)]
    print("ours by stage, wall / cpu s (decompress: inflate, CRC and the record walk; compute: frames, columns, "
          "stats, hashing, commit):")
    print("  " + ", ".join(f"{k} {v[0]:.2f} / {v[1]:.2f}" for k, v in parts.items()))
    total = [floor["zstd"][i] + floor["write"][i] for i in (0, 1)]
    print(f"floor of this machine, wall / cpu s: zstd decompression of the chunks {floor['zstd'][0]:.2f} / "
          f"{floor['zstd'][1]:.2f}, pyarrow write of the same {floor['rows']} rows {floor['write'][0]:.2f} / "
          f"{floor['write'][1]:.2f}; total {total[0]:.2f} / {total[1]:.2f}")
    print(f"floor_ratio={ours['seconds'] / total[0]:.2f} (ours / floor, wall), "
          f"floor_ratio_cpu={ours['cpu'] / total[1]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0, help="session length for the speed ratio")
    parser.add_argument("--short", type=float, default=10.0, help="short session for the memory ratio")
    parser.add_argument("--long", type=float, default=60.0, help="long session for the memory ratio")
    parser.add_argument("--source", type=Path, help="an existing recording for the speed ratio (not recorded)")
    parser.add_argument("--no-memory", action="store_true", help="skip the memory ratio")
    parser.add_argument("--child", nargs=3, metavar=("KIND", "SRC", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        kind, src, out = args.child
        result = {"ours": _child_ours, "naive": _child_naive, "handwritten": _child_handwritten,
                  "stages": _child_stages, "floor": stages.floor}[kind](src, out)
        result["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
        print(json.dumps(result))
        return

    if importlib.util.find_spec("pandas") is None:
        print("pandas is missing (the naive baseline needs it): installing it into this venv with pip", flush=True)
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "pandas"], check=True)

    tmp = Path(tempfile.mkdtemp(prefix="sensorimotor-bench-"))
    try:
        src = args.source
        if src is None:
            src = tmp / "speed.mcap"
            _record(src, args.minutes, seed=0)
        _speed(src, tmp, args.minutes)
        if args.no_memory:
            return
        peaks = {}
        for minutes in (args.short, args.long):
            path = tmp / f"mem-{minutes:g}.mcap"
            _record(path, minutes, seed=1)
            peaks[minutes] = _run_child("ours", path, tmp / f"mem-{minutes:g}")
            path.unlink()
            print(f"{minutes:g}-minute session: {peaks[minutes]['frames']} frames, peak RSS "
                  f"{peaks[minutes]['peak_mib']:.0f} MiB, {peaks[minutes]['seconds']:.2f} s", flush=True)
        print(f"memory_ratio={peaks[args.long]['peak_mib'] / peaks[args.short]['peak_mib']:.2f} "
              f"({args.long:g} min vs {args.short:g} min)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
