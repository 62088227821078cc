"""Recording speed against bare physics of the same model, measured in one run.

`record babble` (vision, gaze, MCAP logging) and a bare physics loop of the same model at the same 2 ms
timestep (mj_step, one call of 20 steps per frame, the call the recorder makes) run in alternating rounds
(record, physics, physics, record, ...), so a change in the machine's load hits both alike. Each round times
both the wall clock (`time.perf_counter`) and the process's CPU time (`time.process_time`, which time spent
waiting for a core does not inflate). It prints, from the medians over the rounds: simulated seconds per wall
second of each; `cpu_ratio=X.XX` (recording vs physics in CPU time); and on the last line `ratio=X.XX`, the
wall-clock ratio of the medians, the one the README quotes. Before that it prints detections per second for PR,
RW and IRW over 8 simulated minutes each (thesis Table A.1: 1.04, 4.63, 2.63), for several seeds and their mean
(a random walk's detection rate varies a lot with the seed: it can wander out of view for minutes).

    .venv/bin/python bench/record.py [--seconds 60] [--rounds 7] [--minutes 8] [--seeds 4]
    .venv/bin/python bench/record.py --minutes 0   # the speed ratio alone

Then the same ratio for a robot from a file (`--robot-file`, default the third-party arm of the tests,
`tests/data/low_cost_robot/low_cost_robot.urdf`: scene camera, no gaze), printed as `arm_ratio=X.XX`.

Last, the Nao with geometric vision, with `--camera-rate 5` and with `--vision aruco` side by side: each one's
wall-clock ratio to bare physics (one round each, `--perception-seconds`), and where the time goes: thread CPU
µs per frame in each stage of the frame loop (physics, vision, gaze, behaviour, poses, encoding, writer,
images, loop, and the chunk worker's thread), from one more recording of each with timers around the loop's
calls (`record_stages.py`; the timers' own cost taken off).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from sensorimotor.recorder.world.nao import build_mjcf
from sensorimotor.recorder.world.world import World
from sensorimotor.recorder.loop.session import BabbleConfig, record_session

sys.path.insert(0, str(Path(__file__).resolve().parent))  # record_stages.py, beside this file

THESIS = {"pr": 1.04, "rw": 4.63, "irw": 2.63}


ARM = Path(__file__).resolve().parents[1] / "tests" / "data" / "low_cost_robot" / "low_cost_robot.urdf"


def bare_physics(seconds: float, per_step: bool = False, robot_file: Path | None = None) -> tuple[float, float]:
    """Wall and CPU seconds of mj_step alone for `seconds` simulated, the servos tracking a moving target.

    `per_step`: one Python call per 2 ms step instead of the recorder's one call of 20 steps per frame.
    `robot_file`: the world of that robot (as the recorder builds it) instead of the Nao's.
    """
    if robot_file is None:
        world = World(build_mjcf())
    else:
        from sensorimotor.recorder.behaviours.babbling import BabblingBehaviour
        from sensorimotor.recorder.loop.frame_loop import build_world

        world = build_world(BabblingBehaviour(BabbleConfig(robot_file=str(robot_file))))
    m, d = world.model, world.data
    rng = np.random.default_rng(0)
    frames = int(seconds * 25)
    targets = rng.uniform(world.lower, world.upper, size=(frames // 25 + 1, len(world.lower)))
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(frames):
        d.ctrl[world.actuator] = targets[i // 25]
        if per_step:
            for _ in range(20):
                mujoco.mj_step(m, d)
        else:
            mujoco.mj_step(m, d, nstep=20)
    return time.perf_counter() - t0, time.process_time() - c0


def recording(seconds: float, out: Path, strategy: str = "rw", seed: int = 0,
              robot_file: Path | None = None) -> tuple[float, float, float]:
    """Wall and CPU seconds of recording `seconds` simulated, and detections per simulated second."""
    c0 = time.process_time()
    s = record_session(BabbleConfig(arm="left", strategy=strategy, duration=seconds, seed=seed,
                                    robot_file=str(robot_file) if robot_file else None), out)
    return s.wall_time, time.process_time() - c0, s.detections_per_s


def speed_rounds(seconds: float, rounds: int, out: Path) -> dict[str, list[tuple[float, float]]]:
    """(wall, cpu) seconds per round of each measurement, in alternating order."""
    runs = {
        "record": lambda: recording(seconds, out)[:2],
        "bare": lambda: bare_physics(seconds),
        "per_step": lambda: bare_physics(seconds, per_step=True),
    }
    recording(2.0, out), bare_physics(2.0)  # warm up: imports, caches, the first templates
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in runs}
    order = list(runs)
    for r in range(rounds):
        for k in (order if r % 2 == 0 else order[::-1]):
            times[k].append(runs[k]())
    return times


def arm_rounds(seconds: float, rounds: int, out: Path, robot_file: Path) -> dict[str, list[tuple[float, float]]]:
    """(wall, cpu) seconds per round of recording `robot_file`'s robot and of its bare physics, alternating."""
    runs = {"record": lambda: recording(seconds, out, robot_file=robot_file)[:2],
            "bare": lambda: bare_physics(seconds, robot_file=robot_file)}
    runs["record"](), runs["bare"]()  # warm up
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in runs}
    for r in range(rounds):
        for k in (list(runs) if r % 2 == 0 else list(runs)[::-1]):
            times[k].append(runs[k]())
    return times


def perception(seconds: float, out: Path) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
    """Wall seconds of recording `seconds` simulated: geometric vision, with `--camera-rate 5`, `--vision aruco`;
    and each one's thread CPU µs per frame per stage (`record_stages.STAGES`) from one more, timed, recording."""
    from record_stages import stage_times

    from sensorimotor.recorder.perception.camera import ImageConfig
    from sensorimotor.recorder.loop.frame_loop import record
    from sensorimotor.recorder.perception.vision import VisionConfig

    modes = {"geometric": ({}, None), "camera-rate 5": ({}, ImageConfig(5)),
             "vision aruco": ({"vision": VisionConfig(mode="aruco")}, None)}
    wall, stages = {}, {}
    for name, (kw, images) in modes.items():
        cfg = BabbleConfig(arm="left", strategy="rw", duration=seconds, seed=0, **kw)
        wall[name] = record(cfg, out, images=images).wall_time
    for name, (kw, images) in modes.items():
        cfg = BabbleConfig(arm="left", strategy="rw", duration=seconds, seed=0, **kw)
        stages[name] = stage_times(lambda: record(cfg, out, images=images), round(seconds * cfg.fps))
    return wall, stages


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per speed round")
    ap.add_argument("--rounds", type=int, default=7, help="alternating rounds of recording and bare physics")
    ap.add_argument("--minutes", type=float, default=8.0, help="simulated minutes per strategy for detections "
                                                                "(0: skip the detection rates)")
    ap.add_argument("--seeds", type=int, default=4, help="seeds per strategy for the detection rates")
    ap.add_argument("--robot-file", type=Path, default=ARM, help="a robot from a file, measured after the Nao")
    ap.add_argument("--perception-seconds", type=float, default=20.0,
                    help="simulated seconds of the geometric / --camera-rate 5 / --vision aruco comparison (0: skip)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mcap"
        if args.minutes > 0:
            for strategy in ("pr", "rw", "irw"):
                rates = [recording(args.minutes * 60, out, strategy, seed)[2] for seed in range(args.seeds)]
                each = " ".join(f"{r:.2f}" for r in rates)
                print(f"detections/s {strategy}: mean {np.mean(rates):.2f} (seeds 0-{args.seeds - 1}: {each}; "
                      f"thesis {THESIS[strategy]:.2f}) over {args.minutes:g} min")
        times = speed_rounds(args.seconds, args.rounds, out)
        arm = arm_rounds(args.seconds, args.rounds, out, args.robot_file)
        if args.perception_seconds > 0:
            os.environ.setdefault("MUJOCO_GL", "egl")
            seen, stages = perception(args.perception_seconds, out)
            bare, bare_cpu = bare_physics(args.perception_seconds)
    wall = {k: statistics.median(w for w, _ in v) for k, v in times.items()}
    cpu = {k: statistics.median(c for _, c in v) for k, v in times.items()}
    frames = args.seconds * 25
    load = os.getloadavg()[0]
    print(f"median of {args.rounds} alternating rounds of {args.seconds:g} simulated s (load average {load:.1f}, "
          f"{os.cpu_count()} cores):")
    print(f"record babble: {args.seconds / wall['record']:.1f} sim-s/s, {cpu['record'] / frames * 1e6:.0f} us CPU "
          f"per frame; bare physics: {args.seconds / wall['bare']:.1f} sim-s/s, "
          f"{cpu['bare'] / frames * 1e6:.0f} us CPU per frame")
    print(f"against one mj_step call per 2 ms step: ratio {wall['per_step'] / wall['record']:.2f} (wall), "
          f"{cpu['per_step'] / cpu['record']:.2f} (CPU)")
    pairs = [b[0] / r[0] for r, b in zip(times["record"], times["bare"])]
    print(f"per-round wall ratios: {' '.join(f'{p:.2f}' for p in pairs)}")
    print(f"cpu_ratio={cpu['bare'] / cpu['record']:.2f}")
    print(f"ratio={wall['bare'] / wall['record']:.2f}")
    arm_wall = {k: statistics.median(w for w, _ in v) for k, v in arm.items()}
    print(f"{args.robot_file.name}: record babble {args.seconds / arm_wall['record']:.1f} sim-s/s, bare physics "
          f"{args.seconds / arm_wall['bare']:.1f} sim-s/s")
    print(f"arm_ratio={arm_wall['bare'] / arm_wall['record']:.2f}")
    if args.perception_seconds > 0:
        from record_stages import format_stages

        print(f"perception, one round of {args.perception_seconds:g} simulated s (ratio to bare physics): " + ", ".join(
            f"{k} {args.perception_seconds / w:.1f} sim-s/s ({bare / w:.3f})" for k, w in seen.items()))
        frames_p = args.perception_seconds * 25
        print(f"where the time goes, thread CPU µs per frame (bare physics: {bare_cpu / frames_p * 1e6:.0f} µs CPU "
              f"per frame, the same 20 steps):")
        print(format_stages(stages))


if __name__ == "__main__":
    main()
