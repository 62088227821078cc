"""Executing motor commands on the simulated Nao: the `Executor` that `training` uses for `evaluate --execute`.

`training` never imports MuJoCo; it calls `execute(motor, motor_set=...)` on an object like this one.
A configuration command (`arm_joints`, `arm_targets`: the arm's 4 angles, rad) is sent to the servos from the
arm's babbling start pose; physics runs until the arm settles (gravity sags it a little, as on the real robot)
and the effector marker's true position is measured (torso frame, m): the real outcome of the command.
"""

from __future__ import annotations

import numpy as np

import mujoco

from sensorimotor.errors import UsageError
from sensorimotor.recorder.world.nao import (
    HAND_MARKERS, HEAD_JOINTS, NAO_JOINTS, REST_POSE, TOOL_MARKER, arm_joints, build_mjcf, check_arm,
)
from sensorimotor.recorder.world.world import World

CONFIGURATION_SETS = ("arm_joints", "arm_targets")
STATE_SETS = ("hand_xyz",)


class SimExecutor:
    """Runs (n, 4) arm configurations on a fresh simulated Nao and returns the reached hand positions (n, 3).

    Args:
        arm: the arm that executes ("left" | "right").
        tool: whether the extension tool is on the left hand (its tip is then the left effector).
        settle_s: simulated seconds the servos get to reach each configuration.
        state: the state set measured (only `hand_xyz`).
    """

    def __init__(self, arm: str = "left", *, tool: bool = False, settle_s: float = 1.0, state: str = "hand_xyz"):
        self.arm = check_arm(arm)
        if state not in STATE_SETS:
            raise UsageError(f"cannot execute toward state set {state!r}: choose one of {', '.join(STATE_SETS)}")
        self.world = World(build_mjcf(tool=tool))
        self.marker = self.world.model.site(TOOL_MARKER if (tool and arm == "left") else HAND_MARKERS[arm]).id
        self.arm_idx = np.array([self.world.index(j) for j in arm_joints(arm)])
        other = "right" if arm == "left" else "left"
        self.q0 = np.zeros(len(NAO_JOINTS))
        self.q0[[self.world.index(j) for j in arm_joints(other)]] = REST_POSE[other]
        self.q0[[self.world.index(j) for j in HEAD_JOINTS]] = (0.0, 0.25)
        self.steps = max(1, round(settle_s / self.world.model.opt.timestep))

    def execute(self, motor: np.ndarray, *, motor_set: str) -> np.ndarray:
        """Reached effector positions (n, 3) m for (n, 4) configurations (rad) of `motor_set`."""
        if motor_set not in CONFIGURATION_SETS:
            raise UsageError(f"--execute needs a configuration motor set, got {motor_set!r}: "
                             f"choose one of {', '.join(CONFIGURATION_SETS)}")
        motor = np.asarray(motor, dtype=np.float64)
        if motor.ndim != 2 or motor.shape[1] != 4:
            raise UsageError(f"expected (n, 4) arm configurations, got shape {motor.shape}")
        w = self.world
        lo, hi = w.lower[self.arm_idx], w.upper[self.arm_idx]
        out = np.empty((len(motor), 3))
        for i, target in enumerate(motor):
            q = self.q0.copy()
            # The servos clip commands to the joint limits, as the real robot's do.
            q[self.arm_idx] = np.clip(target, lo, hi)
            w.set_pose(q)
            mujoco.mj_step(w.model, w.data, nstep=self.steps)
            mujoco.mj_kinematics(w.model, w.data)
            out[i] = w.data.site_xpos[self.marker]
        return out
