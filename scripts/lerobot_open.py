#!/usr/bin/env python3
"""Open an `export-lerobot` folder with LeRobot's own reader (`lerobot.datasets.lerobot_dataset.LeRobotDataset`)
and print what it reads as one JSON object: counts, fps, features, camera keys and, for the asked rows, the
state vector and the image (shape, dtype, mean), so a caller in another environment can compare them with the
dataset it exported. Run it with the Python of an environment where `lerobot` is installed
(`make test-lerobot` makes `.venv-lerobot`); it imports nothing of this project.

    .venv-lerobot/bin/python scripts/lerobot_open.py OUT [--rows 0,10,99]
"""

from __future__ import annotations

import argparse
import json
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root")
    ap.add_argument("--rows", default="0")
    a = ap.parse_args()
    t0 = time.perf_counter()
    import lerobot
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    t1 = time.perf_counter()
    ds = LeRobotDataset("local/sensorimotor", root=a.root)
    t2 = time.perf_counter()
    rows = {}
    for i in (int(r) for r in a.rows.split(",")):
        item = ds[i]
        row = {"episode_index": int(item["episode_index"]), "frame_index": int(item["frame_index"]),
               "timestamp": float(item["timestamp"]), "state": item["observation.state"].tolist(),
               "action": item["action"].tolist(), "task": item.get("task")}
        for key in ds.meta.camera_keys:
            img = item[key]
            if img is None:  # a frame of a session without images (the export writes null)
                row[key] = None
                continue
            row[key] = {"shape": list(img.shape), "dtype": str(img.dtype), "mean": float(img.float().mean()),
                        "max": float(img.max())}
        rows[str(i)] = row
    print(json.dumps({"lerobot": lerobot.__version__, "len": len(ds), "episodes": ds.num_episodes, "fps": ds.fps,
                      "features": sorted(ds.features), "camera_keys": list(ds.meta.camera_keys),
                      "image_keys": list(ds.meta.image_keys), "rows": rows,
                      "seconds": {"import": round(t1 - t0, 2), "open": round(t2 - t1, 2)}}))


if __name__ == "__main__":
    main()
