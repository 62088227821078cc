"""A pair's predicted hand positions projected into the camera image: the .rrd read back holds, under the camera
entity beside its images, the 2D points an independent projection gives (camera pose composed from the logged
/tf transforms and the camera's fixed place on the head, then the pinhole of the calibration)."""

from __future__ import annotations

import os

import numpy as np

from sensorimotor.datasets import ConvertConfig, convert, open_dataset
from sensorimotor.recorder.loop.frame_loop import record
from sensorimotor.recorder.loop.session import BabbleConfig
from sensorimotor.recorder.perception.camera import ImageConfig
from sensorimotor.replay.recording import ReplayConfig, replay
from sensorimotor.replay.sources import load_mcap

os.environ.setdefault("MUJOCO_GL", "egl")
CAMERA = "/world/torso/HeadYawLink/Head/bottom_camera"


def _rot(q_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = q_xyzw
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_predictions_are_drawn_on_the_image(tmp_path, rrd):
    import mujoco

    from sensorimotor.training import ModelPair, save_pair

    path = tmp_path / "cam.mcap"
    record(BabbleConfig(arm="left", strategy="rw", duration=6.0, seed=2), path, images=ImageConfig(5))
    convert(ConvertConfig((path,), tmp_path / "ds"))
    tr = open_dataset(tmp_path / "ds").transitions(state="hand_xyz", motor="arm_targets", history=1)
    pair = ModelPair.fit(tr, backend="knn", params={"n_neighbors": 3}, name="targets")
    model_dir = save_pair(pair, tmp_path / "pair")
    out = tmp_path / "a.rrd"
    replay(ReplayConfig(path, models=(model_dir,), out=out))
    assert f"{CAMERA}/image" in rrd.entity_paths(out)
    frame, pts = rrd.column(out, f"{CAMERA}/overlays/targets", "Points2D:positions")
    drawn = {f: np.asarray(p, float).reshape(-1, 2) for f, p in zip(frame.tolist(), pts)}
    assert sum(len(p) for p in drawn.values()) >= 10

    # the oracle: torso -> HeadYawLink -> Head from /tf, then the camera's fixed pose in the Head body
    data = load_mcap(path)
    m = mujoco.MjModel.from_xml_string(data.mjcf)
    cam_local = (m.cam_pos[0].copy(), m.cam_quat[0].copy())  # wxyz
    chain = [data.bodies.index(("torso", "HeadYawLink")), data.bodies.index(("HeadYawLink", "Head"))]
    k = data.intrinsics
    sim = pair.simulate(tr.state_hist, tr.state_next)
    checked = 0
    for f, p_pred in zip(tr.frame.astype(int).tolist(), sim.predicted[:, :3]):
        row = int(np.searchsorted(data.frame, f))
        pos, rot = np.zeros(3), np.eye(3)
        torso = data.bodies.index(("world", "torso")) if ("world", "torso") in data.bodies else None
        links = ([torso] if torso is not None else []) + chain
        for b in links:
            pos = pos + rot @ data.body_trans[row, b]
            rot = rot @ _rot(data.body_quat[row, b])
        w, x, y, z = cam_local[1]
        cpos, crot = pos + rot @ cam_local[0], rot @ _rot(np.array([x, y, z, w]))
        pc = crot.T @ (p_pred - cpos)
        depth = -pc[2]
        u, v = k["cx"] + k["fx"] * pc[0] / depth, k["cy"] - k["fy"] * pc[1] / depth
        inside = depth > 0 and 0 <= u < k["width"] and 0 <= v < k["height"]
        got = drawn.get(f, np.zeros((0, 2)))
        if inside:
            np.testing.assert_allclose(got, [[u, v]], atol=0.05)
            checked += 1
        else:
            assert len(got) == 0
    assert checked >= 10
