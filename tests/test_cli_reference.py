"""docs/cli.md is generated from the commands (scripts/cli_reference.py) and kept current by this test."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("cli_reference", ROOT / "scripts" / "cli_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_docs_cli_md_is_current():
    text = _script().render()
    assert (ROOT / "docs" / "cli.md").read_text() == text, \
        "docs/cli.md is stale: run .venv/bin/python scripts/cli_reference.py"


def test_the_reference_covers_every_command_and_every_visible_option():
    import typer

    from sensorimotor.cli import app

    text = _script().render()

    def walk(group, prefix):
        for name, cmd in group.commands.items():
            yield [*prefix, name], cmd
            if getattr(cmd, "commands", None):
                yield from walk(cmd, [*prefix, name])

    for path, cmd in walk(typer.main.get_command(app), []):
        assert f"## `sensorimotor {' '.join(path)}`" in text, path
        for p in cmd.params:
            if p.param_type_name == "option" and not p.hidden and p.name != "help":
                assert f"`{p.opts[0]}`" in text, (path, p.opts)
    assert "`--models`" in text and "hidden from `--help`" in text  # old spellings: named, not documented


def test_every_link_of_the_readme_and_the_docs_resolves_inside_the_project():
    """A page never cites a file the project does not have (docs/datasets.md cited reference/LEROBOT_V3.md)."""
    import re

    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for page in pages:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text()):
            if target.startswith(("http://", "https://", "#", "mailto:")):
                continue
            path = (page.parent / target.split("#")[0]).resolve()
            assert path.exists() and ROOT in path.parents, (page.name, target)
        assert "reference/" not in page.read_text().replace("docs/cli.md", ""), page.name


def test_the_readme_leads_with_the_two_commands_and_names_every_session_kind():
    text = (ROOT / "README.md").read_text()
    assert len(text) < 8000  # the rest lives in docs/
    assert text.index("make demo") < text.index("sensorimotor record babble")
    for kind in ("babble", "teach", "trajectory", "demo", "explore"):
        assert f"record {kind}" in text, kind
