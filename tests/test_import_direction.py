"""Imports follow the data flow recorder -> datasets -> training -> replay (DESIGN §2).

Two checks, because the packages are lazy (importing `sensorimotor.datasets` alone imports none of its
modules, so a check of the package would pass whatever its modules import):

- every module of each package is imported (all of them, in one fresh interpreter per package) and nothing
  that comes later in the flow, nor MuJoCo/Rerun where they are banned, may then be loaded;
- every import statement of every module, including those inside functions (which the first check does not
  run), points backwards along the flow.
"""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FLOW = ("recorder", "datasets", "training", "replay")
#: package -> top-level modules it must never load, besides the packages after it in FLOW
HEAVY = {"recorder": ("rerun",), "datasets": ("mujoco", "rerun"), "training": ("mujoco", "rerun"), "replay": ()}

CASES = {
    # the log contract and the whole dataset package work without MuJoCo or Rerun
    "sensorimotor.recorder.log.schemas": ("mujoco", "rerun", "sensorimotor.datasets", "sensorimotor.training"),
    # the one reader of session files, used by datasets and replay
    "sensorimotor.recorder.log.log_reader": ("mujoco", "rerun", "sensorimotor.datasets", "sensorimotor.training",
                                             "sensorimotor.replay"),
    # the whole log package (writer, inspect) comes before the world: no MuJoCo, no world modules
    "sensorimotor.recorder.log.log_writer": ("mujoco", "rerun", "sensorimotor.recorder.world", "sensorimotor.datasets"),
    "sensorimotor.recorder.log.inspect": ("mujoco", "rerun", "sensorimotor.recorder.world", "sensorimotor.datasets"),
    "sensorimotor.recorder.loop.session": ("rerun", "sensorimotor.datasets", "sensorimotor.training"),
}


def _later(package: str) -> tuple[str, ...]:
    return tuple(f"sensorimotor.{p}" for p in FLOW[FLOW.index(package) + 1:])


def _modules(package: str) -> list[str]:
    return sorted(f"sensorimotor.{package}.{m.name}" for m in pkgutil.iter_modules([str(ROOT / package)]))


def _run(modules: list[str], banned: tuple[str, ...]) -> subprocess.CompletedProcess:
    code = (f"import importlib, sys\nfor m in {modules!r}: importlib.import_module(m)\n"
            f"bad = sorted({{k for k in sys.modules for b in {banned!r} if k == b or k.startswith(b + '.')}})\n"
            "print(bad); sys.exit(bool(bad))")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/")


@pytest.mark.parametrize("module", sorted(CASES))
def test_module_does_not_import_what_comes_later(module):
    res = _run([module], CASES[module])
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.parametrize("package", ["datasets", "training"])
def test_every_module_of_a_package_imports_nothing_later(package):
    modules = _modules(package)
    assert len(modules) > 5  # the check is not vacuous: the package's modules are all imported
    res = _run(modules, _later(package) + HEAVY[package])
    assert res.returncode == 0, res.stdout + res.stderr


def _imports(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
    return out


@pytest.mark.parametrize("package", FLOW)
def test_no_import_anywhere_points_forwards(package):
    banned = _later(package) + HEAVY[package] + (("sensorimotor.recorder",) if package == "training" else ())
    files = sorted((ROOT / package).rglob("*.py"))
    assert files
    bad = [f"{f.relative_to(ROOT)}:{line} imports {name}" for f in files for line, name in _imports(f)
           if any(name == b or name.startswith(b + ".") for b in banned)]
    assert bad == []


def test_the_static_check_sees_imports_inside_functions(tmp_path):
    """The check can fail: an import hidden in a function body is found."""
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from sensorimotor.replay import scene\n")
    assert _imports(f) == [(2, "sensorimotor.replay")]
