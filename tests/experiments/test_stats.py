"""The statistics of the competition experiments, against direct computations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from sensorimotor.experiments.stats import confusion, p_text, t_test, window_means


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
