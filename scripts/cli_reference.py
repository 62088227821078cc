"""Write docs/cli.md, the CLI reference, from the commands themselves (their help, arguments and options).

    .venv/bin/python scripts/cli_reference.py            # rewrite docs/cli.md
    .venv/bin/python scripts/cli_reference.py --check    # exit 1 if docs/cli.md is stale (tests/test_cli_reference.py)

Hidden options (old spellings kept for one release) are listed once per command as such, not documented.
"""

from __future__ import annotations

import argparse
import inspect
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "cli.md"

INTRO = """# CLI reference

Generated from the commands by `scripts/cli_reference.py` (a test fails when this page is stale: after changing a
command, run `.venv/bin/python scripts/cli_reference.py`). `sensorimotor COMMAND --help` prints the same text.

## Conventions

- The words: a **session** is one `.mcap` log (`record ...`), a **dataset** a Parquet folder (`convert`), a **pair**
  a folder with one trained forward/inverse model pair (`train`). MJCF and URDF are robot descriptions.
- A dataset is always the positional argument `DATASET`; a pair is `PAIR`: positional where the command works on it
  (`evaluate PAIR DATASET`), `--pair/-p PAIR` where it is added to something else (`replay INPUT --pair PAIR`).
- Every output is `-o/--out PATH`; an existing output is replaced only with `--force`, and only by one of the same
  kind. No command creates a missing parent folder.
- Every duration is `--duration DURATION` (`90`, `90s`, `10m`, `1h`, `1e3`; more than 0, at most 24h).
- `--quiet/-q` hides progress, never results or errors. `--log-json` (before the command) writes progress and
  errors as JSON lines on stderr.
- Errors are one line on stderr; exit code 2 for a usage error, 1 for a failure, 130 after Ctrl-C or SIGTERM.
- Old spellings kept for one release (hidden from `--help`): `train --dataset DATASET`, `evaluate PAIR --dataset
  DATASET`, `replay --models/-m PAIR`.
"""


def _commands(group, prefix):
    for name in sorted(group.commands):
        cmd = group.commands[name]
        if getattr(cmd, "commands", None):
            yield [*prefix, name], cmd, True
            yield from _commands(cmd, [*prefix, name])
        else:
            yield [*prefix, name], cmd, False


def _help(cmd) -> str:
    from sensorimotor.console import reflow

    text = reflow(inspect.cleandoc(cmd.help or "")) or ""
    out = []
    for para in text.split("\n\n"):
        lines = para.split("\n")
        if all(ln.startswith("  ") for ln in lines if ln.strip()):  # examples: a code block
            out.append("```\n" + "\n".join(ln[2:] for ln in lines) + "\n```")
        else:
            out.append(para.replace("\\[", "[").replace("\\]", "]"))
    return "\n\n".join(out).replace("```\n\n```\n", "")


def _param_rows(cmd) -> tuple[list[str], list[str]]:
    rows, hidden = [], []
    for p in cmd.params:
        if p.name == "help":
            continue
        opts = ", ".join(f"`{o}`" for o in (*p.opts, *getattr(p, "secondary_opts", [])))
        if getattr(p, "hidden", False):
            hidden.append(opts)
            continue
        if p.param_type_name == "argument":
            name = f"`{p.metavar or p.name.upper()}`" + ("..." if p.nargs != 1 else "")
        else:
            name = opts + (f" `{p.metavar}`" if p.metavar else "")
        default = ""
        if p.param_type_name == "option" and not p.required and not p.is_flag and p.default not in (None, [], ()):
            default = f" (default: `{p.default}`)"
        required = " **required**" if p.required and p.param_type_name == "option" else ""
        help_text = " ".join((getattr(p, "help", None) or "").split()).replace("\\[", "[").replace("\\]", "]")
        cell = f"{help_text}{default}{required}".replace("|", "\\|")
        name = name.replace("|", "\\|")
        rows.append(f"| {name} | {cell} |")
    return rows, hidden


def render() -> str:
    import typer

    from sensorimotor.cli import app
    from sensorimotor.console import plain_parameters

    root = typer.main.get_command(app)
    import click

    parts = [INTRO, "## `sensorimotor`\n", _help(root), ""]
    for path, cmd, is_group in _commands(root, []):
        title = " ".join(["sensorimotor", *path])
        parts.append(f"## `{title}`\n")
        if is_group:
            parts.append(_help(cmd) + "\n")
            parts.append("Commands: " + ", ".join(f"`{n}`" for n in sorted(cmd.commands)) + ".\n")
            continue
        plain_parameters(cmd, click.Context(cmd, info_name=path[-1]))
        usage = " ".join(cmd.collect_usage_pieces(click.Context(cmd)))
        parts.append(f"```\n{title} {usage}\n```\n")
        parts.append(_help(cmd) + "\n")
        rows, hidden = _param_rows(cmd)
        if rows:
            parts.append("| argument / option | meaning |\n|---|---|\n" + "\n".join(rows) + "\n")
        if hidden:
            parts.append(f"Old spellings, hidden from `--help` and kept for one release: {', '.join(hidden)}.\n")
    return "\n".join(parts).rstrip() + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if docs/cli.md differs from the commands")
    args = ap.parse_args()
    text = render()
    if args.check:
        if not DOC.is_file() or DOC.read_text() != text:
            print(f"{DOC} is stale: run .venv/bin/python scripts/cli_reference.py", file=sys.stderr)
            sys.exit(1)
        return
    DOC.write_text(text)
    print(f"wrote {DOC} ({len(text)} characters)")


if __name__ == "__main__":
    main()
