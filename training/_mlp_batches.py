"""Plain numpy minibatches for scikit-learn's MLP while our models fit: same numbers, about half the epoch time.

`MLPRegressor._fit_stochastic` takes each shuffled minibatch with `sklearn.utils._safe_indexing`, which in
scikit-learn 1.8+ first asks narwhals and `inspect.getattr_static` whether X is a dataframe. For our
128-row batches of a few dozen float64 columns that check costs as much as the batch's forward and backward
pass (measured: 0.25 -> 0.11 CPU s per epoch of 44,000 rows, 14-19-4, on this project's 2-core machine).
For a numpy array and an integer index array `_safe_indexing(X, idx)` is `X[idx, ...]`, the same rows in the
same C-ordered copy, so the fitted weights are bit-identical (tests/training/test_mlp_batches.py checks);
any other input goes to scikit-learn's own function.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

_lock = threading.Lock()
_depth = 0
_original: Callable[..., Any] | None = None


def _take(original: Callable[..., Any]) -> Callable[..., Any]:
    def take(X: Any, indices: Any, *args: Any, **kwargs: Any) -> Any:
        # only the call the MLP makes: rows of a numpy array by an integer array (axis 0, the default)
        if not args and not kwargs and type(X) is np.ndarray and type(indices) is np.ndarray \
                and indices.dtype.kind in "iu":
            return X[indices, ...]
        return original(X, indices, *args, **kwargs)

    take.__wrapped__ = original  # type: ignore[attr-defined]
    return take


@contextmanager
def numpy_batches() -> Iterator[None]:
    """While inside (re-entrant, thread-safe by a depth count), the MLP module's `_safe_indexing` takes numpy
    rows directly; restored when the last user leaves. A scikit-learn without that name is left alone."""
    global _depth, _original
    from sklearn.neural_network import _multilayer_perceptron as mlp

    with _lock:
        if _depth == 0 and hasattr(mlp, "_safe_indexing"):
            _original = mlp._safe_indexing
            mlp._safe_indexing = _take(_original)
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0 and _original is not None:
                mlp._safe_indexing = _original
                _original = None
