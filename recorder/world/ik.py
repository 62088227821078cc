"""Inverse kinematics by damped least squares on a scratch copy of a world's model (planning only: the session's
own data is never touched). Positions in m, angles in rad."""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

try:  # the LAPACK gesv gufunc np.linalg.solve calls, without its ~20 us of checks per call (same result)
    from numpy.linalg import _umath_linalg

    _solve1 = _umath_linalg.solve1
except (ImportError, AttributeError):  # another numpy layout: the public function
    _solve1 = None


def _slice_or(idx: np.ndarray) -> slice | np.ndarray:
    """`idx` as a slice when it is a run of consecutive indices (a view instead of a gather), else itself."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


class SiteIK:
    """Solves for the joints `joints` of `model` that put site `site` at a position (and its z axis along a
    direction), from a start configuration, within the joint limits.

    Args:
        model: a compiled MuJoCo model (not modified).
        site: the site's name; joints: the joints moved, by name.
        base_q: (model.nq,) the configuration of every other joint (default: qpos0).
    """

    def __init__(self, model: mujoco.MjModel, site: str, joints: Sequence[str], base_q: np.ndarray | None = None):
        self.m = model
        self.d = mujoco.MjData(model)
        if base_q is not None:
            self.d.qpos[:] = base_q
        self.site = model.site(site).id
        ids = [model.joint(j).id for j in joints]
        self.qadr = np.array([model.jnt_qposadr[j] for j in ids])
        self.dof = np.array([model.jnt_dofadr[j] for j in ids])
        margin = 1e-3
        self.lower = model.jnt_range[ids, 0] + margin
        self.upper = model.jnt_range[ids, 1] - margin
        self._jp = np.zeros((3, model.nv))
        self._jr = np.zeros((3, model.nv))
        self._qsel, self._dsel = _slice_or(self.qadr), _slice_or(self.dof)  # the same elements, cheaper to index

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Site position (3,) and rotation (3, 3) at joint values q."""
        self.d.qpos[self._qsel] = q
        mujoco.mj_kinematics(self.m, self.d)
        return self.d.site_xpos[self.site].copy(), self.d.site_xmat[self.site].reshape(3, 3).copy()

    def solve(self, target: np.ndarray, q0: np.ndarray, *, axis: np.ndarray | None = None, axis_weight: float = 0.3,
              iters: int = 200, tol: float = 1e-5, damping: float = 0.02,
              posture: np.ndarray | None = None, posture_weight: float = 0.0) -> tuple[np.ndarray, float]:
        """Joint values and the remaining position error (m) for a site position `target` (3,).

        `axis`: (3,) unit vector the site's z axis should point along (weighted by `axis_weight` m/rad).
        `posture`: joint values preferred in the null space of the task, weighted by `posture_weight`.
        """
        # The teacher plans thousands of tiny solves: everything constant is hoisted out of the loop and the
        # stacked system is filled in place. Each value is the same float operation as the straightforward
        # vstack / np.cross / np.linalg.norm form (tests/recorder/test_ik.py compares them bit for bit).
        m, d, site, qadr, dof = self.m, self.d, self.site, self._qsel, self._dsel
        lower, upper, jp, jr = self.lower, self.upper, self._jp, self._jr
        n = len(self.dof)
        q = np.asarray(q0, float).copy().clip(lower, upper)
        target = np.asarray(target, float)
        with_axis = axis is not None
        with_posture = posture is not None and posture_weight > 0
        top = 6 if with_axis else 3
        # rows: position, [axis_weight * rotation], [posture]; in the memory order vstack gave them (Fortran for
        # Jacobian rows alone, C with the identity), since BLAS sums Jt.T @ Jt in an order that follows the layout
        Jt = np.zeros((top + n * with_posture, n), order="C" if with_posture else "F")
        et = np.empty(len(Jt))
        e, er, ep = et[:3], et[3:top], et[top:]
        if with_posture:
            Jt[top:] = posture_weight * np.eye(n)
        if with_axis:
            a0, a1, a2 = (float(v) for v in axis)
        reg = damping**2 * np.eye(n)
        xpos, xmat = d.site_xpos[site], d.site_xmat[site]  # views into d, current after each mj_kinematics
        converged = False
        for _ in range(iters):
            d.qpos[qadr] = q
            mujoco.mj_kinematics(m, d)
            np.subtract(target, xpos, out=e)
            if with_axis:  # z × axis, as np.cross computes it
                z0, z1, z2 = xmat[2::3].tolist()  # the z column of the row-major 3x3, as Python floats (float64)
                er[:] = (axis_weight * (z1 * a2 - z2 * a1), axis_weight * (z2 * a0 - z0 * a2),
                         axis_weight * (z0 * a1 - z1 * a0))
            if with_posture:
                ep[:] = posture_weight * (posture - q)
            if math.sqrt(et.dot(et)) < tol:  # np.linalg.norm's own formula; before the Jacobian it does not need
                converged = True
                break
            mujoco.mj_comPos(m, d)
            mujoco.mj_jacSite(m, d, jp, jr if with_axis else None, site)
            Jt[:3] = jp[:, dof]
            if with_axis:
                np.multiply(jr[:, dof], axis_weight, out=Jt[3:6])
            A, b = Jt.T @ Jt + reg, Jt.T @ et
            # damping > 0 makes A positive definite: never the singular case np.linalg.solve's wrapper reports
            dq = _solve1(A, b, signature="dd->d") if _solve1 is not None and damping > 0 else np.linalg.solve(A, b)
            np.add(q, dq, out=q)  # q is this call's own array
            q.clip(lower, upper, out=q)
        if not converged:  # d holds the kinematics of the q before the last step
            d.qpos[qadr] = q
            mujoco.mj_kinematics(m, d)
        r = target - xpos
        return q, math.sqrt(r.dot(r))
