"""The head centres the effector marker, and the search reacquires it using only what the camera sees."""

from __future__ import annotations

import inspect

import numpy as np

from sensorimotor.recorder.perception.gaze import GazeController
from sensorimotor.recorder.world.nao import build_mjcf
from sensorimotor.recorder.world.world import World
from sensorimotor.recorder.perception.vision import Camera

ARM = np.array([0.6, 0.1, 0.5, -1.0])  # left arm in front of the robot, marker facing up
REST_RIGHT = np.array([1.4, -0.2, 1.2, 0.5])


def closed_loop(head0, frames, arm=ARM):
    """Run the gaze loop kinematically (the head reaches each target); return per-frame (detected, uv)."""
    w = World(build_mjcf())
    cam = Camera(w)
    gaze = GazeController(cam.intrinsics, w.lower[:2], w.upper[:2], dt=0.04)
    rng = np.random.default_rng(0)
    head = np.array(head0, float)
    out = []
    for _ in range(frames):
        w.set_pose(np.concatenate([head, arm, REST_RIGHT]))
        obs = cam.observe(rng)
        parts_uv, visible = cam.pixels(w.data.xpos[[6, 7, 8]])
        seen = bool(obs.detected[0])
        out.append((seen, obs.uv[0].copy()))
        head = gaze.update(head, obs.uv[0] if seen else None, parts_uv, visible)
    return out


def test_head_centres_the_marker():
    trace = closed_loop([0.15, 0.45], 40)
    assert trace[0][0]
    seen, uv = trace[-1]
    assert seen and np.linalg.norm(uv - [160, 120]) < 10


def test_search_reacquires_a_lost_marker():
    trace = closed_loop([-1.6, -0.3], 400)  # looking far right and up: the left hand is out of view
    assert not trace[0][0]
    first = next(i for i, (seen, _) in enumerate(trace) if seen)
    assert first < 375  # within 15 s of search at 25 fps
    assert all(seen for seen, _ in trace[first + 25:first + 50])  # and keeps it once found


def test_controller_never_sees_true_positions():
    # The controller's inputs are head angles and pixel positions only.
    params = list(inspect.signature(GazeController.update).parameters)
    assert params == ["self", "head", "marker_uv", "parts_uv", "parts_visible"]


def test_motion_is_seen_only_while_the_head_holds_still():
    from sensorimotor.recorder.perception.vision import Intrinsics

    k = Intrinsics.from_fov(320, 240, 47.64)
    lower, upper = np.array([-2.0, -0.6]), np.array([2.0, 0.5])

    def target_after(second_head):
        g = GazeController(k, lower, upper, dt=0.04)
        g.lost_for = 10.0  # long lost: searching
        g.update(np.array([0.0, 0.0]), None, [(100.0, 100.0)], [True])
        # the arm part moved 20 px to the left of the image between the two frames
        return g.update(np.array(second_head), None, [(80.0, 100.0)], [True])

    still = target_after([0.0, 0.0])
    assert still[0] > 0.1  # a saccade toward the moving part (left of centre = +yaw)
    moved = target_after([0.05, 0.0])  # the head itself moved: no optical flow from this pair of frames
    assert abs(moved[0] - 0.05) < 1e-9  # it fixates instead
