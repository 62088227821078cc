"""Rigid-body transforms on arrays, without MuJoCo (replay uses them on stored poses too)."""

from __future__ import annotations

import numpy as np


def _hamilton() -> np.ndarray:
    """T (4, 4, 4) with (a ⊗ b)_i = Σ_jk T_ijk a_j b_k for quaternions wxyz."""
    t = np.zeros((4, 4, 4))
    table = {  # (j, k) -> (i, sign): the Hamilton product of basis elements 1, i, j, k
        (0, 0): (0, 1), (0, 1): (1, 1), (0, 2): (2, 1), (0, 3): (3, 1),
        (1, 0): (1, 1), (1, 1): (0, -1), (1, 2): (3, 1), (1, 3): (2, -1),
        (2, 0): (2, 1), (2, 1): (3, -1), (2, 2): (0, -1), (2, 3): (1, 1),
        (3, 0): (3, 1), (3, 1): (2, 1), (3, 2): (1, -1), (3, 3): (0, -1),
    }
    for (j, k), (i, sign) in table.items():
        t[i, j, k] = sign
    return t


_T = _hamilton()
_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a ⊗ b of quaternions (n, 4) wxyz (one einsum: fast on small arrays)."""
    return np.einsum("ijk,nj,nk->ni", _T, a, b)


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of unit quaternions (n, 4) wxyz."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=1).reshape(-1, 3, 3)


def relative_transforms(parent: np.ndarray, xpos: np.ndarray, xquat: np.ndarray,
                        xmat: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Every body's pose in its parent's frame.

    Args:
        parent: (nbody,) int, parent body of each body (body 0 is the world).
        xpos: (nbody, 3) m, world positions; xquat: (nbody, 4) wxyz, world orientations.
        xmat: (nbody, 9) world rotation matrices when at hand (MuJoCo has them), else computed from xquat.

    Returns:
        translations (nbody-1, 3) m and quaternions (nbody-1, 4) wxyz of bodies 1..nbody-1.
    """
    p = parent[1:]
    rp = (xmat[p].reshape(-1, 3, 3) if xmat is not None else quat_to_mat(xquat[p]))
    # R_p^T (x - x_p) as a batched row-vector product: matmul is several times cheaper than einsum here
    trans = np.matmul((xpos[1:] - xpos[p])[:, None, :], rp)[:, 0]
    return trans, quat_mul(xquat[p] * _CONJ, xquat[1:])
