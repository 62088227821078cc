"""Recording speed against bare physics of the same model, in one run.

Prints simulated seconds per wall second of (a) `record babble` with vision, gaze and MCAP logging,
(b) a bare physics loop of the same model at the same 2 ms timestep (mj_step, 20 steps per frame, the
same call the recorder makes), their ratio as `ratio=X.XX` on the last line, and detections per second
for PR, RW and IRW over 8 simulated minutes each (thesis Table A.1: 1.04, 4.63, 2.63), for several seeds and
their mean (a random walk's detection rate varies a lot with the seed: it can wander out of view for minutes).

    .venv/bin/python bench/record.py [--seconds 120] [--minutes 8]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from sensorimotor.recorder.model import NaoWorld, build_mjcf
from sensorimotor.recorder.session import BabbleConfig, record_session

THESIS = {"pr": 1.04, "rw": 4.63, "irw": 2.63}


def bare_physics(seconds: float, per_step: bool = False) -> float:
    """Simulated s per wall s of mj_step alone, with the servos tracking a moving target.

    `per_step`: one Python call per 2 ms step instead of the recorder's one call of 20 steps per frame.
    """
    world = NaoWorld(build_mjcf())
    m, d = world.model, world.data
    rng = np.random.default_rng(0)
    frames = int(seconds * 25)
    targets = rng.uniform(world.lower, world.upper, size=(frames // 25 + 1, len(world.lower)))
    t0 = time.perf_counter()
    for i in range(frames):
        d.ctrl[world.actuator] = targets[i // 25]
        if per_step:
            for _ in range(20):
                mujoco.mj_step(m, d)
        else:
            mujoco.mj_step(m, d, nstep=20)
    return seconds / (time.perf_counter() - t0)


def recording(seconds: float, out: Path, strategy: str = "rw", seed: int = 0) -> tuple[float, float]:
    s = record_session(BabbleConfig(arm="left", strategy=strategy, duration=seconds, seed=seed), out)
    return s.duration / s.wall_time, s.detections_per_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=120.0, help="simulated seconds for the speed ratio")
    ap.add_argument("--minutes", type=float, default=8.0, help="simulated minutes per strategy for detections")
    ap.add_argument("--seeds", type=int, default=4, help="seeds per strategy for the detection rates")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mcap"
        for strategy in ("pr", "rw", "irw"):
            rates = [recording(args.minutes * 60, out, strategy, seed)[1] for seed in range(args.seeds)]
            each = " ".join(f"{r:.2f}" for r in rates)
            print(f"detections/s {strategy}: mean {np.mean(rates):.2f} (seeds 0-{args.seeds - 1}: {each}; "
                  f"thesis {THESIS[strategy]:.2f}) over {args.minutes:g} min")
        rec = max(recording(args.seconds, out)[0] for _ in range(2))
        bare = max(bare_physics(args.seconds) for _ in range(2))
        per_step = max(bare_physics(args.seconds, per_step=True) for _ in range(2))
    print(f"record babble: {rec:.1f} sim-s/s; bare physics: {bare:.1f} sim-s/s (one mj_step call per 2 ms step: "
          f"{per_step:.1f} sim-s/s, ratio {rec / per_step:.2f})")
    print(f"ratio={rec / bare:.2f}")


if __name__ == "__main__":
    main()
