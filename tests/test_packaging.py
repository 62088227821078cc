"""The package layout: our `sensorimotor.datasets` never shadows Hugging Face's `datasets`."""

from __future__ import annotations

import importlib
import subprocess
import sys


def test_hugging_face_datasets_and_ours_import_side_by_side():
    hf = importlib.import_module("datasets")  # installed by the test extra
    ours = importlib.import_module("sensorimotor.datasets")
    assert hf is not ours
    assert hasattr(hf, "load_dataset")
    assert ours.__name__ == "sensorimotor.datasets"
    assert "site-packages" in (hf.__file__ or "")


def test_a_fresh_interpreter_in_the_repo_root_gets_hugging_face_datasets(tmp_path):
    # An installed user's view: a fresh interpreter outside the source tree.
    code = "import datasets, sensorimotor.datasets as o; print(hasattr(datasets, 'load_dataset'), o.__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=tmp_path)
    assert out.stdout.split() == ["True", "sensorimotor.datasets"]


def test_subpackages_map_to_their_folders():
    import sensorimotor.recorder as rec

    assert rec.__file__.replace("\\", "/").endswith("recorder/__init__.py")
