"""Benchmark: how fast the CLI answers `--help`, `--version` and every command's `--help` (target < 0.7 s each).

Run: ``.venv/bin/python bench/startup.py [--runs 5]``

Each command line runs `--runs` times as a fresh process of the installed `sensorimotor` script; the bench
prints the median wall time of each beside the median of bare ``python -c pass`` (the interpreter's own
start-up, measured in the same run) and their ratio, and the median CPU time the process spent (on a loaded
machine the wall time also counts the wait for a core; the CPU time shows what the CLI itself costs). Then it starts ``record babble`` and reports how soon
its output file exists (what a SIGKILL in the first second leaves), kills it with SIGKILL and says whether
the killed file's session metadata can still be read.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 0.7


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _median_s(argv: list[str], runs: int) -> tuple[float, float]:
    """Median wall time and median CPU time (user + system of the child) of `runs` runs of `argv`.

    The CPU time is what the process itself spent: on a loaded machine the wall time also holds the time it
    waited for a core, the CPU time much less so."""
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)  # warm the file cache
    walls, cpus = [], []
    for _ in range(runs):
        t, c = time.perf_counter(), _children_cpu_s()
        subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        walls.append(time.perf_counter() - t)
        cpus.append(_children_cpu_s() - c)
    return statistics.median(walls), statistics.median(cpus)


def _command_lines() -> list[list[str]]:
    """`--help`, `--version`, and `--help` of every group and command of the CLI."""
    import typer

    from sensorimotor.cli import app

    lines = [["--help"], ["--version"]]

    def walk(group: object, prefix: list[str]) -> None:
        for name, cmd in sorted(group.commands.items()):  # type: ignore[attr-defined]
            lines.append([*prefix, name, "--help"])
            if getattr(cmd, "commands", None):
                walk(cmd, [*prefix, name])

    walk(typer.main.get_command(app), [])
    return lines


def _time_to_file(cli: str, folder: Path) -> tuple[float, bool]:
    """Seconds from launching `record babble` to its output file holding bytes; then SIGKILL it and check
    that `inspect` still reads the session metadata of what it left."""
    out = folder / "killed.mcap"
    out.unlink(missing_ok=True)
    t = time.perf_counter()
    proc = subprocess.Popen([cli, "record", "babble", "--duration", "10m", "-q", "-o", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        while not (out.exists() and out.stat().st_size > 0):
            if proc.poll() is not None:
                raise RuntimeError("record babble ended before writing its file")
            time.sleep(0.002)
        elapsed = time.perf_counter() - t
        time.sleep(0.05)  # let it finish writing the header it started
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    res = subprocess.run([cli, "inspect", str(out), "--json"], capture_output=True, text=True)
    readable = bool(res.stdout) and bool(json.loads(res.stdout).get("session"))
    return elapsed, readable


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per command line (the median is printed)")
    args = parser.parse_args()
    cli = str(Path(sys.executable).with_name("sensorimotor"))
    baseline, baseline_cpu = _median_s([sys.executable, "-c", "pass"], args.runs)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"python -c pass: median {baseline:.3f} s wall, {baseline_cpu:.3f} s CPU over {args.runs} runs")
    worst, worst_cpu = 0.0, 0.0
    for line in _command_lines():
        median, cpu = _median_s([cli, *line], args.runs)
        worst, worst_cpu = max(worst, median), max(worst_cpu, cpu)
        print(f"sensorimotor {' '.join(line):<34} median {median:.3f} s wall  ratio {median / baseline:5.1f}"
              f"  {cpu:.3f} s CPU")
    print(f"slowest median {worst:.3f} s wall (target < {TARGET_S} s): {'ok' if worst < TARGET_S else 'TOO SLOW'}; "
          f"ratio to python -c pass {worst / baseline:.1f}; slowest CPU {worst_cpu:.3f} s "
          f"(python -c pass {baseline_cpu:.3f} s)")
    with tempfile.TemporaryDirectory() as tmp:
        results = [_time_to_file(cli, Path(tmp)) for _ in range(args.runs)]
    ttf = statistics.median(r[0] for r in results)
    print(f"record babble: output file exists after {ttf:.3f} s (median); after SIGKILL, session metadata "
          f"readable in {sum(r[1] for r in results)}/{len(results)} files")


if __name__ == "__main__":
    main()
