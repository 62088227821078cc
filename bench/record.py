"""Recording speed against bare physics of the same model, measured in one run.

`record babble` (vision, gaze, MCAP logging) and a bare physics loop run in alternating rounds (record, physics,
physics, record, ...), so a change in the machine's load hits both alike. The bare loop runs the same physics step
for step: one recording, untimed, keeps its state before the first step and the `ctrl` of every frame; the bare
loop compiles the same world (inside its timer, as the recorder does), sets that state and replays those
controls, one mj_step call of 20 steps per frame (the call the recorder makes), and checks that it ends in the
recording's joint positions bit for bit (same model, same steps, same contacts: nothing but the control update
around the physics). Each round times
both the wall clock (`time.perf_counter`) and the process's CPU time (`time.process_time`, which time spent
waiting for a core does not inflate). It prints, from the medians over the rounds: simulated seconds per wall
second of each; `thread_ratio=X.XX` (physics vs the recording's own thread, in CPU time: what the wall ratio
becomes when the chunk worker's thread has a core of its own, as on an idle 2-core machine); `cpu_ratio=X.XX`
(recording, both its threads, vs physics in CPU time); and on the last line `ratio=X.XX`, the
wall-clock ratio of the medians, the one the README quotes. Before that it prints detections per second for PR,
RW and IRW over 8 simulated minutes each (thesis Table A.1: 1.04, 4.63, 2.63), for several seeds and their mean
(a random walk's detection rate varies a lot with the seed: it can wander out of view for minutes).

    .venv/bin/python bench/record.py [--seconds 60] [--rounds 7] [--minutes 8] [--seeds 4]
    .venv/bin/python bench/record.py --minutes 0   # the speed ratio alone
    .venv/bin/python bench/record.py --pairs 3 --seconds 120   # two recordings at once, thread or not

Then the same ratio for a robot from a file (`--robot-file`, default the third-party arm of the tests,
`tests/data/low_cost_robot/low_cost_robot.urdf`: scene camera, no gaze), printed as `arm_ratio=X.XX`.

`--pairs N` instead of all that: N rounds of two recordings at once in two processes (as `experiment run all --jobs 2` has
them), with the chunk worker's thread and without it (`SENSORIMOTOR_WORKERS=2`, set by the parallel engine in its
workers: the rule in `chunk_worker.use_thread`); prints the pair's wall and both processes' CPU per mode and
``pair_wall_ratio`` / ``pair_cpu_ratio`` (with the thread / without it; the bytes are the same either way).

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
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from sensorimotor.recorder.loop.session import BabbleConfig, record_session

sys.path.insert(0, str(Path(__file__).resolve().parent))  # record_stages.py, beside this file

THESIS = {"pr": 1.04, "rw": 4.63, "irw": 2.63}


ARM = Path(__file__).resolve().parents[1] / "tests" / "data" / "low_cost_robot" / "low_cost_robot.urdf"


@dataclass
class Controls:
    """What a recording fed its physics: the config, the state before its first step and the `ctrl` of each
    frame (frames, nu), and the joint positions it ended in (to check that a replay ran the same physics)."""

    cfg: BabbleConfig
    state: np.ndarray
    ctrl: np.ndarray
    qpos: np.ndarray


def controls(seconds: float, out: Path, strategy: str = "rw", seed: int = 0,
             robot_file: Path | None = None) -> Controls:
    """Record a session (untimed) and keep its physics inputs: the bare loop replays them."""
    cfg = BabbleConfig(arm="left", strategy=strategy, duration=seconds, seed=seed,
                       robot_file=str(robot_file) if robot_file else None)
    states: list[np.ndarray] = []
    ctrl: list[np.ndarray] = []
    last: list = []
    step = mujoco.mj_step

    def capture(m, d, nstep=1):  # the frame loop calls mujoco.mj_step(m, d, nstep=20) once per frame
        if nstep != 20:
            raise RuntimeError(f"expected one mj_step call of 20 steps per frame, got nstep={nstep}")
        if not states:
            states.append(_state(m, d))
        ctrl.append(np.array(d.ctrl))
        step(m, d, nstep)
        last[:] = [np.array(d.qpos)]

    mujoco.mj_step = capture
    try:
        record_session(cfg, out)
    finally:
        mujoco.mj_step = step
    return Controls(cfg, states[0], np.array(ctrl), last[0])


def _state(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    return state


def bare_physics(c: Controls, per_step: bool = False) -> tuple[float, float, bool]:
    """Wall and CPU seconds of bare physics replaying recording `c`, and whether it ended in the same state.

    The same model (the world the recorder builds for `c.cfg`, compiled inside the timer as the recorder does),
    the same state at the first step, the same `ctrl` every frame, one `mj_step` call of 20 steps per frame:
    the same physics step for step, with nothing but the control update around it. `per_step`: one Python call
    per 2 ms step instead.
    """
    from sensorimotor.recorder.behaviours.babbling import BabblingBehaviour
    from sensorimotor.recorder.loop.frame_loop import build_world

    t0, c0 = time.perf_counter(), time.process_time()
    world = build_world(BabblingBehaviour(c.cfg))
    m, d = world.model, world.data
    m.opt.timestep = c.cfg.timestep
    mujoco.mj_setState(m, d, c.state, mujoco.mjtState.mjSTATE_INTEGRATION)
    ctrl = d.ctrl
    for row in c.ctrl:
        ctrl[:] = row
        if per_step:
            for _ in range(20):
                mujoco.mj_step(m, d)
        else:
            mujoco.mj_step(m, d, nstep=20)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return wall, cpu, bool(np.array_equal(d.qpos, c.qpos))


def recording(seconds: float, out: Path, strategy: str = "rw", seed: int = 0,
              robot_file: Path | None = None) -> tuple[float, float, float, float]:
    """Wall, CPU (the process's) and the recording thread's CPU seconds of recording `seconds` simulated, and
    detections per simulated second."""
    c0, t0 = time.process_time(), time.thread_time()
    s = record_session(BabbleConfig(arm="left", strategy=strategy, duration=seconds, seed=seed,
                                    robot_file=str(robot_file) if robot_file else None), out)
    return s.wall_time, time.process_time() - c0, time.thread_time() - t0, s.detections_per_s


def _rounds(runs: dict, rounds: int) -> dict[str, list[tuple[float, float, float]]]:
    """(wall, cpu, thread cpu) seconds per round of each of `runs`, in alternating order (forward, backward, ...)."""
    times: dict[str, list[tuple[float, float, float]]] = {k: [] for k in runs}
    order = list(runs)
    for r in range(rounds):
        for k in (order if r % 2 == 0 else order[::-1]):
            times[k].append(runs[k]())
    return times


def _replay(c: Controls, per_step: bool = False) -> tuple[float, float, float]:
    wall, cpu, same = bare_physics(c, per_step)
    if not same:  # the comparison would be of different physics
        raise RuntimeError("the bare replay did not reproduce the recording's joint positions")
    return wall, cpu, cpu  # (one thread)


def speed_rounds(seconds: float, rounds: int, out: Path) -> dict[str, list[tuple[float, float, float]]]:
    """(wall, cpu) seconds per round of recording and of bare physics replaying its controls, alternating."""
    recording(2.0, out)  # warm up: imports, caches
    c = controls(seconds, out)
    runs = {"record": lambda: recording(seconds, out)[:3], "bare": lambda: _replay(c),
            "per_step": lambda: _replay(c, per_step=True)}
    return _rounds(runs, rounds)


def arm_rounds(seconds: float, rounds: int, out: Path, robot_file: Path) -> dict[str, list[tuple[float, float, float]]]:
    """(wall, cpu) seconds per round of recording `robot_file`'s robot and of its bare physics, alternating."""
    c = controls(seconds, out, robot_file=robot_file)  # (also the warm-up)
    runs = {"record": lambda: recording(seconds, out, robot_file=robot_file)[:3], "bare": lambda: _replay(c)}
    return _rounds(runs, rounds)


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


def _child_record(seconds: float, seed: int, out: str) -> None:
    """One recording in this process (a `--pairs` child): prints its wall, CPU and recording thread's CPU."""
    import json

    recording(1.0, Path(out))  # warm up: imports, caches
    wall, cpu, thread, _ = recording(seconds, Path(out), seed=seed)
    print(json.dumps({"wall": wall, "cpu": cpu, "thread": thread}))


def pair_rounds(seconds: float, rounds: int, tmp: Path) -> dict[str, list[tuple[float, float]]]:
    """Two recordings at once, in two processes, with the chunk worker's thread (`SENSORIMOTOR_WORKERS` unset)
    and without it (`SENSORIMOTOR_WORKERS=2`, as the parallel engine sets it in its 2 workers), alternating:
    per round and mode, (wall of the slower one, CPU of both) seconds, the set-up left out."""
    import json
    import subprocess

    out: dict[str, list[tuple[float, float]]] = {"thread": [], "inline": []}
    for r in range(rounds):
        for mode in (("thread", "inline") if r % 2 == 0 else ("inline", "thread")):
            env = {k: v for k, v in os.environ.items() if k != "SENSORIMOTOR_WORKERS"}
            if mode == "inline":
                env["SENSORIMOTOR_WORKERS"] = "2"
            procs = [subprocess.Popen([sys.executable, __file__, "--child-record", str(seconds), str(seed),
                                       str(tmp / f"pair-{seed}.mcap")], stdout=subprocess.PIPE, text=True, env=env)
                     for seed in (0, 1)]
            res = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
            if any(p.returncode for p in procs):
                raise RuntimeError("a --pairs child failed")
            out[mode].append((max(x["wall"] for x in res), sum(x["cpu"] for x in res)))
    return out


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
    ap.add_argument("--pairs", type=int, default=0, help="rounds of two recordings at once (2 processes) with "
                    "and without the chunk worker's thread (0: skip)")
    ap.add_argument("--child-record", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child_record:
        _child_record(float(args.child_record[0]), int(args.child_record[1]), args.child_record[2])
        return
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mcap"
        if args.pairs:
            load0 = os.getloadavg()[0]
            pairs = pair_rounds(args.seconds, args.pairs, Path(tmp))
            for mode, v in pairs.items():
                print(f"two recordings at once, chunk worker {mode:6s} (load {load0:.1f} -> {os.getloadavg()[0]:.1f}): "
                      f"wall of the pair {' '.join(f'{w:.2f}' for w, _ in v)} s (median "
                      f"{statistics.median(w for w, _ in v):.2f}), CPU of both {' '.join(f'{c:.2f}' for _, c in v)} s "
                      f"(median {statistics.median(c for _, c in v):.2f})")
            t, i = ({k: statistics.median(x[j] for x in v) for k, v in pairs.items()} for j in (0, 1))
            print(f"pair_wall_ratio={t['thread'] / t['inline']:.2f} pair_cpu_ratio={i['thread'] / i['inline']:.2f} "
                  "(with the thread / without it)")
            return
        if args.minutes > 0:
            for strategy in ("pr", "rw", "irw"):
                rates = [recording(args.minutes * 60, out, strategy, seed)[3] for seed in range(args.seeds)]
                each = " ".join(f"{r:.2f}" for r in rates)
                print(f"detections/s {strategy}: mean {np.mean(rates):.2f} (seeds 0-{args.seeds - 1}: {each}; "
                      f"thesis {THESIS[strategy]:.2f}) over {args.minutes:g} min")
        times = speed_rounds(args.seconds, args.rounds, out)
        arm = arm_rounds(args.seconds, args.rounds, out, args.robot_file)
        if args.perception_seconds > 0:
            os.environ.setdefault("MUJOCO_GL", "egl")
            seen, stages = perception(args.perception_seconds, out)
            bare, bare_cpu, _ = _replay(controls(args.perception_seconds, out))
    wall = {k: statistics.median(w for w, _, _ in v) for k, v in times.items()}
    cpu = {k: statistics.median(c for _, c, _ in v) for k, v in times.items()}
    thread = {k: statistics.median(t for _, _, t in v) for k, v in times.items()}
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
    print(f"recording thread alone: {thread['record'] / frames * 1e6:.0f} us CPU per frame (the chunk worker's "
          f"thread: {(cpu['record'] - thread['record']) / frames * 1e6:.0f})")
    print(f"thread_ratio={thread['bare'] / thread['record']:.2f}")
    print(f"cpu_ratio={cpu['bare'] / cpu['record']:.2f}")
    print(f"ratio={wall['bare'] / wall['record']:.2f}")
    arm_wall = {k: statistics.median(w for w, _, _ in v) for k, v in arm.items()}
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
