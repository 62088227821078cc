"""SiteIK.solve (recorder/world/ik.py) against a copy of its first, straightforward form (vstack, np.cross,
np.linalg.norm, a Jacobian every iteration): the faster solver must give the same bits, not just close values,
since the teacher's plan, hence every teaching session, is built from its outputs."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sensorimotor.recorder.world.ik import SiteIK
from sensorimotor.recorder.world.nao import HAND_MARKERS, arm_joints, build_mjcf


def reference_solve(ik, target, q0, *, axis=None, axis_weight=0.3, iters=200, tol=1e-5, damping=0.02,
                    posture=None, posture_weight=0.0):
    """The solver as it was before it was made faster (commit 5b84cb1), verbatim but for `self`."""
    m, d = ik.m, ik.d
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    q = np.clip(np.asarray(q0, float).copy(), ik.lower, ik.upper)
    target = np.asarray(target, float)
    for _ in range(iters):
        d.qpos[ik.qadr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        e = target - d.site_xpos[ik.site]
        mujoco.mj_jacSite(m, d, jp, jr, ik.site)
        J = jp[:, ik.dof]
        rows, errs = [J], [e]
        if axis is not None:
            z = d.site_xmat[ik.site].reshape(3, 3)[:, 2]
            rows.append(axis_weight * jr[:, ik.dof])
            errs.append(axis_weight * np.cross(z, axis))
        Jt, et = np.vstack(rows), np.concatenate(errs)
        if posture is not None and posture_weight > 0:
            Jt = np.vstack([Jt, posture_weight * np.eye(len(q))])
            et = np.concatenate([et, posture_weight * (posture - q)])
        if np.linalg.norm(et) < tol:
            break
        dq = np.linalg.solve(Jt.T @ Jt + damping**2 * np.eye(len(q)), Jt.T @ et)
        q = np.clip(q + dq, ik.lower, ik.upper)
    d.qpos[ik.qadr] = q
    mujoco.mj_kinematics(m, d)
    return q, float(np.linalg.norm(np.asarray(target) - d.site_xpos[ik.site]))


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_string(build_mjcf())


CASES = {  # the options each caller uses (teaching, trajectory, exploration plan) and a posture-weighted one
    "position": {"iters": 30},
    "axis": {"iters": 40, "axis": True},
    "axis 0.5, tight": {"iters": 300, "tol": 1e-8, "axis": True, "axis_weight": 0.5},
    "posture": {"iters": 60, "posture_weight": 0.1},
    "axis and posture": {"iters": 40, "axis": True, "posture_weight": 0.2, "damping": 0.05},
}


@pytest.mark.parametrize("arm", ["left", "right"])
@pytest.mark.parametrize("case", list(CASES))
def test_solve_gives_the_same_bits_as_the_reference_on_random_targets(model, arm, case):
    rng = np.random.default_rng(18)
    fast = SiteIK(model, HAND_MARKERS[arm], arm_joints(arm))
    slow = SiteIK(model, HAND_MARKERS[arm], arm_joints(arm))
    opts = dict(CASES[case])
    converged = 0
    for _ in range(40):
        q_reach = rng.uniform(fast.lower, fast.upper)
        target = fast.forward(q_reach)[0] + rng.normal(0.0, 0.02, 3)  # near the workspace, sometimes outside
        q0 = rng.uniform(fast.lower, fast.upper)
        kw = {k: v for k, v in opts.items() if k != "axis"}
        if opts.get("axis"):
            a = rng.normal(size=3)
            kw["axis"] = a / np.linalg.norm(a)
        if "posture_weight" in opts:
            kw["posture"] = rng.uniform(fast.lower, fast.upper)
        q1, err1 = fast.solve(target, q0, **kw)
        q2, err2 = reference_solve(slow, target, q0, **kw)
        assert np.array_equal(q1, q2) and err1 == err2, (case, target, q0)
        # what the callers read from the scratch data after a solve (the hand's orientation) is the same too
        assert np.array_equal(fast.d.xquat, slow.d.xquat) and np.array_equal(fast.d.site_xpos, slow.d.site_xpos)
        converged += err1 < 1e-4
    if case == "position":  # both ends of the loop are compared: the early stop and the iteration limit
        assert 0 < converged < 40


def test_solve_reaches_a_reachable_target(model):
    ik = SiteIK(model, HAND_MARKERS["left"], arm_joints("left"))
    rng = np.random.default_rng(3)
    goal = rng.uniform(ik.lower, ik.upper)
    target = ik.forward(goal)[0]
    q, err = ik.solve(target, (ik.lower + ik.upper) / 2, iters=200)
    assert err < 1e-5
    assert np.allclose(ik.forward(q)[0], target, atol=1e-5)
    assert np.all(q >= ik.lower) and np.all(q <= ik.upper)


def test_joints_out_of_order_index_by_gather_and_give_the_same_bits(model):
    joints = arm_joints("right")[::-1]  # not a run of consecutive addresses: the gather path, not the slice
    fast, slow = SiteIK(model, HAND_MARKERS["right"], joints), SiteIK(model, HAND_MARKERS["right"], joints)
    assert not isinstance(fast._qsel, slice) and not isinstance(fast._dsel, slice)
    assert isinstance(SiteIK(model, HAND_MARKERS["right"], arm_joints("right"))._qsel, slice)
    rng = np.random.default_rng(5)
    for _ in range(20):
        target = fast.forward(rng.uniform(fast.lower, fast.upper))[0]
        q0, a = rng.uniform(fast.lower, fast.upper), rng.normal(size=3)
        q1, err1 = fast.solve(target, q0, axis=a / np.linalg.norm(a), iters=40)
        q2, err2 = reference_solve(slow, target, q0, axis=a / np.linalg.norm(a), iters=40)
        assert np.array_equal(q1, q2) and err1 == err2
        assert np.array_equal(fast.forward(q1)[0], slow.forward(q2)[0])
