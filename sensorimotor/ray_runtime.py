"""The local Ray runtime we start for `--engine ray` when `RAY_ADDRESS` is not set (DESIGN §9, §10).

- Its temporary files (sessions, logs, sockets) and its authentication token live in one private folder in the
  system temp dir (mode 0700, random name), removed at exit; nothing goes to `~/.ray` or `/tmp/ray`. Ray 2.60
  turns token authentication on for a new local cluster and writes a generated token to `~/.ray/auth_token`;
  we write our own random token into the private folder first and point Ray at it (`RAY_AUTH_MODE=token`,
  `RAY_AUTH_TOKEN_PATH`), so every request to the runtime's gRPC servers must carry it.
- Its node address is 127.0.0.1 and its dashboard is off. Ray (measured with 2.60.0 and 2.61.0) has no
  setting that confines its gRPC servers: the GCS, the raylet (two servers), every core worker (the driver
  included) listen on all interfaces (``::``) and the runtime-env agent on the host's address. `listeners`
  finds them from the runtime's processes; `start` prints them once. The token is what protects them.
"""

from __future__ import annotations

import atexit
import os
import secrets
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sensorimotor.paths import private_tempdir

#: Loopback addresses: a listener on one of these is confined.
LOOPBACK = ("127.0.0.1", "::1")


@dataclass(frozen=True)
class Listener:
    """A listening TCP socket of a runtime process."""

    pid: int
    process: str
    ip: str
    port: int

    def __str__(self) -> str:
        host = f"[{self.ip}]" if ":" in self.ip else self.ip
        return f"{self.process} on {host}:{self.port}"


def runtime_processes() -> list[Any]:
    """This process and its descendants (`psutil.Process`): a local runtime's GCS, raylet, agents and workers."""
    import psutil

    me = psutil.Process()
    return [me, *me.children(recursive=True)]


def listeners() -> list[Listener]:
    """Every listening TCP socket of this process (named "driver") and its descendants."""
    import psutil

    out = []
    for p in runtime_processes():
        try:
            name = "driver" if p.pid == os.getpid() else p.name()  # this process: a core worker too
            conns = p.net_connections(kind="inet")
        except psutil.Error:  # a worker that ended meanwhile
            continue
        for c in conns:
            if c.status == psutil.CONN_LISTEN:
                out.append(Listener(p.pid, name, c.laddr.ip, c.laddr.port))
    return sorted(out, key=lambda item: (item.process, item.port))


def unconfined(found: list[Listener]) -> list[Listener]:
    """The listeners of `found` that are not on a loopback address."""
    return [item for item in found if item.ip not in LOOPBACK]


_folder: Path | None = None
_noted = False


def private_folder() -> Path | None:
    """The private folder of the runtime started by `start` (None before)."""
    return _folder


def start(ray: Any, cpus: int) -> list[Listener]:
    """Start a local runtime of `cpus` CPUs in a private temp folder with our own token; returns the listeners
    that Ray leaves beyond loopback (printed once per process)."""
    global _folder, _noted
    folder = private_tempdir("sensorimotor-ray-")
    _folder = folder
    # Registered before ray.init, so it runs after Ray's own atexit shutdown (atexit is last in, first out).
    atexit.register(shutil.rmtree, folder, True)
    token = folder / "auth_token"
    fd = os.open(token, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(32))
    os.environ["RAY_AUTH_MODE"] = "token"  # the runtime's processes inherit these
    # Ray starts its workers at nice +15 (raylet `worker_niceness`), meant to keep a cluster node's own services
    # responsive; here the workers are the work, and at +15 a busy machine starves them (the local engine's
    # workers run at the caller's priority). A value the user set stays.
    os.environ.setdefault("RAY_worker_niceness", "0")
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)
    # Ray read its config when it was imported: make this process see token mode and our token too (what Ray's
    # own `authentication_token_setup._enable_token_auth` does).
    from ray._raylet import AuthenticationTokenLoader, Config

    Config.initialize("")
    AuthenticationTokenLoader.instance().reset_cache()
    # Ray makes its temp dir world-writable (mode 0777): a folder inside ours, which stays 0700, keeps it private.
    ray.init(_node_ip_address="127.0.0.1", include_dashboard=False, _temp_dir=str(folder / "ray"), num_cpus=cpus,
             configure_logging=True, logging_level="WARNING", log_to_driver=True)
    wide = unconfined(listeners())
    if wide and not _noted:
        _noted = True
        from sensorimotor.console import note

        note(f"the local Ray runtime (Ray {ray.__version__}) listens beyond 127.0.0.1 and Ray has no setting to "
             f"confine it: {', '.join(map(str, wide))} (and each worker on [::]); token authentication protects "
             "them (token in a private temp folder); set RAY_ADDRESS for a cluster of your own, or use "
             "--engine local")
    return wide
