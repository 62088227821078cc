"""The recognition rules, baselines and per-segment statistics against independent computations: the HMM filter
against the sum over every state path, the transition matrix's rows, the baselines by counting, the bootstrap
interval by its definition."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from sensorimotor.experiments import recognition_scoring as S


def test_hmm_filter_equals_the_sum_over_every_state_path():
    rng = np.random.default_rng(3)
    n, p, beta = 5, 3, 0.7
    nll = rng.normal(0, 2, size=(n, p))
    frames = np.array([0, 1, 3, 4, 7])  # gaps of 2 and 3 frames are A^2, A^3
    A = S.transition_matrix(["a", "b", "c"], {"a": 4.0, "b": 10.0, "c": 2.5},
                            {"a": {"b": 5, "c": 1}, "b": {"a": 2, "c": 0}, "c": {"a": 1, "b": 1}})
    got = S.hmm_filter(nll, frames, A, beta)
    steps = [1, *np.diff(frames)]
    for t in range(n):
        post = np.zeros(p)
        for path in itertools.product(range(p), repeat=t + 1):
            w = 1.0 / p  # the uniform start, one step before the first row
            prev = None
            for i, s in enumerate(path):
                T = np.linalg.matrix_power(A, steps[i])
                w *= (T[:, s].mean() if prev is None else T[prev, s]) * np.exp(-beta * nll[i, s])
                prev = s
            post[path[-1]] += w
        np.testing.assert_allclose(got[t], post / post.sum(), rtol=1e-9)


def test_transition_matrix_rows_stay_by_duration_and_switch_by_successors():
    A = S.transition_matrix(["a", "b", "c"], {"a": 4.0, "b": 10.0, "c": 2.0},
                            {"a": {"b": 3, "c": 1}, "b": {"a": 0, "c": 0}, "c": {"a": 9, "b": 0}})
    np.testing.assert_allclose(A.sum(axis=1), 1.0)
    np.testing.assert_allclose(np.diag(A), [0.75, 0.9, 0.5])
    # a -> b : a -> c = (3 + 1) : (1 + 1); b's successors never seen: shared equally
    assert A[0, 1] == pytest.approx(0.25 * 4 / 6) and A[0, 2] == pytest.approx(0.25 * 2 / 6)
    assert A[1, 0] == pytest.approx(A[1, 2]) == pytest.approx(0.05)
    assert A[2, 0] == pytest.approx(0.5 * 10 / 11)


def _session(errors, logdet, moving, actual, frames=None):
    names = list(logdet)
    e = np.asarray(errors, float)
    return {"candidates": names, "errors": {c: e[:, j].tolist() for j, c in enumerate(names)}, "logdet": logdet,
            "moving": moving, "actual": actual, "frames": frames or list(range(len(e))),
            "segment": [0] * len(e)}


def test_window_rules_and_the_moving_gate():
    # "b" has larger errors but a much tighter residual covariance: Mahalanobis picks a, the likelihood b
    s = _session([[1.0, 1.5]] * 4, {"a": 4.0, "b": -4.0}, [True] * 4, ["a"] * 4)
    A = np.eye(2)
    assert S.winners(s, ("mahalanobis", 1), A) == ["a"] * 4
    assert S.winners(s, ("loglik", 3), A) == ["b"] * 4
    # at rest the gated HMM takes no evidence: the uniform start stays, the first candidate wins the tie
    s = _session([[5.0, 0.0], [0.0, 7.0]], {"a": 0.0, "b": 0.0}, [True, False], ["b", "b"])
    A = S.transition_matrix(["a", "b"], {"a": 1e6, "b": 1e6}, {})
    assert S.winners(s, ("hmm-mahalanobis-moving", 1.0), A) == ["b", "b"]
    assert S.winners(s, ("hmm-mahalanobis", 1.0), A) == ["b", "a"]


def test_baselines_by_counting():
    seg = pd.DataFrame({"session": ["s1", "s1", "s2", "s3"], "action": ["x", "y", "x", "y"],
                        "target": ["o", "o", "o", "o"], "start_frame": [0, 10, 0, 0], "end_frame": [10, 40, 5, 99]})
    frames = S.class_frames(seg, ["s1", "s2"], ["x", "y"], by_target=False)
    assert frames == {"x": 15, "y": 30}
    sessions = [{"actual": ["x", "x", "x", "", "y"]}]
    b = S.baselines(frames, sessions, ["x", "y"])
    assert b["majority"] == {"class": "y", "accuracy": 0.25}
    assert b["prior"]["accuracy"] == pytest.approx(15 / 45 * 0.75 + 30 / 45 * 0.25)


def test_bootstrap_interval_by_its_definition():
    v = np.random.default_rng(1).normal(size=30)
    lo, hi = S.bootstrap_ci(v, n=500, rng=np.random.default_rng(7))
    idx = np.random.default_rng(7).integers(0, 30, size=(500, 30))
    means = v[idx].mean(axis=1)
    assert (lo, hi) == (pytest.approx(np.quantile(means, 0.025)), pytest.approx(np.quantile(means, 0.975)))
    assert lo < v.mean() < hi


def test_choose_takes_the_first_of_the_best_and_refuses_nothing_scored():
    rows = [{"rule": "a", "accuracy": 0.5}, {"rule": "b", "accuracy": 0.7}, {"rule": "c", "accuracy": 0.7}]
    assert S.choose(rows, lambda r: True)["rule"] == "b"
    assert S.choose(rows, lambda r: r["rule"] != "b")["rule"] == "c"
    from sensorimotor.errors import SensorimotorError

    with pytest.raises(SensorimotorError, match="no validation frame"):
        S.choose([{"rule": "a", "accuracy": None}], lambda r: True)


def test_erlang_chain_durations_are_negative_binomial_with_the_chains_mean():
    """Oracle: a segment entered at its first stage ends after exactly t steps with probability
    C(t−1, m−1) r^m (1−r)^(t−m), r = m / D (D = 1 / (1 − A_cc)), and goes where A sends it."""
    from math import comb

    A = S.transition_matrix(["a", "b", "c"], {"a": 12.0, "b": 30.0, "c": 8.0},
                            {"a": {"b": 5, "c": 1}, "b": {"a": 2, "c": 0}, "c": {"a": 1, "b": 1}})
    np.testing.assert_array_equal(S.erlang_chain(A, 1), A)
    m = 4
    B = S.erlang_chain(A, m)
    np.testing.assert_allclose(B.sum(axis=1), 1.0)
    for c, D in enumerate((12.0, 30.0, 8.0)):
        r = m / D
        inside = np.zeros(len(B))
        inside[c * m] = 1.0
        stay = np.zeros(len(B), bool)
        stay[c * m:(c + 1) * m] = True
        for t in range(1, 60):
            nxt = inside @ B
            left = nxt[~stay].sum()  # mass that left class c at this step
            assert left == pytest.approx(comb(t - 1, m - 1) * r ** m * (1 - r) ** (t - m) if t >= m else 0.0,
                                         abs=1e-12)
            if t == m:  # where it goes: the other classes' first stages, in proportion to A's row
                off = [d for d in range(3) if d != c]
                np.testing.assert_allclose(nxt[[d * m for d in off]] / left, A[c, off] / A[c, off].sum())
            inside = np.where(stay, nxt, 0.0)


def test_rule_names_are_read_and_bad_ones_refused_in_one_line():
    from sensorimotor.errors import SensorimotorError

    assert S.parse_rule("hmm4-loglik+motor-moving") == (4, "loglik", True, True)
    assert S.parse_rule("hmm-mahalanobis") == (1, "mahalanobis", False, False)
    assert S.parse_rule("loglik+motor") == (None, "loglik", True, False)
    for bad in ("hmm0-loglik", "hmmx-loglik", "loglik-moving", "mahalanobis+motor", "hmm-euclid"):
        with pytest.raises(SensorimotorError, match=r"^no recognition rule .*: choose one of") as e:
            S.parse_rule(bad)
        assert "\n" not in str(e.value)
    grid = S.rule_grid((1, 5), (0.1,), S.WINDOW_RULES + S.hmm_rules((1, 4)))
    assert len(grid) == 3 * 2 + 16 and ["hmm4-mahalanobis+motor-moving", 0.1] in grid


def test_motor_evidence_adds_the_inverses_command_error():
    # "a" simulates the state better, but its inverse needed a far command: with +motor "b" wins
    s = _session([[1.0, 1.2]] * 3, {"a": 0.0, "b": 0.0}, [True] * 3, ["b"] * 3)
    s["errors_motor"] = {"a": [3.0] * 3, "b": [0.5] * 3}
    s["logdet_motor"] = {"a": 0.0, "b": 1.0}
    A = S.transition_matrix(["a", "b"], {"a": 50.0, "b": 50.0}, {})
    assert S.winners(s, ("loglik", 1), A) == ["a"] * 3
    assert S.winners(s, ("loglik+motor", 1), A) == ["b"] * 3
    assert S.winners(s, ("hmm4-loglik+motor", 1.0), A)[-1] == "b"
    # the evidence by hand: ½ e² + ½ log det Σ + ½ e_M² + ½ log det Σ_M
    np.testing.assert_allclose(S._evidence(s, "loglik+motor")[0], [0.5 + 0 + 4.5 + 0, 0.72 + 0.125 + 0.5])


def _one_setting_filter(nll, frames, A, beta):
    """The filter of one setting as it was written before the batch (geometric durations): one row-vector product
    per frame."""
    n, p = nll.shape
    out = np.empty((n, p))
    alpha = np.full(p, 1.0 / p)
    gaps = np.r_[1, np.diff(frames)]
    for t in range(n):
        a = np.log(np.maximum(alpha @ np.linalg.matrix_power(A, int(gaps[t])), 1e-300)) - beta * nll[t]
        a = np.exp(a - a.max())
        alpha = a / a.sum()
        out[t] = alpha
    return out


def test_batched_filter_is_bit_identical_to_one_filter_per_setting():
    # Bit for bit, not approximately: the validate stage's winners (and results.json) must not move by a tie
    # broken differently when the settings are filtered together.
    rng = np.random.default_rng(11)
    n, p = 400, 3
    frames = np.cumsum(rng.integers(1, 4, n))
    nll = rng.gamma(2.0, 3.0, (n, p)) + 6.0 * np.eye(p)[rng.integers(0, p, n)]
    A = S.transition_matrix(["a", "b", "c"], {"a": 40.0, "b": 25.0, "c": 60.0},
                            {"a": {"b": 3, "c": 1}, "b": {"a": 2}, "c": {"a": 1, "b": 4}})
    betas = (0.01, 0.1, 1.0, 3.0)
    got = S.hmm_filter_batch(np.stack([-b * nll for b in betas]), frames, A, 1)
    assert got.shape == (len(betas), n, p)
    for j, b in enumerate(betas):
        want = _one_setting_filter(nll, frames, A, b)
        assert np.array_equal(got[j], want)
        assert np.array_equal(S.hmm_filter(nll, frames, A, b), want)
    # Erlang stages: each row of the batch is the one-setting filter of that row
    got4 = S.hmm_filter_batch(np.stack([-b * nll for b in betas]), frames, A, 4)
    for j, b in enumerate(betas):
        assert np.array_equal(got4[j], S.hmm_filter(nll, frames, A, b, 4))
        np.testing.assert_allclose(got4[j].sum(axis=1), 1.0, rtol=1e-12)


def test_winners_grid_equals_the_winners_rule_by_rule():
    rng = np.random.default_rng(5)
    n, names = 300, ["a", "b", "c"]
    true = np.repeat(rng.integers(0, 3, n // 30), 30)
    e = rng.gamma(2.0, 1.0, (n, 3)) + 2.0 * (np.arange(3)[None, :] != true[:, None])
    em = rng.gamma(2.0, 1.0, (n, 3))
    s = {"candidates": names, "errors": {c: e[:, j].tolist() for j, c in enumerate(names)},
         "errors_motor": {c: em[:, j].tolist() for j, c in enumerate(names)},
         "logdet": {"a": 0.5, "b": -0.3, "c": 0.1}, "logdet_motor": {"a": 0.0, "b": 0.2, "c": -0.4},
         "moving": (rng.random(n) > 0.2).tolist(), "frames": np.cumsum(rng.integers(1, 3, n)).tolist()}
    A = S.transition_matrix(names, {c: 30.0 for c in names}, {})
    grid = S.rule_grid((1, 5), (0.1, 1.0), S.WINDOW_RULES + S.hmm_rules((1, 4)))
    assert len(grid) == 3 * 2 + 16 * 2
    got = S.winners_grid(s, grid, A)
    assert got == [S.winners(s, tuple(r), A) for r in grid]
    # not all alike: the grid's settings do disagree somewhere, so the comparison above says something
    assert len({tuple(w) for w in got}) > 3


def test_compete_stream_simulates_each_pair_and_object_once_with_a_cache():
    from types import SimpleNamespace

    from sensorimotor.experiments.recognition import compete_stream

    rng = np.random.default_rng(2)
    calls = []

    def pair(name, shift):
        def simulate(tr):
            calls.append((name, tr.tag))
            return SimpleNamespace(error=np.abs(tr.motor_prev[:, 0]) + shift, motor=tr.motor_prev + shift)
        return SimpleNamespace(simulate_transitions=simulate, name=name, spec=SimpleNamespace(motor_dim=2),
                               info={"motor_covariance": [[4.0, 0.0], [0.0, 1.0]]})

    pairs = {"x": pair("x", 1.0), "y": pair("y", 2.0)}
    stream = {"transitions": {o: SimpleNamespace(tag=o, motor_prev=rng.normal(size=(6, 2))) for o in ("o1", "o2")}}
    four = [(f"{a}-{o}", a, o) for a in ("x", "y") for o in ("o1", "o2")]
    cache: dict = {}
    s4, m4 = compete_stream(pairs, four, stream, cache)
    s2, m2 = compete_stream(pairs, four[::-1][:2], stream, cache)  # a subset, reversed: all from the cache
    assert len(calls) == 4 and sorted(calls) == sorted((a, o) for _, a, o in four)
    fresh = compete_stream(pairs, four, stream)
    assert np.array_equal(s4, fresh[0]) and np.array_equal(m4, fresh[1])
    assert np.array_equal(s2, s4[:, [3, 2]]) and np.array_equal(m2, m4[:, [3, 2]])
    # the motor error: M* − M(t−1) = shift, in units of diag(4, 1)
    np.testing.assert_allclose(m4[:, 0], np.sqrt(1.0 / 4 + 1.0))
    np.testing.assert_allclose(m4[:, 2], np.sqrt(4.0 / 4 + 4.0))
