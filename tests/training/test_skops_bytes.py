"""Reproducible model files: the same fit gives the same .skops bytes in another process (other ids, another
hash seed, later), and the canonical file loads to the same estimator."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import skops.io as sio

from sensorimotor.training import ModelPair, load_pair, save_pair
from sensorimotor.training._skops_bytes import SCHEMA, canonical

HERE = Path(__file__).parent

# Fits and saves a pair in a fresh interpreter: its objects live at other addresses than this process's.
SAVE = """
import sys, warnings
sys.path.insert(0, sys.argv[1])
from conftest import linear_transitions
from sensorimotor.training import ModelPair, save_pair
for backend in ("knn", "mlp"):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pair = ModelPair.fit(linear_transitions(300, history=2), backend=backend,
                             params={"max_iter": 15, "n_neighbors": 3}, random_state=0, name="p")
    save_pair(pair, sys.argv[2] + "/" + backend)
"""


def _fit(backend: str) -> ModelPair:
    from conftest import linear_transitions  # tests/training/conftest.py (the fixture's function)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ModelPair.fit(linear_transitions(300, history=2), backend=backend,
                             params={"max_iter": 15, "n_neighbors": 3}, random_state=0, name="p")


@pytest.fixture(autouse=True)
def _conftest_importable(monkeypatch):
    monkeypatch.syspath_prepend(str(HERE))


def test_another_process_writes_the_same_bytes(tmp_path):
    """One fresh interpreter (another hash seed, other addresses, a later second) saves both backends' pairs."""
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    (tmp_path / "there").mkdir()
    subprocess.run([sys.executable, "-c", SAVE, str(HERE), str(tmp_path / "there")], check=True, env=env,
                   capture_output=True)
    for backend in ("knn", "mlp"):
        here = save_pair(_fit(backend), tmp_path / "here" / backend)
        for name in ("forward.skops", "inverse.skops", "pair.json"):
            assert (here / name).read_bytes() == (tmp_path / "there" / backend / name).read_bytes(), (backend, name)
        # skops alone does not: its member names are object addresses (the reason for `canonical`)
        raw = zipfile.ZipFile(io.BytesIO(sio.dumps(_fit(backend).forward))).namelist()
        assert any(len(n.split(".")[0]) > 8 for n in raw if n != SCHEMA)


@pytest.mark.parametrize("backend", ["knn", "mlp"])
def test_canonical_file_loads_the_same_estimator(tmp_path, backend):
    pair = _fit(backend)
    raw = sio.dumps(pair.forward)
    canon = canonical(raw)
    with zipfile.ZipFile(io.BytesIO(canon)) as z:
        names = z.namelist()
        assert names[-1] == SCHEMA and all(i.date_time == (1980, 1, 1, 0, 0, 0) for i in z.infolist())
        members = sorted(int(n.split(".")[0]) for n in names[:-1])
        assert members == list(range(len(names) - 1))
        ids = []

        def walk(node):
            if isinstance(node, dict):
                ids.extend([node["__id__"]] if "__id__" in node and "__loader__" in node else [])
                for v in node.values():
                    walk(v)
            elif isinstance(node, list):
                for v in node:
                    walk(v)

        walk(json.loads(z.read(SCHEMA)))
        assert sorted(set(ids)) == list(range(len(set(ids))))  # renumbered 0..n-1, first seen first
    with zipfile.ZipFile(io.BytesIO(raw)) as z:  # the same number of members: none dropped, none duplicated
        assert len(z.namelist()) == len(names)
    a = sio.loads(raw, trusted=sio.get_untrusted_types(data=raw))
    b = sio.loads(canon, trusted=sio.get_untrusted_types(data=canon))
    X = np.random.default_rng(0).normal(size=(40, a.n_features_in_))
    np.testing.assert_array_equal(a.predict(X), b.predict(X))
    np.testing.assert_array_equal(pair.forward.predict(X), b.predict(X))
    # and through the artifact API (sha256 in pair.json, the trusted-type checks)
    loaded = load_pair(save_pair(pair, tmp_path / "m"))
    np.testing.assert_array_equal(loaded.forward.predict(X), pair.forward.predict(X))


def test_a_layout_it_does_not_know_is_left_as_it_is():
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr(SCHEMA, json.dumps({"__loader__": "NdArrayNode", "__id__": 7, "file": "7.npy"}))
        z.writestr("7.npy", b"x")
        z.writestr("extra.bin", b"y")  # a member the schema does not name
    assert canonical(buf.getvalue()) == buf.getvalue()
