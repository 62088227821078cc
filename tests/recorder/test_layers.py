"""Inside the recorder, imports go one way through its layers (docs/layout.md):
robots -> log -> world -> perception -> behaviours -> loop -> cli; a module imports only from its own layer or
earlier ones. Read from the source with `ast`; imports under `if TYPE_CHECKING:` (annotations only) do not count."""

from __future__ import annotations

import ast
from pathlib import Path

RECORDER = Path(__file__).resolve().parents[2] / "recorder"
PREFIX = "sensorimotor.recorder"
#: layer of each top-level name below `recorder/` (a subpackage or a flat module), earliest first
LAYERS = {"robots": 0, "log": 1, "world": 2, "perception": 3, "behaviours": 4, "loop": 5, "cli": 6, "attend_cli": 6}  # attend_cli: `record attend`, split from cli.py


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes inside `if TYPE_CHECKING:` blocks."""
    inside: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", None)) == "TYPE_CHECKING":
            inside |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return inside


def _targets(node: ast.AST) -> list[str]:
    """The recorder names (dotted below `recorder`) an import statement reaches."""
    if isinstance(node, ast.ImportFrom) and node.module:
        mods = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
    elif isinstance(node, ast.Import):
        mods = [a.name for a in node.names]
    else:
        return []
    return [m[len(PREFIX) + 1:] for m in mods if m.startswith(PREFIX + ".")]


def violations(sources: dict[str, str]) -> list[str]:
    """`module -> imported` for every import that goes to a later layer; `sources` maps dotted module names
    (below `recorder`) to their source text. A module outside every layer is a violation too."""
    found = []
    for module, text in sorted(sources.items()):
        own = LAYERS.get(module.split(".")[0])
        if own is None:
            found.append(f"{module}: in no layer of {sorted(LAYERS)}")
            continue
        tree = ast.parse(text)
        skip = _type_checking_nodes(tree)
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            for target in _targets(node):
                layer = LAYERS.get(target.split(".")[0])
                if layer is not None and layer > own:
                    found.append(f"{module} -> {target}")
    return found


def _recorder_sources() -> dict[str, str]:
    out = {}
    for path in RECORDER.rglob("*.py"):
        parts = path.relative_to(RECORDER).with_suffix("").parts
        if "__pycache__" in parts or parts == ("__init__",):
            continue
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path.read_text()
    return out


def test_recorder_imports_follow_its_layers():
    sources = _recorder_sources()
    # the scan sees the packages it must (a moved folder would otherwise pass silently)
    assert {"log.schemas", "world.world", "perception.vision", "behaviours.registry", "loop.frame_loop",
            "cli"} <= set(sources)
    assert violations(sources) == []


def test_a_backward_import_is_found():
    sources = {
        "log.schemas": "from sensorimotor.recorder.world.nao import NAO\n",
        "world.scene": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                       "    from sensorimotor.recorder.perception.vision import VisionConfig\n",
        "perception.vision": "def f():\n    from sensorimotor.recorder.loop import session\n",
        "behaviours.teaching": "from sensorimotor.recorder import robots\n"
                               "from sensorimotor.recorder.world import nao\n",
        "stray": "x = 1\n",
    }
    assert violations(sources) == [
        "log.schemas -> world.nao", "log.schemas -> world.nao.NAO",
        "perception.vision -> loop", "perception.vision -> loop.session",
        f"stray: in no layer of {sorted(LAYERS)}",
    ]
