"""No import inside a recorder function hides a cycle: when module A imports B inside a function, B must not
import A (directly or through other modules) at its top level. Read from the source with `ast`."""

from __future__ import annotations

import ast
from pathlib import Path

RECORDER = Path(__file__).resolve().parents[2] / "recorder"
PREFIX = "sensorimotor.recorder."


def _imports() -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """module -> recorder modules it imports at top level, and inside functions."""
    top: dict[str, set[str]] = {}
    inner: dict[str, set[str]] = {}
    for path in RECORDER.glob("*.py"):
        name = path.stem
        top[name], inner[name] = set(), set()
        tree = ast.parse(path.read_text())
        functions = [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
        nested = {id(n) for f in functions for n in ast.walk(f) if n is not f}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                mods = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            else:
                continue
            found = {m[len(PREFIX):].split(".")[0] for m in mods if m.startswith(PREFIX)}
            found |= {a.name for a in getattr(node, "names", []) if node.__class__ is ast.ImportFrom
                      and node.module == "sensorimotor.recorder"}
            (inner if id(node) in nested else top)[name] |= found - {name}
    return top, inner


def _reaches(top: dict[str, set[str]], start: str, goal: str) -> bool:
    seen, todo = set(), [start]
    while todo:
        m = todo.pop()
        if m == goal:
            return True
        if m not in seen:
            seen.add(m)
            todo += top.get(m, ())
    return False


def test_no_function_level_import_hides_a_cycle():
    top, inner = _imports()
    assert "frame_loop" in top and "registry" in top["frame_loop"]  # the scan sees the modules it must
    hidden = sorted(f"{a} -> {b}" for a, bs in inner.items() for b in bs if _reaches(top, b, a))
    assert hidden == []
