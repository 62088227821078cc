"""The goal-babbling comparison on a tiny run: coverage recomputed from the dataset's own Parquet files, the
summary from the per-session values, the forward errors finite and from a balanced test set."""

from __future__ import annotations

import math

import numpy as np


def test_comparison_values_recompute(tmp_path):
    import pyarrow.parquet as pq

    from sensorimotor.experiments.goal_babbling import STRATEGIES, compare

    r = compare(tmp_path / "g", arm="left", duration=6.0, seeds=2, first_seed=7, test_seed=99, jobs=1,
                sizes=(5, 10))
    assert set(r["summary"]) == set(STRATEGIES) and r["seeds"] == [7, 8]
    assert r["test_samples"] % len(STRATEGIES) == 0  # as many from each strategy
    sessions = pq.read_table(tmp_path / "g" / "ds" / "sessions.parquet").to_pylist()
    for st in STRATEGIES:
        for x in r["sessions"][st]:
            row = next(s for s in sessions if s["behaviour"] == st and s["seed"] == x["seed"])
            mk = pq.read_table(next((tmp_path / "g" / "ds" / "markers").glob(f"session={row['session']}/*.parquet")))
            cells = {tuple(math.floor(v / 0.01) for v in m["xyz"]) for m in mk.to_pylist()
                     if m["marker"] == row["effector"] and m["detected"]}
            assert x["voxels_1cm"] == len(cells) and x["detections"] == row["detections"]
            if x["samples"] >= 5 and r["test_samples"]:
                assert math.isfinite(x["error_full_mm"]) and x["error_full_mm"] > 0
            else:
                assert x["error_full_mm"] is None
        vox = [x["voxels_1cm"] for x in r["sessions"][st]]
        assert r["summary"][st]["voxels_1cm"]["mean"] == np.mean(vox)
        assert math.isclose(r["summary"][st]["voxels_1cm"]["std"], np.std(vox, ddof=1))
    assert (tmp_path / "g" / "goal_babbling.json").is_file()
