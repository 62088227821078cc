"""`replay ... --web`: Rerun's web viewer and the recording served on 127.0.0.1 only.

rerun-sdk 0.41's `serve_web_viewer` has no bind address, so the `rerun` binary serves both: `rerun --serve-web
--bind 127.0.0.1 --port GRPC --web-viewer-port WEB FILE.rrd` (its gRPC server holds the recording, its HTTP
server the viewer; both listen on 127.0.0.1, tested by the listening sockets). The replay is written to a private
temp folder first; the server runs until `stop` (Ctrl-C in the CLI), then the folder is removed.
"""

from __future__ import annotations

import subprocess
import time
import urllib.parse
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from sensorimotor.errors import ReplayError

BIND_IP = "127.0.0.1"


@dataclass
class WebServer:
    """A running web viewer: its URL and process."""

    url: str
    process: subprocess.Popen

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def check_port_free(port: int, what: str) -> None:
    """Refuse a busy port in one line before the server tries it."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((BIND_IP, port))
        except OSError as exc:
            raise ReplayError(f"{what} port {port} on {BIND_IP} is in use ({exc.strerror or exc}): pass a free one "
                              f"with {'--web-port' if what == 'web' else '--port'}") from None


def serve_web(rrd: Path, grpc_port: int, web_port: int, *, wait_s: float = 30.0) -> WebServer:
    """Serve `rrd` and the web viewer on 127.0.0.1; returns once the viewer's page answers.

    Raises:
        ReplayError: a port in use, or the server did not come up (its last output line in the message).
    """
    from sensorimotor.replay.recording import rerun_executable
    from sensorimotor.replay.rerun_env import rerun_env

    if grpc_port == web_port:
        raise ReplayError(f"--port and --web-port are both {grpc_port}: give two different ports")
    check_port_free(grpc_port, "gRPC")
    check_port_free(web_port, "web")
    cmd = [rerun_executable(), "--serve-web", "--bind", BIND_IP, "--port", str(grpc_port),
           "--web-viewer-port", str(web_port), str(rrd)]
    log = rrd.parent / "rerun.log"  # a file, not a pipe: a long-running server's log would fill a pipe
    with open(log, "w") as f:
        proc = subprocess.Popen(cmd, env=rerun_env(), stdin=subprocess.DEVNULL, stdout=f, stderr=f)
    grpc = f"rerun+http://{BIND_IP}:{grpc_port}/proxy"
    server = WebServer(f"http://{BIND_IP}:{web_port}/?url={urllib.parse.quote(grpc, safe='')}", proc)
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            err = log.read_text(errors="replace").strip().splitlines()
            raise ReplayError(f"the Rerun web server stopped: {err[-1][:200] if err else f'exit {proc.returncode}'}")
        try:
            with urllib.request.urlopen(f"http://{BIND_IP}:{web_port}/", timeout=1) as r:  # noqa: S310 - loopback
                if r.status == 200:
                    return server
        except OSError:
            time.sleep(0.2)
    server.stop()
    raise ReplayError(f"the Rerun web server did not answer on {BIND_IP}:{web_port} within {wait_s:g} s")
