"""Writing an experiment's report: Markdown tables, number formatting, verdicts, the setup section, figures."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from sensorimotor.experiments.runner import to_jsonable


def fmt(value: Any, digits: int = 3) -> str:
    """A number with `digits` significant digits (integers as they are); "–" for None/NaN."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "–"
        if value != 0 and (abs(value) >= 10 ** digits):
            return f"{value:,.0f}"
        return f"{value:.{digits}g}"
    return str(value)


def pct(value: float | None, digits: int = 1) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{100 * value:.{digits}f} %"


def table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table (cells formatted with `fmt` unless they are strings already)."""
    cells = [[c if isinstance(c, str) else fmt(c) for c in row] for row in rows]
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in cells]
    return "\n".join(lines)


def verdict(met: bool | None, target: str, measured: str, why: str = "") -> str:
    """One verdict line: the target, the measured value, and in plain words whether it was met."""
    if met is None:
        word = "**not measured**"
    else:
        word = "**met**" if met else "**missed**"
    line = f"- {target}: {word} — measured {measured}."
    return line + (f" {why}" if why else "")


def setup(config: Any, notes: Sequence[str] = ()) -> str:
    """The setup section: every parameter of the config (flattened), then free-text notes."""
    flat = _flatten(to_jsonable(config))
    rows = [(f"`{k}`", f"`{v}`") for k, v in flat]
    text = table(["parameter", "value"], rows)
    if notes:
        text += "\n\n" + "\n".join(f"- {n}" for n in notes)
    return text


def _flatten(value: Any, prefix: str = "") -> list[tuple[str, str]]:
    if isinstance(value, dict):
        out: list[tuple[str, str]] = []
        for k, v in value.items():
            out += _flatten(v, f"{prefix}.{k}" if prefix else str(k))
        return out
    if isinstance(value, list) and len(value) > 12:
        head = ", ".join(map(str, value[:6]))
        return [(prefix, f"[{head}, … ({len(value)} values)]")]
    return [(prefix, str(value))]


def pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend, with its config and cache in a private temp folder (docs/security.md)."""
    from sensorimotor.paths import use_private_matplotlib_config

    use_private_matplotlib_config()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig: Any, path: Any) -> str:
    """Save `fig` as a PNG (fixed metadata, so the same figure gives the same bytes) and close it."""
    from sensorimotor.paths import write_via_temp

    plt = pyplot()
    try:  # an exclusively created temp file beside `path`, renamed over it: never written through a planted link
        write_via_temp(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png", metadata={"Software": None}))
    finally:
        plt.close(fig)
    return str(path.name)
