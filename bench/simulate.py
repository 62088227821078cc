"""Benchmark: batched internal simulation vs a per-frame loop, and our k-NN index vs scikit-learn's default.

One run, ratios only (DESIGN §10). 45,000 frames = a 30-minute session at 25 fps. Synthetic transitions of a
planar 4-joint arm: S = hand position (3), M = absolute joint targets (4), history 1.

    .venv/bin/python bench/simulate.py [--frames 45000] [--loop-frames 2000]

The per-frame loop is timed on `--loop-frames` frames (it is ~100x slower) and compared per frame.
Prints `name ratio=X.XX` lines.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.neighbors import KNeighborsRegressor

from sensorimotor.datasets.transitions import Transitions
from sensorimotor.training import ModelPair
from sensorimotor.training._knn import knn_predict


def arm_transitions(n: int, seed: int = 0) -> Transitions:
    """S(t) = hand of a 4-link arm at joint targets M(t-1); S(t-1) = hand at the previous targets."""
    rng = np.random.default_rng(seed)
    links = np.array([0.105, 0.056, 0.058, 0.03])

    def hand(q: np.ndarray) -> np.ndarray:
        ang = np.cumsum(q[:, :3], axis=1)
        x = (links[:3] * np.cos(ang)).sum(1)
        y = (links[:3] * np.sin(ang)).sum(1)
        return np.column_stack([x, y, links[3] * np.sin(q[:, 3])])

    q = np.cumsum(rng.uniform(-0.17, 0.17, size=(n + 1, 4)), axis=0)  # random walk, ≤ 10° per step
    s = hand(q) + rng.normal(0, 0.0005, size=(n + 1, 3))
    return Transitions("hand_xyz", "arm_targets", 1, None, s[:-1, None, :], q[1:], s[1:],
                       np.array(["babble-000000000000"] * n), np.arange(1, n + 1, dtype=np.int64))


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=45_000)
    ap.add_argument("--loop-frames", type=int, default=2_000)
    args = ap.parse_args()
    tr = arm_transitions(args.frames)
    n_loop = min(args.loop_frames, args.frames)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        pairs = {
            "knn": ModelPair.fit(tr, backend="knn", params={"n_neighbors": 5}),
            "mlp": ModelPair.fit(tr, backend="mlp", params={"max_iter": 20}, random_state=0),
        }
    print(f"frames={args.frames} loop_frames={n_loop}")
    for name, pair in pairs.items():
        batched = timed(lambda: pair.simulate(tr.state_hist, tr.state_next))
        hist, nxt = tr.state_hist, tr.state_next

        def loop() -> None:
            for i in range(n_loop):
                pair.simulate(hist[i:i + 1], nxt[i:i + 1])

        looped = timed(loop)
        per_batched, per_loop = batched / args.frames, looped / n_loop
        print(f"{name}: batched {batched:.3f} s for {args.frames} frames ({per_batched * 1e6:.2f} us/frame), "
              f"loop {per_loop * 1e6:.1f} us/frame")
        print(f"simulate_batched_vs_loop_{name} ratio={per_loop / per_batched:.2f}")
    # Our index vs scikit-learn's default KNeighborsRegressor (algorithm="auto") on the same scaled queries.
    fwd = pairs["knn"].forward
    Xf, yf = tr.forward_xy()
    Q = fwd.x_scaler_.transform(Xf)
    ours = timed(lambda: knn_predict(fwd._index(), fwd.base_y_, Q, 5, "uniform", -1))
    sk = KNeighborsRegressor(n_neighbors=5).fit(fwd.base_X_, fwd.base_y_)
    theirs = timed(lambda: sk.predict(Q))
    print(f"knn query {Q.shape[0]} x {Q.shape[1]} dims: ckdtree {ours:.3f} s, sklearn default {theirs:.3f} s")
    print(f"knn_index_vs_sklearn_default ratio={theirs / ours:.2f}")


if __name__ == "__main__":
    main()
