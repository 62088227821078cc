"""Shared CLI plumbing: error formatting, output checks, durations, progress.

Every package's `cli.py` uses these so that all commands behave alike: one-line errors, exit 2 for
usage errors and 1 for failures, `--force` to overwrite, rich progress bars that `--quiet` silences.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import typer
from rich.console import Console
from rich.markup import escape
from typer.core import TyperArgument, TyperGroup, TyperOption

from sensorimotor.errors import OutputExistsError, SensorimotorError, UsageError

F = TypeVar("F", bound=Callable[..., Any])

# markup=False, emoji=False: paths, reasons, hints such as `sensorimotor[ray]` and a `:warning:` from a file print
# as they are; the few styled lines pass markup=True and escape what they interpolate.
err_console = Console(stderr=True, highlight=False, soft_wrap=True, markup=False, emoji=False)
out_console = Console(highlight=False, soft_wrap=True, markup=False, emoji=False)

_DURATION = re.compile(r"^\s*(\d+(?:\.\d+)?(?:[eE][+-]?\d+)?)\s*(ms|s|m|min|h)?\s*$")
#: The longest duration any command takes, whatever its spelling (`86400`, `1440m`, `24h`, `8.64e4`).
MAX_DURATION_S = 24 * 3600.0
#: The help of every `--quiet` option: it hides progress, never a result or an error.
QUIET_HELP = "No progress; results and errors still print."
#: The help of every `--duration` option (metavar DURATION).
DURATION_HELP = "Simulated duration: 90, 90s, 10m, 1h (more than 0, at most 24h)."
_UNIT_S = {None: 1.0, "s": 1.0, "ms": 1e-3, "m": 60.0, "min": 60.0, "h": 3600.0}


class PlainArgument(TyperArgument):
    """An argument shown as its metavar only: `convert [OPTIONS] INPUTS...` rather than typer's `{inputs}...`
    with a type column of `<list[Path]>`."""

    def display_type_rich(self, ctx: Any) -> str | None:
        return None

    def _usage_display_name(self) -> str:
        name = self.display_name_raw if self.required else f"[{self.display_name_raw}]"
        return name + ("..." if self.nargs != 1 else "")


#: Metavars by annotation (typer would print Python types: `<str>`, `<list[Path]>`, `<bool>` even for flags).
_METAVARS = {Path: "PATH", int: "INT", float: "NUMBER", str: "TEXT"}


def _plain_metavar(annotation: Any) -> str:
    import typing

    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) in (list, tuple) or (args and typing.get_origin(annotation) is not None):
        return _plain_metavar(args[0]) if args else "TEXT"
    return _METAVARS.get(annotation, "TEXT")


def reflow(text: str | None) -> str | None:
    """Help text with each prose paragraph on one line, for the terminal to wrap: a docstring's own line breaks
    (made for ~110 columns) would otherwise break the text raggedly at 80. Indented lines (examples), bullets
    (`- `) and typer's `\b` blocks keep their lines."""
    if not text:
        return text
    import inspect

    paragraphs = []
    for para in inspect.cleandoc(text).split("\n\n"):
        if para.startswith("\b"):
            paragraphs.append(para)
            continue
        lines: list[str] = []
        for line in para.split("\n"):
            prose = line[:1] not in ("", " ", "\t") and not line.startswith(("- ", "* "))
            if lines and prose and lines[-1][:1] not in ("", " ", "\t"):
                lines[-1] += " " + line.strip()
            else:
                lines.append(line)
        paragraphs.append("\n".join(lines))
    return "\n\n".join(paragraphs)


def plain_parameters(command: Any, ctx: Any) -> Any:
    """Give every parameter of `command` a plain metavar (none for a flag), once; return the command (its help
    reflowed, see `reflow`)."""
    if getattr(command, "_plain_parameters", False):
        return command
    command.help = reflow(command.help)
    for param in command.params:
        if isinstance(param, TyperArgument):
            if param.metavar is None:
                param.metavar = param.name.upper()
            param.__class__ = PlainArgument  # same fields; only how help shows it differs
        elif isinstance(param, TyperOption) and param.metavar is None:
            param.metavar = "" if param.is_flag else _plain_metavar(param.type_descriptor.annotation)
    option = command.get_help_option(ctx)
    if option is not None:
        option.metavar = ""
        if option.default is None:
            option.default = False
    command._plain_parameters = True
    return command


class CommandGroup(TyperGroup):
    """The click group of `sensorimotor` and of its sub-groups (`typer.Typer(cls=CommandGroup)`).

    - Usage errors (a missing `-o`, an unknown option or command, a value of the wrong type) are one line,
      like every other error, and JSON with `--log-json` (typer would draw a five-line box).
    - Help shows plain metavars (`-o PATH`, `--jobs INT`, flags without one; see `plain_parameters`).
    - The `--help` flag defaults to False rather than None: typer then skips coercing the flag on the way to a
      subcommand, which would import pydantic (0.1–0.3 s) before `sensorimotor record babble --help` answers.
    """

    def get_help_option(self, ctx: Any) -> Any:
        option = super().get_help_option(ctx)
        if option is not None:
            option.metavar = ""
            if option.default is None:
                option.default = False
        if not getattr(self, "_plain_parameters", False):
            self._plain_parameters = True
            self.help = reflow(self.help)
            for param in self.params:
                if isinstance(param, TyperOption) and param.metavar is None:
                    param.metavar = "" if param.is_flag else _plain_metavar(param.type_descriptor.annotation)
        return option

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        command = super().get_command(ctx, cmd_name)
        return command if command is None or isinstance(command, CommandGroup) else plain_parameters(command, ctx)

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        from typer._click.exceptions import ClickException, NoArgsIsHelpError
        from typer.exceptions import Abort

        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except NoArgsIsHelpError as exc:  # the group's help (rich has printed it already), not an error
            if exc.format_message().strip():
                exc.show()
            sys.exit(exc.exit_code)
        except ClickException as exc:
            root_options = []
            for arg in sys.argv[1:] if args is None else list(args):
                if not arg.startswith("-"):
                    break
                root_options.append(arg)
            if "--log-json" in root_options:  # the root's own parse failed before its callback could set it
                os.environ[LOG_JSON_ENV] = "1"
            report_error(usage_message(exc), exc.exit_code)
            sys.exit(exc.exit_code)
        except Abort:
            err_console.print("interrupted")
            sys.exit(130)
        sys.exit(rv if isinstance(rv, int) else 0)


def _suggestion(name: str, ctx: Any) -> str:
    """` (did you mean --seed?)` for an option close to a visible one (click proposes any option, hidden ones
    too, even `--out` for `--bogus`)."""
    import difflib

    if ctx is None:
        return ""
    visible = [o for p in ctx.command.params if not getattr(p, "hidden", False)
               for o in (*p.opts, *p.secondary_opts) if o.startswith("--")]
    close = difflib.get_close_matches(name, visible, n=2, cutoff=0.75)
    return f" (did you mean {' or '.join(close)}?)" if close else ""


def usage_message(exc: Any) -> str:
    """A click usage error as one line naming the command: `sensorimotor train: missing option '-o' / '--out'`."""
    text = _one_line(exc.format_message()).strip().rstrip(".")
    ctx = getattr(exc, "ctx", None)
    if type(exc).__name__ == "NoSuchOption" and getattr(exc, "option_name", None):
        text = f"No such option: {exc.option_name}" + _suggestion(exc.option_name, ctx)
    if ctx is None:
        return text
    text = text[:1].lower() + text[1:]
    return f"{ctx.command_path}: {text} (see {ctx.command_path} --help)"


# C0 and C1 control characters (ESC starts terminal escape sequences; CR and BS overwrite what was printed)
# and the Unicode bidirectional overrides that reorder how a line reads.
_UNPRINTABLE = re.compile("[\x00-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")


def safe(value: object, *, markup: bool = False) -> str:
    """`value` as text that prints as itself on a terminal: control characters shown as ``\\xNN``
    (``\\uNNNN``), and Rich markup escaped too when `markup` (for the few lines printed with markup=True).
    Wrap every value that comes from a file (ids, metadata, paths inside datasets, error messages quoting
    them) before it reaches a console."""
    text = _UNPRINTABLE.sub(lambda m: f"\\x{ord(m.group()):02x}" if ord(m.group()) < 0x100
                            else f"\\u{ord(m.group()):04x}", str(value))
    return escape(text) if markup else text


def parse_duration(text: str) -> float:
    """Parse `90`, `90s`, `1.5m`, `10m`, `1h`, `250ms`, `1e3` into seconds (> 0, at most `MAX_DURATION_S`)."""
    m = _DURATION.match(str(text))
    if not m:
        raise UsageError(f"invalid duration {text!r}: use a positive number with an optional unit ms, s, m or h "
                         "(e.g. 90, 90s, 10m, 1h)")
    seconds = float(m.group(1)) * _UNIT_S[m.group(2)]
    if seconds <= 0:
        raise UsageError(f"invalid duration {text!r}: it must be greater than 0")
    if not seconds <= MAX_DURATION_S:  # one bound for every spelling (1e9 and 100000000h alike)
        raise UsageError(f"invalid duration {text!r}: at most 24h ({MAX_DURATION_S:g} s)")
    return seconds


def plural(n: int, word: str, words: str | None = None) -> str:
    """`1 session`, `2 sessions` (`words`: an irregular plural)."""
    return f"{n} {word if n == 1 else (words or word + 's')}"


def check_output(path: Path, force: bool, *, kind: str = "file") -> Path:
    """Refuse to overwrite `path` unless `force`; check that its folder exists and can be written."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"output {kind} {str(path)!r} exists: pass --force to overwrite it")
    return check_parent(path)


def check_parent(path: Path) -> Path:
    """The one rule of every command that writes: the output's parent folder must exist (none is created, so a
    typo in a path fails at once instead of growing a tree of folders) and be writable."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        what = "is a file" if parent.exists() else "does not exist"
        raise UsageError(f"cannot write {str(path)!r}: folder {str(parent)!r} {what}")
    if not _writable(parent):
        raise UsageError(f"cannot write {str(path)!r}: folder {str(parent)!r} is not writable")
    return path


def _writable(folder: Path) -> bool:
    import os

    return os.access(folder, os.W_OK | os.X_OK)


LOG_JSON_ENV = "SENSORIMOTOR_LOG_JSON"


def log_json_enabled() -> bool:
    """Whether `--log-json` was given (the root CLI sets the variable, so worker processes see it too)."""
    return os.environ.get(LOG_JSON_ENV) == "1"


def emit_json(record: dict[str, Any]) -> None:
    """One JSON object per line on stderr."""
    sys.stderr.write(json.dumps({"time": round(time.time(), 3), **record}, default=str) + "\n")
    sys.stderr.flush()


def report_error(message: str, code: int) -> None:
    """Print one error line to stderr (JSON with `--log-json`)."""
    if log_json_enabled():
        emit_json({"level": "error", "message": message, "exit_code": code})
    else:
        err_console.print(f"[bold red]error:[/] {safe(message, markup=True)}", markup=True)


def warn(message: str) -> None:
    """One warning line on stderr (JSON with `--log-json`); the command goes on."""
    if log_json_enabled():
        emit_json({"level": "warning", "message": message})
    else:
        err_console.print(f"[bold yellow]warning:[/] {safe(message, markup=True)}", markup=True)


def fail(message: str, code: int = 1) -> None:
    """Print one line to stderr (JSON with `--log-json`) and exit."""
    report_error(message, code)
    raise typer.Exit(code)


def note(message: str) -> None:
    """One line of information on stderr (JSON with `--log-json`), e.g. that a command waits for a lock."""
    if log_json_enabled():
        emit_json({"level": "info", "message": message})
    else:
        err_console.print(f"[yellow]note:[/] {safe(_one_line(message), markup=True)}", markup=True)


def guarded(func: F) -> F:
    """Turn the project's exceptions into one-line messages and exit codes (2 usage, 1 failure)."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except SensorimotorError as exc:
            fail(_one_line(str(exc)), exc.exit_code)
        except OSError as exc:  # the file system said no (permissions, disk full, ...): not a bug, one line too
            where = f"{exc.filename}: " if exc.filename else ""
            fail(f"{where}{exc.strerror or exc}", 1)
        except KeyboardInterrupt:
            err_console.print("interrupted")
            raise typer.Exit(130) from None

    return wrapper  # type: ignore[return-value]


def _one_line(text: str) -> str:
    return " ".join(text.split()) if "\n" in text else text


#: The progress field that says how a task ended ("interrupted", "failed", ...), for work that returns normally
#: without finishing (a recording stopped by Ctrl-C): `progress.update(task, outcome="interrupted")`.
OUTCOME = "outcome"


def outcome(task: dict[str, Any], final: bool) -> str:
    """How a task's progress line names its state: running, or at the end done/interrupted/failed/refused/stopped
    (stopped: it ended short of its total with no reason given)."""
    if not final:
        return "running"
    if task["fields"].get(OUTCOME):
        return str(task["fields"][OUTCOME])
    total = task["total"]
    return "done" if total is None or task["completed"] >= total else "stopped"


class LineProgress(ABC):
    """`rich.progress.Progress`'s small interface used here, as whole lines: at most one per task every
    `every_s` seconds and a last one per task on exit. Subclasses say how a line is written."""

    def __init__(self, every_s: float = 1.0):
        self.every_s = every_s
        self._tasks: dict[int, dict[str, Any]] = {}

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, exc_type: type | None, *exc: object) -> None:
        # The last line says how the work ended: "done" only for work that finished.
        if exc_type is None:
            ended = None
        elif issubclass(exc_type, KeyboardInterrupt):
            ended = "interrupted"
        elif issubclass(exc_type, UsageError):
            ended = "refused"
        else:
            ended = "failed"
        for task_id, t in self._tasks.items():
            if t["ended"]:
                continue  # its last line was written when it finished
            if ended is not None and not t["fields"].get(OUTCOME):
                t["fields"][OUTCOME] = ended
            self._emit(task_id, final=True)

    def add_task(self, description: str, total: float | None = None, **fields: Any) -> int:
        task_id = len(self._tasks)
        now = time.monotonic()
        self._tasks[task_id] = {"task": description, "total": total, "completed": 0, "fields": fields,
                                "start": now, "last": now if self.every_s > 1 else 0.0, "ended": False}
        return task_id

    def update(self, task_id: int, *, completed: float | None = None, advance: float | None = None,
               total: float | None = None, **fields: Any) -> None:
        t = self._tasks[task_id]
        if completed is not None:
            t["completed"] = completed
        if advance is not None:
            t["completed"] += advance
        if total is not None:
            t["total"] = total
        t["fields"].update(fields)
        if t["ended"]:
            return
        if t["total"] is not None and t["completed"] >= t["total"] and not fields.get(OUTCOME):
            # Finished: its last line now, with its own time (not the time until the whole command ends, which
            # made the stages of an experiment add up to several times its total).
            self._emit(task_id, final=True)
            t["ended"] = True
        elif time.monotonic() - t["last"] >= self.every_s:
            self._emit(task_id)

    def advance(self, task_id: int, advance: float = 1) -> None:
        self.update(task_id, advance=advance)

    def _emit(self, task_id: int, final: bool = False) -> None:
        t = self._tasks[task_id]
        t["last"] = time.monotonic()
        self.write(t, final, round(t["last"] - t["start"], 3))

    @abstractmethod
    def write(self, task: dict[str, Any], final: bool, elapsed_s: float) -> None:
        """Write one progress line for `task` (its last one when `final`)."""


class JsonProgress(LineProgress):
    """Progress as JSON lines on stderr (`--log-json`), at most one per task per second."""

    def write(self, task: dict[str, Any], final: bool, elapsed_s: float) -> None:
        fields = {k: v for k, v in task["fields"].items() if k != OUTCOME}
        emit_json({"level": "info", "event": outcome(task, final) if final else "progress", "task": task["task"],
                   "completed": task["completed"], "total": task["total"], "elapsed_s": elapsed_s, **fields})


class PlainProgress(LineProgress):
    """Progress when stderr is not a terminal (CI logs, pipes): plain lines, whole, every 30 s and at the end,
    instead of a bar that the log would cut at 80 columns."""

    def __init__(self, every_s: float = 30.0):
        super().__init__(every_s)

    def write(self, task: dict[str, Any], final: bool, elapsed_s: float) -> None:
        total = f"/{task['total']:g}" if task["total"] is not None else ""
        info = " ".join(str(v).strip() for k, v in task["fields"].items() if k != OUTCOME and str(v).strip())
        state = outcome(task, final)
        sys.stderr.write(f"{task['task']}: {state}, {task['completed']:g}{total} in {elapsed_s:.1f} s"
                         + (f"  {' '.join(info.split())}" if info else "") + "\n")
        sys.stderr.flush()


def make_progress(quiet: bool = False, *, transient: bool = False) -> Any:
    """A rich Progress with bar, rate and ETA on stderr; JSON lines with `--log-json`; plain whole lines when
    stderr is not a terminal; nothing when `quiet`."""
    if log_json_enabled() and not quiet:
        return JsonProgress()
    if not quiet and not err_console.is_terminal:
        return PlainProgress()
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    return Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        console=err_console,
        disable=quiet,
        transient=transient,
    )


def print_table(table: Any) -> None:
    """Print a rich table on stdout; when stdout is not a terminal, as wide as its content (a log or a pipe
    has no width: rich would assume 80 columns and wrap every cell)."""
    if out_console.is_terminal:
        out_console.print(table)
        return
    from rich.measure import Measurement

    width = Measurement.get(out_console, out_console.options.update(max_width=10_000), table).maximum
    # Console.print(width=) cannot exceed the console's own width: print through one as wide as the table.
    Console(file=out_console.file, width=max(1, width), highlight=False, markup=False, emoji=False,
            soft_wrap=True).print(table)


def is_tty() -> bool:
    return sys.stderr.isatty()
