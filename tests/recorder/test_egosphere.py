"""The tessellated ego-sphere (thesis 3.4): node counts, projection error per depth against the stated bounds
(an independent brute-force nearest search), and habituation/inhibition shifting attention away from a
constant stimulus exactly when the update rules predict (computed by hand here)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sensorimotor.errors import UsageError
from sensorimotor.recorder.perception.egosphere import AttentionConfig, EgoSphere, icosphere, nearest, projection_error

#: depth -> (mean, max) projection error bounds, deg, as stated in docs/perception.md (measured on 20,000
#: seeded directions; the thesis gives mean 1.15°, max 2.65° at depth 4)
BOUNDS = {2: (6.2, 11.0), 3: (3.1, 5.6), 4: (1.6, 2.8), 5: (0.8, 1.4)}


@pytest.mark.parametrize("depth", [0, 1, 2, 3, 4])
def test_node_counts_and_unit_length(depth):
    nodes, faces = icosphere(depth)
    assert len(nodes) == 10 * 4**depth + 2 and len(faces) == 20 * 4**depth
    np.testing.assert_allclose(np.linalg.norm(nodes, axis=1), 1.0)
    # every edge is shared by two faces: a closed surface (Euler: V - E + F = 2)
    edges = {tuple(sorted(e)) for f in faces.tolist() for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))}
    assert len(nodes) - len(edges) + len(faces) == 2


@pytest.mark.parametrize("depth", sorted(BOUNDS))
def test_projection_error_per_depth(depth):
    rng = np.random.default_rng(depth)
    dirs = rng.standard_normal((20_000, 3))
    nodes, _ = icosphere(depth)
    err = projection_error(nodes, dirs)
    mean_bound, max_bound = BOUNDS[depth]
    assert err.mean() < mean_bound and err.max() < max_bound
    # the oracle: angle to every node, smallest, without the module's search
    unit = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    ang = np.degrees(np.arccos(np.clip(unit[:500] @ nodes.T, -1, 1)))
    np.testing.assert_allclose(err[:500], ang.min(axis=1), atol=1e-6)
    assert np.array_equal(nearest(nodes, dirs[:500]), ang.argmin(axis=1))


def test_depth_four_against_the_thesis():
    """2562 nodes as the thesis'; the maximum error matches its 2.65°, our mean over uniform directions is
    1.52° where it states 1.15° (its averaging is not given; docs/perception.md says so)."""
    err = projection_error(icosphere(4)[0], np.random.default_rng(0).standard_normal((20_000, 3)))
    assert abs(err.max() - 2.65) < 0.1
    assert 1.45 < err.mean() < 1.6


def test_attention_shifts_when_the_rules_predict():
    cfg = AttentionConfig()  # w_h 0.7, w_i 0.15, threshold 0.9, decay 0.2
    sphere = EgoSphere(cfg)
    a, b = sphere.nodes[0], sphere.nodes[100]
    # by hand: the attended node habituates h_n = 1 - (1 - w_h)^n; inhibited at the first n with h_n > 0.9
    n_h = next(n for n in range(1, 50) if 1 - (1 - cfg.habituation_weight) ** n > cfg.habituation_threshold)
    assert n_h == 2  # 0.7, then 0.91
    # after inhibition i recovers as 1 - (1 - w_i)^k: the strong stimulus (1.0) outweighs the weak one (0.5,
    # itself inhibited after its own n_h iterations) again once i_k > 0 = B's inhibited value, i.e. right away,
    # and is attended again while B is inhibited
    attended = [sphere.update(np.array([a, b]), np.array([1.0, 0.5])) for _ in range(6)]
    assert attended[:n_h] == [0] * n_h  # the most salient node first
    assert attended[n_h] == 100  # inhibition of return: attention shifts at iteration n_h + 1
    assert attended[n_h + 1] == 100  # B while A's inhibition recovers: 0.15 < 0.5
    assert attended[n_h + 2] == 0  # B inhibited in turn (after its n_h iterations), A's i = 0.2775 > 0
    # A again at the 6th (its reported 1 - 0.85^3 = 0.386 > B's 0.15 * 0.5), habituated again: inhibited
    assert attended[5] == 0 and sphere.inhibition[0] == 0.0
    assert sphere.inhibition[100] == pytest.approx(1 - (1 - cfg.inhibition_weight) ** 2)


def test_forgetting_decays_a_stimulus_that_stops():
    sphere = EgoSphere(AttentionConfig(decay=0.2))
    sphere.update(np.array([sphere.nodes[5]]), np.array([1.0]))
    for _ in range(3):
        sphere.update(np.zeros((0, 3)), np.zeros(0))
    assert sphere.saliency[5] == pytest.approx(0.8**3)


def test_bad_parameters_are_refused():
    with pytest.raises(UsageError, match="invalid ego-sphere depth 9: use 0 to 7"):
        icosphere(9)
    with pytest.raises(UsageError, match="invalid attention decay 1.5: use a number from 0 to 1"):
        AttentionConfig(decay=1.5).validate()
    assert math.isclose(AttentionConfig().to_dict()["habituation_weight"], 0.7)
