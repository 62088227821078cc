"""Exact k-nearest-neighbour regression over a knowledge base (the thesis' k-NN internal models).

The index is a `scipy.spatial.cKDTree` queried with all cores: on 2 cores at 3-11 dims and 45,000 points it
answers 45,000 queries 2.5-3x faster than scikit-learn's `KDTree` or its default `KNeighborsRegressor`
(`bench/simulate.py` prints the ratio). Results are the k-NN mean of scikit-learn's brute-force search.

Ties: when several base points lie at exactly the k-th distance, which of them are used is the tree's choice
(deterministic for a given base, but not necessarily scikit-learn's lowest-index rule). With continuous sensor
data exact ties have probability zero; the oracle tests use such data.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

WEIGHTS = ("uniform", "distance")


def build_index(X: np.ndarray) -> cKDTree:
    """A kd-tree over the (n, d) float64 knowledge base `X` (already scaled)."""
    # balanced_tree=False builds with the sliding-midpoint rule: much faster to build, same queries.
    return cKDTree(X, balanced_tree=False, compact_nodes=False)


def knn_predict(tree: cKDTree, y: np.ndarray, Q: np.ndarray, k: int, weights: str, workers: int) -> np.ndarray:
    """The k-NN mean of `y` (n, q) at the (m, d) queries `Q`: (m, q) float64.

    `weights="distance"` weighs each neighbour by 1/distance; where a query coincides with base points
    (distance 0) only those points count, equally, as scikit-learn does.
    """
    if Q.shape[0] == 0:
        return np.empty((0, y.shape[1]))
    dist, idx = tree.query(Q, k=k, workers=workers)
    if k == 1:  # cKDTree drops the neighbour axis for k = 1
        dist, idx = dist[:, None], idx[:, None]
    neigh = y[idx]  # (m, k, q)
    if weights == "uniform":
        return neigh.mean(axis=1)
    with np.errstate(divide="ignore"):
        w = 1.0 / dist
    exact = np.isinf(w)
    rows = exact.any(axis=1)
    w[rows] = exact[rows]
    return np.einsum("mk,mkq->mq", w, neigh) / w.sum(axis=1, keepdims=True)
