"""Kinematics, limits and camera of our Nao MJCF against the documented numbers (DESIGN §3)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from sensorimotor.recorder.world.nao import NAO_JOINTS, build_mjcf
from sensorimotor.recorder.world.world import World
from sensorimotor.recorder.perception.vision import Camera

MM = 1e-3


def rot(axis: str, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def documented_hand(side: str, q: np.ndarray) -> np.ndarray:
    """Hand point from Aldebaran's offsets (mm) and axes, written out independently of the MJCF."""
    sy = 1 if side == "left" else -1
    shoulder = np.array([0, sy * 98, 100]) * MM
    r = rot("y", q[0]) @ rot("z", q[1])
    elbow = shoulder + r @ (np.array([105, sy * 15, 0]) * MM)
    r = r @ rot("x", q[2]) @ rot("z", q[3])
    return elbow + r @ (np.array([55.95 + 57.75, 0, -12.31]) * MM)


@pytest.fixture(scope="module")
def world() -> World:
    return World(build_mjcf())


def fk(world: World, q: np.ndarray) -> None:
    world.set_pose(q)


def test_zero_pose_offsets(world):
    fk(world, np.zeros(10))
    d = world.data
    np.testing.assert_allclose(d.site("hand_left").xpos, [0.2187, 0.113, 0.08769], atol=1e-3)
    np.testing.assert_allclose(d.site("hand_right").xpos, [0.2187, -0.113, 0.08769], atol=1e-3)
    np.testing.assert_allclose(d.body("HeadYawLink").xpos, [0, 0, 0.1265], atol=1e-6)
    np.testing.assert_allclose(d.body("LShoulder").xpos, [0, 0.098, 0.1], atol=1e-6)
    np.testing.assert_allclose(d.body("RShoulder").xpos, [0, -0.098, 0.1], atol=1e-6)
    cam = d.cam("bottom_camera")
    np.testing.assert_allclose(cam.xpos, [0.05071, 0, 0.1265 + 0.01774], atol=1e-6)
    forward = -cam.xmat.reshape(3, 3)[:, 2]
    assert math.degrees(math.atan2(-forward[2], forward[0])) == pytest.approx(39.7, abs=0.01)


@pytest.mark.parametrize("side", ["left", "right"])
def test_forward_kinematics_matches_documented_chain(world, side):
    rng = np.random.default_rng(7)
    arm = slice(2, 6) if side == "left" else slice(6, 10)
    for _ in range(6):
        q = rng.uniform(world.lower, world.upper)
        fk(world, q)
        got = world.data.site(f"hand_{side}").xpos
        np.testing.assert_allclose(got, documented_hand(side, q[arm]), atol=1e-3)


def test_joint_limits_match_documentation(world):
    documented = {
        "HeadYaw": (-119.5, 119.5), "HeadPitch": (-38.5, 29.5),
        "LShoulderPitch": (-119.5, 119.5), "LShoulderRoll": (-18, 76), "LElbowYaw": (-119.5, 119.5),
        "LElbowRoll": (-88.5, -2), "RShoulderPitch": (-119.5, 119.5), "RShoulderRoll": (-76, 18),
        "RElbowYaw": (-119.5, 119.5), "RElbowRoll": (2, 88.5),
    }
    for i, name in enumerate(NAO_JOINTS):
        lo, hi = documented[name]
        assert math.degrees(world.lower[i]) == pytest.approx(lo, abs=0.01), name
        assert math.degrees(world.upper[i]) == pytest.approx(hi, abs=0.01), name
    axes = {"HeadYaw": "z", "HeadPitch": "y", "ShoulderPitch": "y", "ShoulderRoll": "z", "ElbowYaw": "x",
            "ElbowRoll": "z"}
    for name in NAO_JOINTS:
        axis = world.model.joint(name).axis
        key = name if name.startswith("Head") else name[1:]
        assert "xyz"[int(np.argmax(np.abs(axis)))] == axes[key] and abs(axis).max() == 1.0


def test_link_masses_are_realistic(world):
    for body in ("LBiceps", "LForeArm", "LHand", "Head"):
        assert 0.05 <= world.model.body(body).mass[0] <= 0.7


def test_camera_projection_is_the_pinhole_of_the_stated_fov(world):
    fk(world, np.zeros(10))
    cam = Camera(world)
    k = cam.intrinsics
    assert (k.width, k.height) == (320, 240)
    assert k.fx == pytest.approx(271.8, abs=0.1) and k.fy == k.fx
    assert world.model.cam_fovy[world.camera] == pytest.approx(47.64)
    pos, r = cam.pose()
    forward, right, up = -r[:, 2], r[:, 0], r[:, 1]
    half_h, half_v = math.radians(60.97 / 2), math.radians(47.64 / 2)
    # Points on the edges of the field of view land on the image borders.
    pts = np.array([pos + forward + math.tan(half_h) * right, pos + forward - math.tan(half_h) * right,
                    pos + forward + math.tan(half_v) * up, pos + forward - math.tan(half_v) * up, pos + forward])
    uv, depth = cam.project(pts)
    np.testing.assert_allclose(uv, [[320, 120], [0, 120], [160, 0], [160, 240], [160, 120]], atol=0.2)
    np.testing.assert_allclose(depth, 1.0)
    # And the same as MuJoCo's own renderer geometry: the MJCF camera's fovy gives the same fy.
    fy_mujoco = (240 / 2) / math.tan(math.radians(world.model.cam_fovy[world.camera]) / 2)
    assert fy_mujoco == pytest.approx(k.fy)


def test_tool_tip_extends_the_left_hand():
    w = World(build_mjcf(tool=True))
    w.set_pose(np.zeros(10))
    assert w.marker_ids == ("hand_left", "hand_right", "tool_tip")
    np.testing.assert_allclose(w.data.site("tool_tip").xpos - w.data.site("hand_left").xpos, [0.2, 0, 0], atol=1e-6)
    assert mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_GEOM, "LTool") >= 0
