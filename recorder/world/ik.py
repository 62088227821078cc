"""Inverse kinematics by damped least squares on a scratch copy of a world's model (planning only: the session's
own data is never touched). Positions in m, angles in rad."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np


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

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Site position (3,) and rotation (3, 3) at joint values q."""
        self.d.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.m, self.d)
        return self.d.site_xpos[self.site].copy(), self.d.site_xmat[self.site].reshape(3, 3).copy()

    def solve(self, target: np.ndarray, q0: np.ndarray, *, axis: np.ndarray | None = None, axis_weight: float = 0.3,
              iters: int = 200, tol: float = 1e-5, damping: float = 0.02,
              posture: np.ndarray | None = None, posture_weight: float = 0.0) -> tuple[np.ndarray, float]:
        """Joint values and the remaining position error (m) for a site position `target` (3,).

        `axis`: (3,) unit vector the site's z axis should point along (weighted by `axis_weight` m/rad).
        `posture`: joint values preferred in the null space of the task, weighted by `posture_weight`.
        """
        m, d = self.m, self.d
        q = np.clip(np.asarray(q0, float).copy(), self.lower, self.upper)
        target = np.asarray(target, float)
        for _ in range(iters):
            d.qpos[self.qadr] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            e = target - d.site_xpos[self.site]
            mujoco.mj_jacSite(m, d, self._jp, self._jr, self.site)
            J = self._jp[:, self.dof]
            rows, errs = [J], [e]
            if axis is not None:
                z = d.site_xmat[self.site].reshape(3, 3)[:, 2]
                rows.append(axis_weight * self._jr[:, self.dof])
                errs.append(axis_weight * np.cross(z, axis))
            Jt, et = np.vstack(rows), np.concatenate(errs)
            if posture is not None and posture_weight > 0:
                Jt = np.vstack([Jt, posture_weight * np.eye(len(q))])
                et = np.concatenate([et, posture_weight * (posture - q)])
            if np.linalg.norm(et) < tol:
                break
            dq = np.linalg.solve(Jt.T @ Jt + damping**2 * np.eye(len(q)), Jt.T @ et)
            q = np.clip(q + dq, self.lower, self.upper)
        d.qpos[self.qadr] = q
        mujoco.mj_kinematics(m, d)
        return q, float(np.linalg.norm(np.asarray(target) - d.site_xpos[self.site]))
