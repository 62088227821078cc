"""`sensorimotor replay INPUT ...`: a session (MCAP or dataset sessions) and model overlays -> Rerun."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from sensorimotor.console import guarded, out_console, safe
from sensorimotor.errors import UsageError


def _size(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 1e5 else f"{n / 1e3:.1f} KB"


@guarded
def replay_command(input: Path, session: list[str], models: list[Path], out: Path | None, spawn: bool,
                   serve: bool, port: int, force: bool, quiet: bool, trail: int, web: bool = False,
                   web_port: int = 9090) -> None:
    from sensorimotor.replay.recording import ReplayConfig, replay

    if sum([out is not None, spawn, serve, web]) > 1:
        raise UsageError("choose one of -o/--out, --spawn, --serve and --web")
    for flag, p in (("port", port), ("web port", web_port)):
        if not 0 < p < 65536:
            raise UsageError(f"invalid {flag} {p}: use 1 to 65535")
    if web:
        _web(input, session, models, port, web_port, quiet, trail)
        return
    if trail < 0:
        raise UsageError(f"invalid trail {trail}: use 0 (none) or a number of frames")
    mode = "spawn" if spawn else "serve" if serve else "save"
    cfg = ReplayConfig(Path(input), tuple(session), tuple(Path(m) for m in models), out, mode, port, force, trail)

    def done(sid: str) -> None:
        if not quiet:
            out_console.print(f"replayed session {safe(sid)}")

    result = replay(cfg, on_session=done)
    if mode == "save":
        out_console.print(f"wrote {safe(result.out)} ({len(result.sessions)} session(s), {_size(result.size)})")
    elif mode == "serve":
        out_console.print(f"serving {len(result.sessions)} session(s) on 127.0.0.1 only: open it with\n"
                          f"  rerun {result.url}\nCtrl-C stops the server.")
        try:
            while True:
                time.sleep(1)
        except KeyboardInterrupt:
            for rec in result.streams:
                rec.disconnect()
            out_console.print("stopped")


def _web(input: Path, session: list[str], models: list[Path], port: int, web_port: int, quiet: bool,
         trail: int) -> None:
    """Write the replay to a private temp folder and serve it with the web viewer on 127.0.0.1 until Ctrl-C."""
    import shutil
    import tempfile

    from sensorimotor.replay.recording import ReplayConfig, replay
    from sensorimotor.replay.web import check_port_free, serve_web

    check_port_free(port, "gRPC"), check_port_free(web_port, "web")  # before the replay's work
    tmp = Path(tempfile.mkdtemp(prefix="sensorimotor-web-"))
    try:
        rrd = tmp / "replay.rrd"
        result = replay(ReplayConfig(Path(input), tuple(session), tuple(Path(m) for m in models), rrd, "save",
                                     port, False, trail),
                        on_session=None if quiet else lambda sid: out_console.print(f"replayed session {safe(sid)}"))
        server = serve_web(rrd, port, web_port)
        import signal

        def _stop(signum: int, frame: object) -> None:
            raise KeyboardInterrupt  # SIGTERM stops the server as Ctrl-C does (and never orphans it)

        previous = signal.signal(signal.SIGTERM, _stop)
        try:
            out_console.print(f"serving {len(result.sessions)} session(s) on 127.0.0.1 only: open\n  {server.url}\n"
                              "in a browser (over SSH: ssh -L {0}:127.0.0.1:{0} -L {1}:127.0.0.1:{1} HOST). "
                              "Ctrl-C stops the server.".format(web_port, port))
            while server.process.poll() is None:
                time.sleep(0.5)
            raise UsageError(f"the Rerun web server stopped (exit {server.process.returncode})")
        except KeyboardInterrupt:
            out_console.print("stopped")
        finally:
            server.stop()
            signal.signal(signal.SIGTERM, previous)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def register(app: typer.Typer) -> None:
    """Add the `replay` command to `app`."""

    @app.command("replay")
    def replay_cmd(
        input: Path = typer.Argument(..., help="An MCAP session log or a dataset folder."),
        session: list[str] = typer.Option([], "--session", "-s",
                                          help="Dataset session id to replay (repeatable; default: all)."),
        models: list[Path] = typer.Option([], "--models", "-m",
                                          help="Model-pair artifact folder to overlay (repeatable)."),
        out: Path | None = typer.Option(None, "-o", "--out",
                                        help="Output .rrd (default: next to the input, a.mcap -> a.rrd)."),
        spawn: bool = typer.Option(False, "--spawn", help="Open a native Rerun viewer instead of writing a file."),
        serve: bool = typer.Option(False, "--serve", help="Serve over gRPC on 127.0.0.1 and print the URL."),
        port: int = typer.Option(9876, "--port", help="Port of --serve (the gRPC server of --web)."),
        web: bool = typer.Option(False, "--web", help="Serve Rerun's web viewer and the replay on 127.0.0.1 only "
                                 "and print the URL (a headless machine, an SSH tunnel); Ctrl-C stops it."),
        web_port: int = typer.Option(9090, "--web-port", help="HTTP port of --web's viewer page."),
        force: bool = typer.Option(False, "--force", help="Overwrite the output file."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="Print only the result."),
        trail: int = typer.Option(25, "--trail", help="Frames of the effector's fading trail (0 = none)."),
    ) -> None:
        """Replay sessions in Rerun: the robot, markers, camera, joints, segments, and model predictions.

        INPUT is an MCAP log (poses from /tf) or a dataset folder (poses by forward kinematics of the
        stored joints; one recording per session, all in one .rrd). Each --models pair's predicted
        S*(t) is shown beside the observed S(t) with its per-frame error; several pairs compete
        (probabilities and the winner on the timeline).

        Examples:

          sensorimotor replay a.mcap                       # writes a.rrd

          sensorimotor replay ds --session babble-3f2a9c01b7e4 --models model -o s.rrd

          sensorimotor replay ds -m left_pair -m right_pair -o compete.rrd --force

          sensorimotor replay a.mcap --serve --port 9877    # then: rerun rerun+http://127.0.0.1:9877/proxy

          sensorimotor replay a.mcap --web --web-port 9090  # then open the printed http://127.0.0.1:9090/... URL
        """
        replay_command(input, session, models, out, spawn, serve, port, force, quiet, trail, web, web_port)
