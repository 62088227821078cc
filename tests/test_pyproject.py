"""pyproject.toml builds without setuptools' warnings: an SPDX license string, every shipped folder a package."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_license_is_an_spdx_string_and_setuptools_can_read_it():
    cfg = _config()
    assert cfg["project"]["license"] == "MIT"
    assert "setuptools>=77" in cfg["build-system"]["requires"]  # the first to accept the string form


def test_every_folder_holding_package_data_is_listed_as_a_package():
    tool = _config()["tool"]["setuptools"]
    packages = set(tool["packages"])
    folders = {name: ROOT / path for name, path in tool["package-dir"].items()}
    for name, patterns in tool["package-data"].items():
        assert name in packages, name
        for pattern in patterns:
            assert "/" not in pattern, (name, pattern)  # data in a subfolder would be an unlisted package
    # each subfolder of a listed package that ships files is itself listed (setuptools warns otherwise)
    # (at every depth: recorder/world/models is a package of its own)
    for name, folder in folders.items():
        for sub in folder.rglob("*"):
            if sub.is_dir() and "__pycache__" not in sub.parts and any(p.is_file() for p in sub.rglob("*")
                                                                      if "__pycache__" not in p.parts):
                assert ".".join((name, *sub.relative_to(folder).parts)) in packages, sub
    assert (folders["sensorimotor.recorder"] / "world" / "models" / "nao_upper_body.xml").is_file()
