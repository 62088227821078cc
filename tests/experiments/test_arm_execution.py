"""The property the arm experiments' parallel execution rests on: a fresh simulated Nao executing the same list of
commands reaches bit-identical positions, in any process; so each list (one pair's, one arm's) is one engine item
on its own fresh robot, and an identical list is reused rather than executed again. A list is never split: the
solver's warm start carries over from one command to the next, so a split or reordered list reaches the same
positions only to ~1e-16 m, which would change results.json's bytes."""

from __future__ import annotations

import numpy as np


def test_the_same_list_on_a_fresh_robot_reaches_the_same_bits():
    from sensorimotor.engine import LocalEngine
    from sensorimotor.experiments import arms as A
    from sensorimotor.recorder.world.execute import SimExecutor

    motor = np.random.default_rng(7).uniform(-1.2, 1.2, size=(24, 4))
    robots = [("left", False), ("right", False), ("left", True)]
    whole = [SimExecutor(arm, tool=tool).execute(motor, motor_set="arm_targets") for arm, tool in robots]
    # in worker processes, as `Run.map` runs it, and again in this one
    items = [(arm, tool, motor.tolist(), 1.0) for arm, tool in robots]
    for w, r, item in zip(whole, LocalEngine(2).map(A._execute, items), items):
        np.testing.assert_array_equal(np.asarray(r), w)
        np.testing.assert_array_equal(np.asarray(A._execute(item)), w)
    # split, the positions agree only to rounding (why a list is never split)
    for (arm, tool), w in zip(robots, whole):
        parts = np.concatenate([np.asarray(A._execute((arm, tool, motor[i:i + 8].tolist(), 1.0)))
                                for i in range(0, 24, 8)])
        np.testing.assert_allclose(parts, w, rtol=0, atol=1e-12)
        # the positions are real: the arm moved (commands this far apart reach points centimetres apart)
        assert np.median(np.linalg.norm(np.diff(w, axis=0), axis=1)) > 0.01
    # the tool's tip is not the hand: the same commands reach other points with the tool on
    assert np.min(np.linalg.norm(whole[2] - whole[0], axis=1)) > 0.05


def test_command_key_tells_apart_what_changes_an_execution():
    from sensorimotor.experiments import arms as A

    m = np.arange(8, dtype=np.float64).reshape(2, 4) / 10
    left, tool, right = A.ArmData("left", False, 1, 0), A.ArmData("left", True, 1, 0), A.ArmData("right", False, 1, 0)
    key = A._command_key(left, m, 1.0)
    assert key == A._command_key(A.ArmData("left", False, 99, 5), m.copy(), 1.0)  # samples, seeds: not the robot's
    others = [A._command_key(tool, m, 1.0), A._command_key(right, m, 1.0), A._command_key(left, m, 0.5),
              A._command_key(left, m + 1e-12, 1.0), A._command_key(left, m[:1], 1.0)]
    assert len({key, *others}) == 6
