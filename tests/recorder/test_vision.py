"""Each condition of geometric marker detection, including an occluder between camera and marker."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sensorimotor.recorder.world.nao import build_mjcf
from sensorimotor.recorder.world.world import World
from sensorimotor.recorder.perception.vision import Camera, VisionConfig

# Left arm forward and a little down, head looking at it: the hand marker is in view and faces the camera.
VISIBLE = np.array([0.3, 0.4, 0.6, 0.1, 0.5, -1.0, 1.4, -0.2, 1.2, 0.5])


def detect(world: World, q: np.ndarray, config: VisionConfig | None = None, seed: int = 0):
    world.set_pose(q)
    obs = Camera(world, config).observe(np.random.default_rng(seed))
    return obs, world.marker_ids.index("hand_left")


@pytest.fixture(scope="module")
def world():
    return World(build_mjcf())


def test_visible_marker_is_detected_with_noise_of_the_stated_size(world):
    obs, i = detect(world, VISIBLE)
    assert obs.detected[i] and obs.in_image[i]
    errs = []
    for seed in range(300):
        o, _ = detect(world, VISIBLE, seed=seed)
        errs.append(o.xyz[i] - o.xyz_true[i])
    dist = np.linalg.norm(o.xyz_true[i] - world.data.cam_xpos[world.camera])
    assert np.std(errs, axis=0) == pytest.approx([0.005 * dist] * 3, rel=0.2)


def test_out_of_image_is_not_detected(world):
    q = VISIBLE.copy()
    q[0] = -1.5  # head turned far to the right
    obs, i = detect(world, q)
    assert not obs.in_image[i] and not obs.detected[i]
    assert np.isnan(obs.xyz[i]).all() and np.isnan(obs.uv[i]).all()
    assert np.isfinite(obs.xyz_true[i]).all()


def test_marker_facing_away_is_not_detected(world):
    q = VISIBLE.copy()
    q[4] = -0.5  # ElbowYaw turns the hand, and its marker, away from the camera
    obs, i = detect(world, q)
    assert obs.in_image[i] and not obs.detected[i]


def test_out_of_range_is_not_detected(world):
    obs, i = detect(world, VISIBLE, VisionConfig(max_range=0.1))
    assert obs.in_image[i] and not obs.detected[i]
    obs, i = detect(world, VISIBLE, VisionConfig(min_range=0.5))
    assert not obs.detected[i]


def test_occluder_between_camera_and_marker_hides_it():
    clear = World(build_mjcf())
    clear.set_pose(VISIBLE)
    cam = clear.data.cam_xpos[clear.camera].copy()
    marker = clear.data.site("hand_left").xpos.copy()
    spec = mujoco.MjSpec.from_string(build_mjcf())
    spec.worldbody.add_geom(name="occluder", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.02, 0.002],
                            pos=list((cam + marker) / 2), contype=0, conaffinity=0)
    spec.compile()
    blocked = World(spec.to_xml())
    obs, i = detect(blocked, VISIBLE)
    assert obs.in_image[i] and not obs.detected[i]
    obs, i = detect(clear, VISIBLE)
    assert obs.detected[i]
