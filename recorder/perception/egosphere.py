"""The tessellated ego-sphere (thesis 3.4; Bodiroža et al. 2011): a short-term memory of salient directions.

The sphere is centred at the neck; its nodes are the vertices of an icosahedron whose faces are divided
recursively into four (`depth` times), pushed onto the unit sphere: 10·4^depth + 2 nodes (depth 4: 2562, the
thesis' choice). A salient event seen in direction `v` (neck frame) updates the node nearest to `v` (largest dot
product). The projection error is the angle between `v` and that node; `projection_error` measures it.

Saliency rules (one `update` per iteration; the thesis' names and its motion weights as defaults):

- forgetting: every node's stored saliency decays, s ← (1 − d)·s, and is forgotten (0) once below
  `forget_below` (ours, not in the thesis: without it a memory decays forever and attention keeps visiting
  stale ones); a new event sets s ← max(s, value);
- habituation (3.1): h ← h + w_h·(a − h), with a = 1 for the attended node and 0 for the others;
- inhibition (3.2): when the attended node's h exceeds the threshold its inhibition drops to 0 (and its h to 0);
  every node recovers, i ← i + w_i·(1 − i);
- the reported saliency of a node is i·s; the attended node is the one of largest reported saliency (ties: the
  lowest index; none when all are 0).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from sensorimotor.errors import UsageError

#: Deepest tessellation accepted (depth 7: 163,842 nodes).
MAX_DEPTH = 7


def icosphere(depth: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (10·4^depth + 2, 3) unit vectors and faces (20·4^depth, 3) int of the subdivided icosahedron."""
    if not 0 <= depth <= MAX_DEPTH:
        raise UsageError(f"invalid ego-sphere depth {depth}: use 0 to {MAX_DEPTH}")
    p = (1 + math.sqrt(5)) / 2
    verts = [(-1, p, 0), (1, p, 0), (-1, -p, 0), (1, -p, 0), (0, -1, p), (0, 1, p), (0, -1, -p), (0, 1, -p),
             (p, 0, -1), (p, 0, 1), (-p, 0, -1), (-p, 0, 1)]
    faces = np.array([(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
                      (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
                      (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)])
    nodes = [np.array(v, float) / np.linalg.norm(v) for v in verts]
    for _ in range(depth):
        midpoint: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int) -> int:
            key = (a, b) if a < b else (b, a)
            if key not in midpoint:
                m = nodes[a] + nodes[b]
                nodes.append(m / np.linalg.norm(m))
                midpoint[key] = len(nodes) - 1
            return midpoint[key]

        new = []
        for a, b, c in faces.tolist():
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = np.array(new)
    return np.array(nodes), faces


def nearest(nodes: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Index (n,) of the node nearest to each direction (n, 3) (need not be unit length; zero rows give 0)."""
    return np.argmax(np.asarray(directions, float) @ nodes.T, axis=1)


def projection_error(nodes: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Angle (n,) deg between each direction (n, 3) and its nearest node."""
    d = np.asarray(directions, float)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    cos = np.max(d @ nodes.T, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


@dataclass(frozen=True)
class AttentionConfig:
    """The ego-sphere's parameters (thesis 3.4: motion weights w_h = 0.7, w_i = 0.15, decay d = 0.2, depth 4;
    the habituation threshold and the forgetting floor are not given there: 0.9 and 0.05 are ours). All recorded
    in the session metadata."""

    depth: int = 4
    habituation_weight: float = 0.7
    inhibition_weight: float = 0.15
    habituation_threshold: float = 0.9
    decay: float = 0.2
    forget_below: float = 0.05

    def validate(self) -> AttentionConfig:
        if not 0 <= self.depth <= MAX_DEPTH:
            raise UsageError(f"invalid ego-sphere depth {self.depth}: use 0 to {MAX_DEPTH}")
        for name in ("habituation_weight", "inhibition_weight", "habituation_threshold", "decay", "forget_below"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise UsageError(f"invalid attention {name.replace('_', ' ')} {v}: use a number from 0 to 1")
        return self

    def to_dict(self) -> dict:
        return asdict(self)


class EgoSphere:
    """Saliency on the nodes of a tessellated sphere, with habituation, inhibition and forgetting.

    Attributes:
        nodes: (N, 3) unit vectors, neck frame; saliency, habituation, inhibition: (N,) float.
        attended: index of the attended node, or -1; decided: (N,) the reported saliency it was chosen from.
    """

    def __init__(self, config: AttentionConfig | None = None):
        self.config = (config or AttentionConfig()).validate()
        self.nodes, self.faces = icosphere(self.config.depth)
        n = len(self.nodes)
        self.saliency = np.zeros(n)
        self.habituation = np.zeros(n)
        self.inhibition = np.ones(n)
        self.attended = -1
        self.decided = np.zeros(n)  # the reported saliency the last `update` chose the attended node from

    def reported(self) -> np.ndarray:
        """(N,) the saliency each node reports: inhibition × stored saliency."""
        return self.inhibition * self.saliency

    def update(self, directions: np.ndarray, values: np.ndarray) -> int:
        """One iteration with the salient events of this frame: directions (k, 3) (neck frame) and their
        saliency values (k,) ≥ 0. Returns the attended node (or -1)."""
        c = self.config
        self.saliency *= 1.0 - c.decay
        self.saliency[self.saliency < c.forget_below] = 0.0
        directions = np.asarray(directions, float).reshape(-1, 3)
        if len(directions):
            idx = nearest(self.nodes, directions)
            np.maximum.at(self.saliency, idx, np.asarray(values, float).reshape(-1))
        reported = self.decided = self.reported()
        best = int(np.argmax(reported))
        self.attended = best if reported[best] > 0 else -1
        attended = np.zeros(len(self.nodes))
        if self.attended >= 0:
            attended[self.attended] = 1.0
        self.habituation += c.habituation_weight * (attended - self.habituation)
        self.inhibition += c.inhibition_weight * (1.0 - self.inhibition)
        if self.attended >= 0 and self.habituation[self.attended] > c.habituation_threshold:
            self.inhibition[self.attended] = 0.0
            self.habituation[self.attended] = 0.0
        return self.attended
