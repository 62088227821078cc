"""`sensorimotor replay INPUT ...`: a session (MCAP or dataset sessions) and model overlays -> Rerun."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from sensorimotor.console import QUIET_HELP, guarded, out_console, plural, safe
from sensorimotor.errors import UsageError


def _size(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 1e5 else f"{n / 1e3:.1f} KB"


@guarded
def replay_command(input: Path, session: list[str], models: list[Path], out: Path | None, spawn: bool,
                   serve: bool, port: int, force: bool, quiet: bool, trail: int) -> None:
    if sum([out is not None, spawn, serve]) > 1:
        raise UsageError("choose one of -o/--out, --spawn and --serve")
    if not 0 < port < 65536:
        raise UsageError(f"invalid port {port}: use 1 to 65535")
    if trail < 0:
        raise UsageError(f"invalid trail {trail}: use 0 (none) or a number of frames")
    mode = "spawn" if spawn else "serve" if serve else "save"
    _check_paths(Path(input), [Path(m) for m in models])  # before Rerun, PyArrow and skops are imported

    from sensorimotor.replay.recording import ReplayConfig, replay

    cfg = ReplayConfig(Path(input), tuple(session), tuple(Path(m) for m in models), out, mode, port, force, trail)

    def done(sid: str) -> None:
        if not quiet:
            out_console.print(f"replayed session {safe(sid)}")

    result = replay(cfg, on_session=done)
    if mode == "save":
        out_console.print(f"wrote {safe(result.out)} ({plural(len(result.sessions), 'session')}, {_size(result.size)})")
    elif mode == "serve":
        out_console.print(f"serving {plural(len(result.sessions), 'session')} on 127.0.0.1 only: open it with\n"
                          f"  rerun {result.url}\nCtrl-C stops the server.")
        try:
            while True:
                time.sleep(1)
        except KeyboardInterrupt:
            for rec in result.streams:
                rec.disconnect()
            out_console.print("stopped")


def _check_paths(input: Path, pairs: list[Path]) -> None:
    """The usage errors that need no heavy import: a missing input, a pair that is not a folder with pair.json."""
    from sensorimotor.errors import InputFileError

    if not input.exists():
        raise InputFileError(f"{input}: no such file or dataset folder")
    from sensorimotor.training.cli import check_pair_folder

    for pair in pairs:
        check_pair_folder(pair)


def register(app: typer.Typer) -> None:
    """Add the `replay` command to `app`."""

    @app.command("replay")
    def replay_cmd(
        input: Path = typer.Argument(..., help="An MCAP session log or a dataset folder."),
        session: list[str] = typer.Option([], "--session", "-s",
                                          help="Dataset session id to replay (repeatable; default: all)."),
        pairs: list[Path] = typer.Option([], "--pair", "-p", metavar="PAIR",
                                         help="Pair folder (from `train`) to overlay; repeatable."),
        old_models: list[Path] = typer.Option([], "--models", "-m", hidden=True,
                                              help="Old spelling of --pair (kept for one release)."),
        out: Path | None = typer.Option(None, "-o", "--out",
                                        help="Output .rrd (default: next to the input, a.mcap -> a.rrd)."),
        spawn: bool = typer.Option(False, "--spawn", help="Open a native Rerun viewer instead of writing a file."),
        serve: bool = typer.Option(False, "--serve", help="Serve over gRPC on 127.0.0.1 and print the URL."),
        port: int = typer.Option(9876, "--port", help="Port of --serve."),
        force: bool = typer.Option(False, "--force", help="Overwrite the output file."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help=QUIET_HELP),
        trail: int = typer.Option(25, "--trail", help="Frames of the effector's fading trail (0 = none)."),
    ) -> None:
        """Replay sessions in Rerun: the robot, markers, camera, joints, segments, and model predictions.

        INPUT is a session log (.mcap; poses from /tf) or a dataset folder (poses by
        forward kinematics of the stored joints; one recording per session, all in one
        .rrd). Each --pair's predicted S*(t) is shown beside the observed S(t) with its
        per-frame error; several pairs compete (probabilities and the winner on the
        timeline).

        Examples:

          sensorimotor replay a.mcap                       # writes a.rrd

          sensorimotor replay ds --session babble-3f2a9c01b7e4 --pair pair -o s.rrd

          sensorimotor replay ds -p left_pair -p right_pair -o compete.rrd --force

          sensorimotor replay a.mcap --serve --port 9877

        then open it with: rerun rerun+http://127.0.0.1:9877/proxy
        """
        replay_command(input, session, [*pairs, *old_models], out, spawn, serve, port, force, quiet, trail)
