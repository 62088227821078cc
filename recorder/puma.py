"""A PUMA 560-like 6-DoF arm, built from its published standard Denavit-Hartenberg parameters, as a world part.

DH table (Corke, *Robotics, Vision and Control*, `mdl_puma560`, after Armstrong, Khatib & Burdick 1986), m and rad:

    joint   d         a        alpha      limits (deg)
    1       0         0        +pi/2      -160 .. 160
    2       0         0.4318   0          -45  .. 225
    3       0.15005   0.0203   -pi/2      -225 .. 45
    4       0.4318    0        +pi/2      -110 .. 170
    5       0         0        -pi/2      -100 .. 100
    6       0         0        0          -266 .. 266

Joint i turns about the z axis of DH frame i-1; in MuJoCo that is body `PumaLink<i>` (a child of the previous one
placed by the fixed part Tz(d) Tx(a) Rx(alpha) of the previous row), with its hinge about its own z. Frame 0 (the
shoulder) sits on a pedestal of 0.672 m; the effector marker `puma_effector` sits `TOOL` beyond the flange on z6
(the approach axis), its normal along z6. The arm is driven kinematically along a planned path (an industrial
controller's near-perfect tracking), so its links do not collide with the Nao (contype 0) but they do hide what
is behind them from the Nao's camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sensorimotor.recorder import robots
from sensorimotor.recorder.parts import RobotPart
from sensorimotor.recorder.robots import RobotSpec

#: (d, a, alpha) per joint, m and rad (standard DH).
DH = ((0.0, 0.0, math.pi / 2), (0.0, 0.4318, 0.0), (0.15005, 0.0203, -math.pi / 2),
      (0.4318, 0.0, math.pi / 2), (0.0, 0.0, -math.pi / 2), (0.0, 0.0, 0.0))
LIMITS_DEG = robots.PUMA_LIMITS_DEG
MASSES = (4.0, 17.4, 4.8, 0.82, 0.34, 0.09)  # kg (link 1's is not published: the column's)
PEDESTAL = 0.672  # m, floor to the shoulder
TOOL = 0.06       # m, flange to the effector marker
MARKER = robots.PUMA_MARKER
FLANGE = robots.PUMA_FLANGE


@dataclass(frozen=True)
class Puma(RobotPart):
    """The PUMA, placed in the Nao's world.

    Attributes:
        spec: its `RobotSpec` (`robots.PUMA`: joints, limits, speeds, rest pose, marker).
        base: (3,) m, where frame 0 (the shoulder) is, in the Nao's torso frame.
        yaw: rad, the base's turn about the vertical (0: its x axis along the Nao's x).
        scale: length scale of the whole arm (1 = the published size; masses scale with its cube).
        floor_z: m, the floor's height, where the pedestal stands.
    """

    spec: RobotSpec = robots.PUMA
    base: tuple[float, float, float] = (0.6, 0.1, 0.32)
    yaw: float = math.pi
    scale: float = 1.0
    floor_z: float = -0.35

    def add_to(self, spec: mujoco.MjSpec) -> None:
        s = self.scale
        c, h = math.cos(self.yaw / 2), math.sin(self.yaw / 2)
        base = spec.worldbody.add_body(name="PumaBase", pos=list(self.base), quat=[c, 0, 0, h])
        height = self.base[2] - self.floor_z
        grey, dark = [0.75, 0.75, 0.72, 1], [0.35, 0.36, 0.4, 1]
        base.add_geom(name="PumaPedestal", type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=[0, 0, -height / 2],
                      size=[0.09 * s, height / 2, 0], rgba=dark, contype=0, conaffinity=0, mass=20)
        parent = base
        pos, quat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
        for i, ((d, a, alpha), joint, mass) in enumerate(zip(DH, self.spec.joints, MASSES), 1):
            lo, hi = joint.lower, joint.upper
            link = parent.add_body(name=f"PumaLink{i}", pos=pos, quat=quat, gravcomp=1)
            link.add_joint(name=joint.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(joint.axis),
                           range=[lo, hi], damping=1.0, armature=0.01)
            end = [a * s, 0.0, d * s]
            radius = (0.07 if i <= 2 else 0.05 if i <= 4 else 0.035) * s
            if np.linalg.norm(end) > 1e-9:
                link.add_geom(name=f"PumaLink{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, *end],
                              size=[radius, 0, 0], rgba=grey, contype=0, conaffinity=0, mass=mass * s**3)
            else:
                link.add_geom(name=f"PumaLink{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0],
                              rgba=grey, contype=0, conaffinity=0, mass=mass * s**3)
            spec.add_actuator(name=joint.name, target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                              gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                              gainprm=[400] + [0] * 9, biasprm=[0, -400, -20] + [0] * 7,
                              ctrlrange=[lo, hi], ctrllimited=1)
            parent = link
            pos = end
            ca, sa = math.cos(alpha / 2), math.sin(alpha / 2)
            quat = [ca, sa, 0.0, 0.0]
        flange = parent.add_body(name=FLANGE, pos=pos, quat=quat, gravcomp=1)
        flange.add_geom(name=FLANGE, type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=[0, 0, TOOL * s / 2],
                        size=[0.02 * s, TOOL * s / 2, 0], rgba=dark, contype=0, conaffinity=0, mass=0.05 * s**3)
        flange.add_site(name=MARKER, pos=[0, 0, TOOL * s], type=mujoco.mjtGeom.mjGEOM_BOX,
                        size=[0.012, 0.012, 0.001], rgba=[1, 0.2, 0.2, 1])


def dh_forward(q: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """(4, 4) pose of the effector marker in frame 0 by the DH table alone (an oracle for the MJCF chain)."""
    t = np.eye(4)
    for qi, (d, a, alpha) in zip(q, DH):
        ct, st, ca, sa = math.cos(qi), math.sin(qi), math.cos(alpha), math.sin(alpha)
        t = t @ np.array([[ct, -st * ca, st * sa, a * scale * ct], [st, ct * ca, -ct * sa, a * scale * st],
                          [0, sa, ca, d * scale], [0, 0, 0, 1]])
    tool = np.eye(4)
    tool[2, 3] = TOOL * scale
    return t @ tool
