"""Lazy re-exports for package `__init__` modules, so that importing a package's `cli` module (which imports
the package first) does not pull in scikit-learn, MuJoCo, PyArrow or Rerun.

A package lists its public names and the modules that define them in `_EXPORTS` and calls `lazy_package`;
a name is imported on first use (the documented module `__class__` hook of the Python data model).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any


class LazyPackage(types.ModuleType):
    """A package whose `_EXPORTS` (name -> defining module) are imported on first attribute access."""

    def __getattr__(self, name: str) -> Any:
        module = self.__dict__.get("_EXPORTS", {}).get(name)
        if module is None:
            raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        super().__setattr__(name, value)  # later look-ups find it directly
        return value

    def __setattr__(self, name: str, value: Any) -> None:
        # When a submodule named like an export loads (`datasets.convert` defines `convert`), the import
        # system sets `package.convert = <module>`; keep the exported function, as an eager
        # `from .convert import convert` in `__init__` would.
        if (isinstance(value, types.ModuleType) and value.__name__ == f"{self.__name__}.{name}"
                and self.__dict__.get("_EXPORTS", {}).get(name) == value.__name__):
            value = getattr(value, name)
        super().__setattr__(name, value)

    def __dir__(self) -> list[str]:
        return sorted(set(super().__dir__()) | set(self.__dict__.get("_EXPORTS", {})))


def lazy_package(name: str) -> None:
    """Make the package `name` (call it at the end of its `__init__` with `__name__`) a `LazyPackage`."""
    sys.modules[name].__class__ = LazyPackage
