"""The statistics of the competition experiments, against direct computations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from sensorimotor.experiments.stats import (bootstrap_ci, cohens_d, confusion, holm, p_text, paired_d, t_test,
                                            unit_effect, window_means)


def test_t_test_is_students_two_tailed():
    rng = np.random.default_rng(0)
    a, b = rng.normal(1.0, 1.0, 40), rng.normal(1.5, 2.0, 55)
    r = t_test(a, b)
    # by hand: pooled variance
    sp = ((len(a) - 1) * a.var(ddof=1) + (len(b) - 1) * b.var(ddof=1)) / (len(a) + len(b) - 2)
    t = (a.mean() - b.mean()) / np.sqrt(sp * (1 / len(a) + 1 / len(b)))
    assert r["t"] == pytest.approx(t, rel=1e-12) and r["df"] == 93
    assert r["p"] == pytest.approx(2 * stats.t.sf(abs(t), 93), rel=1e-9)
    assert p_text(0.0) == "< 1e-300" and p_text(0.000123456) == "0.000123"


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 3), min_size=1, max_size=40), st.integers(1, 6), st.integers(0, 10_000))
def test_window_means_by_brute_force(steps, window, seed):
    frames = np.cumsum([5] + [s + 1 for s in steps[1:]])  # sorted, with gaps
    errors = np.random.default_rng(seed).random((len(frames), 2))
    ends, means = window_means(frames, errors, window)
    expected_ends = [f for f in frames if f >= frames[0] + window - 1]
    assert ends.tolist() == expected_ends
    for e, m in zip(ends, means):
        inside = (frames > e - window) & (frames <= e)
        np.testing.assert_allclose(m, errors[inside].mean(axis=0), rtol=1e-12)


def test_confusion_rows_are_percent_of_the_actual_class():
    actual = ["a", "a", "a", "b", "b", "c"]
    predicted = ["a", "b", "a", "b", "b", "a"]
    c = confusion(actual, predicted, ["a", "b", "c"])
    assert c["counts"] == [[2, 1, 0], [0, 2, 0], [1, 0, 0]]
    np.testing.assert_allclose(c["percent"], [[200 / 3, 100 / 3, 0], [0, 100, 0], [100, 0, 0]])
    assert c["accuracy"] == pytest.approx(4 / 6) and c["n"] == 6
    empty = confusion(["a"], ["a"], ["a", "b"])
    assert np.isnan(empty["percent"][1]).all() and empty["percent"][0] == [100.0, 0.0]


def test_bootstrap_ci_is_the_percentile_interval_of_seeded_resamples():
    x = np.random.default_rng(1).normal(3.0, 2.0, 8)
    r = bootstrap_ci(x, n=500, level=0.9, rng=np.random.default_rng(7))
    # by hand, with the same generator draws
    idx = np.random.default_rng(7).integers(0, len(x), size=(500, len(x)))
    boots = x[idx].mean(axis=1)
    assert r["estimate"] == pytest.approx(x.mean())
    assert r["low"] == pytest.approx(np.percentile(boots, 5)) and r["high"] == pytest.approx(np.percentile(boots, 95))
    assert r["low"] < x.mean() < r["high"] and r["n_units"] == 8
    # the same seed, the same interval; another seed, another one
    assert bootstrap_ci(x, n=500, level=0.9, rng=np.random.default_rng(7)) == r
    assert bootstrap_ci(x, n=500, level=0.9, rng=np.random.default_rng(8))["low"] != r["low"]
    assert bootstrap_ci([1.0])["low"] is None


def test_bootstrap_ci_covers_the_true_mean_about_as_often_as_its_level():
    rng = np.random.default_rng(0)
    cover = []
    for _ in range(200):
        ci = bootstrap_ci(rng.normal(2.0, 1.0, 30), n=400, rng=rng)
        cover.append(ci["low"] <= 2.0 <= ci["high"])
    assert 0.88 <= np.mean(cover) <= 0.99


def test_effect_sizes_against_direct_formulas():
    a, b = np.array([1.0, 2.0, 3.0, 4.0]), np.array([2.0, 4.0, 6.0])
    sp = np.sqrt((3 * a.var(ddof=1) + 2 * b.var(ddof=1)) / 5)
    assert cohens_d(a, b) == pytest.approx((a.mean() - b.mean()) / sp)
    d = np.array([0.5, 1.0, 1.5])
    assert paired_d(d) == pytest.approx(1.0 / 0.5)
    assert cohens_d([1.0], b) is None and paired_d([1.0, 1.0]) is None
    e = unit_effect([1.0, 1.0, 2.0], [2.0, 1.5, 1.0], np.random.default_rng(0), n=200)
    assert e["mean_diff"] == pytest.approx((1.0 + 0.5 - 1.0) / 3) and e["share_positive"] == pytest.approx(2 / 3)


def test_holm_against_statsmodels_style_step_down():
    p = [0.01, 0.04, 0.03, 0.005]
    r = holm(p, alpha=0.05)
    # by hand: sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 -> 0.02, 0.03, 0.06, 0.04 -> monotone 0.02, 0.03,
    # 0.06, 0.06
    np.testing.assert_allclose(r["adjusted"], [0.03, 0.06, 0.06, 0.02])
    assert r["reject"] == [True, False, False, True]
    assert holm([0.9, 0.8])["adjusted"] == [1.0, 1.0]


def test_bootstrap_diff_and_strokes():
    from sensorimotor.experiments.stats import bootstrap_diff, strokes

    a, b = np.array([1.0, 2.0, 3.0]), np.array([5.0, 6.0, 8.0, 9.0])
    r = bootstrap_diff(a, b, n=300, rng=np.random.default_rng(3))
    g = np.random.default_rng(3)
    boots = a[g.integers(0, 3, (300, 3))].mean(axis=1) - b[g.integers(0, 4, (300, 4))].mean(axis=1)
    assert r["estimate"] == pytest.approx(-5.0) and r["low"] == pytest.approx(np.percentile(boots, 2.5))
    assert r["high"] == pytest.approx(np.percentile(boots, 97.5)) and r["high"] < 0 and r["d"] == cohens_d(a, b)
    # a back and forth of 3 cycles, 10 frames per stroke, with noise below the hysteresis
    t = np.arange(60)
    x = 0.03 * np.abs(((t / 10.0) % 2) - 1) + np.random.default_rng(0).normal(0, 0.001, 60)
    ids = strokes(x, tol=0.005)
    # each reversal found within 3 frames of the true turning point (10, 20, ...)
    assert ids.max() == 5 and all(10 <= np.flatnonzero(ids == k)[0] - 10 * (k - 1) <= 13 for k in range(1, 6))
    assert strokes([]).tolist() == []
