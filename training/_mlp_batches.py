"""Plain numpy minibatches for scikit-learn's MLP while our models fit: same numbers, about half the epoch time.

`MLPRegressor._fit_stochastic` takes each shuffled minibatch with `sklearn.utils._safe_indexing`, which in
scikit-learn 1.8+ first asks narwhals and `inspect.getattr_static` whether X is a dataframe, and multiplies
every layer with `safe_sparse_dot`, which first looks up the array namespace and the config. For our 128-row
batches of a few dozen float64 columns those checks cost as much as the batch's forward and backward pass
(measured on this project's 2-core machine, 44,000 rows: 0.225 -> 0.138 CPU s per epoch of self-other's
14-19-4 / 11-19-7 pair). For numpy arrays `_safe_indexing(X, idx)` with integer indices is `X[idx, ...]` and
`safe_sparse_dot(a, b)` of two 2-D arrays is `a @ b`: the same operations, so the fitted weights and the saved
files are bit-identical (tests/training/test_mlp_batches.py checks); any other input goes to scikit-learn's own
function.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

_lock = threading.Lock()
_depth = 0
_originals: dict[str, Callable[..., Any]] = {}


def _take(original: Callable[..., Any]) -> Callable[..., Any]:
    def take(X: Any, indices: Any, *args: Any, **kwargs: Any) -> Any:
        # only the call the MLP makes: rows of a numpy array by an integer array (axis 0, the default)
        if not args and not kwargs and type(X) is np.ndarray and type(indices) is np.ndarray \
                and indices.dtype.kind in "iu":
            return X[indices, ...]
        return original(X, indices, *args, **kwargs)

    take.__wrapped__ = original  # type: ignore[attr-defined]
    return take


def _dot(original: Callable[..., Any]) -> Callable[..., Any]:
    def dot(a: Any, b: Any, *args: Any, **kwargs: Any) -> Any:
        # scikit-learn's own branch for two dense 2-D arrays is `a @ b`
        if not args and not kwargs and type(a) is np.ndarray and type(b) is np.ndarray and a.ndim == 2 \
                and b.ndim == 2:
            return a @ b
        return original(a, b, *args, **kwargs)

    dot.__wrapped__ = original  # type: ignore[attr-defined]
    return dot


_PATCHES = {"_safe_indexing": _take, "safe_sparse_dot": _dot}


@contextmanager
def numpy_batches() -> Iterator[None]:
    """While inside (re-entrant, thread-safe by a depth count), the MLP module's `_safe_indexing` and
    `safe_sparse_dot` take numpy arrays directly; restored when the last user leaves. A name that this
    scikit-learn does not have is left alone."""
    global _depth
    from sklearn.neural_network import _multilayer_perceptron as mlp

    with _lock:
        if _depth == 0:
            for name, wrap in _PATCHES.items():
                if hasattr(mlp, name):
                    _originals[name] = getattr(mlp, name)
                    setattr(mlp, name, wrap(_originals[name]))
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                for name, original in _originals.items():
                    setattr(mlp, name, original)
                _originals.clear()
