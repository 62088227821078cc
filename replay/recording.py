"""`replay(config)`: sessions (+ model overlays) -> Rerun recordings, one per session.

Each session gets its own `RecordingStream` (application ``sensorimotor_replay``, recording_id = the
session id). Output modes:

- ``save`` (default): each recording is written into the system temp dir, then they are merged into the
  one ``.rrd`` (``rerun rrd merge``, which keeps the recordings apart) and moved into place, so a failed
  replay never leaves a partial output;
- ``spawn``: a native viewer (never in tests or CI);
- ``serve``: a gRPC server bound to 127.0.0.1 (`rr.GrpcServerSink(bind_ip="127.0.0.1")`); further sessions
  connect to it as clients. The URL is returned for the CLI to print.

For an MCAP input with models, the file is converted into a temporary dataset in the system temp dir
(`sensorimotor.datasets.convert`) so that the overlays use exactly the transitions the dataset builds;
the temporary dataset is deleted afterwards. Without models, an MCAP is read directly (poses from `/tf`).

Rerun's analytics stay off for every call (`rerun_env`: the `rerun` binary runs with a private config that
disables them; the in-process SDK collects none).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sensorimotor.errors import InputFileError, ReplayError, UsageError
from sensorimotor.paths import write_via_temp
from sensorimotor.replay.rerun_env import analytics_off, rerun_env
from sensorimotor.replay.sources import SessionData, check_mcap, load_dataset_session, load_mcap

APP_ID = "sensorimotor_replay"
MODES = ("save", "spawn", "serve")
BIND_IP = "127.0.0.1"
RRD_MAGIC = b"RRF2"  # the first bytes of every .rrd rerun-sdk 0.41 writes


@dataclass(frozen=True)
class ReplayConfig:
    """What to replay and where.

    Attributes:
        input: an MCAP session log or a dataset folder.
        sessions: dataset session ids (empty: every session; for an MCAP: empty or its own id).
        models: model-pair artifact directories whose simulations are overlaid.
        out: the ``.rrd`` (mode ``save``); default: next to the input (``a.mcap`` -> ``a.rrd``, ``ds/`` -> ``ds.rrd``).
        mode: ``save``, ``spawn`` or ``serve``.
        port: gRPC port of ``serve``.
        force: overwrite an existing output.
        trail: frames of the effector's fading trail (0 = none).
        annotations: static 3D points/segments logged into every session's recording (`annotations.Annotation`).
    """

    input: Path
    sessions: tuple[str, ...] = ()
    models: tuple[Path, ...] = ()
    out: Path | None = None
    mode: str = "save"
    port: int = 9876
    force: bool = False
    trail: int = 25
    annotations: tuple[Any, ...] = ()


@dataclass
class ReplayResult:
    """What a replay produced: the output path (save), the server URL (serve), the sessions and streams."""

    sessions: list[str]
    out: Path | None = None
    url: str | None = None
    size: int = 0
    streams: list[Any] = field(default_factory=list)


def default_output(path: Path) -> Path:
    """``a.mcap`` -> ``a.rrd``; a dataset folder ``ds`` -> ``ds.rrd`` beside it."""
    path = Path(path)
    return path.with_suffix(".rrd") if path.is_file() else path.parent / f"{path.name.rstrip('/')}.rrd"


def rerun_executable() -> str:
    """The `rerun` binary bundled with rerun-sdk, else the venv's own `rerun` next to the interpreter, else the
    one on PATH (the venv need not be activated)."""
    try:
        import rerun_cli

        candidates = [Path(rerun_cli.__file__).parent / "rerun"]
    except ImportError:
        candidates = []
    candidates.append(Path(sys.executable).parent / "rerun")
    for exe in candidates:
        if exe.is_file() and os.access(exe, os.X_OK):
            return str(exe)
    found = shutil.which("rerun")
    if not found:
        raise ReplayError("the rerun binary is not installed (pip install rerun-sdk==0.41.0)")
    return found


def viewer_for_spawn() -> str:
    """The viewer executable for ``spawn``, or one line saying why no viewer can start here (checked first:
    without a display the viewer dies and the SDK would wait seconds, then drop the data)."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ReplayError("no Rerun viewer can start: there is no display (neither DISPLAY nor WAYLAND_DISPLAY is "
                          "set); write a file with -o and open it with `rerun FILE` where there is one, or use --serve")
    try:
        return rerun_executable()
    except ReplayError:
        raise ReplayError("no Rerun viewer can start: no rerun executable in rerun-sdk, next to "
                          f"{sys.executable} or on PATH (pip install rerun-sdk==0.41.0)") from None


@contextmanager
def _sources(cfg: ReplayConfig, tmp: Path) -> Iterator[tuple[list[Callable[[], SessionData]], Any, list[str]]]:
    """Yield (session loaders, dataset or None, session ids)."""
    path = Path(cfg.input)
    if path.is_dir():
        from sensorimotor.datasets import open_dataset

        ds = open_dataset(path)
        ids = list(cfg.sessions) or ds.session_ids
        unknown = [s for s in ids if s not in ds.session_ids]
        if unknown:
            raise UsageError(f"unknown session {unknown[0]!r} in dataset {str(path)!r}: available sessions are "
                             f"{', '.join(ds.session_ids) or 'none'}")
        if not ids:
            raise UsageError(f"dataset {str(path)!r} has no session to replay")
        yield [lambda s=s: load_dataset_session(ds, s) for s in ids], ds, ids
        return
    check_mcap(path)
    data = load_mcap(path)
    if cfg.sessions and list(cfg.sessions) != [data.session]:
        raise UsageError(f"unknown session {cfg.sessions[0]!r} in {str(path)!r}: the file holds session "
                         f"{data.session}")
    ds = None
    if cfg.models:
        from sensorimotor.datasets import ConvertConfig, convert, open_dataset

        report = convert(ConvertConfig(inputs=(path,), out=tmp / "dataset"))
        if report.failed:
            raise InputFileError(report.failed[0].reason or f"{path}: cannot be converted")
        ds = open_dataset(tmp / "dataset")
        if data.session not in ds.session_ids:  # the id rule changed upstream: follow the dataset
            data.session = ds.session_ids[0]
    yield [lambda: data], ds, [data.session]


def _load_pairs(models: Sequence[Path], ds: Any) -> list[Any]:
    if not models:
        return []
    from sensorimotor.training import load_pair

    return [load_pair(Path(m), dataset=ds) for m in models]


def replay(cfg: ReplayConfig, *, on_session: Callable[[str], None] | None = None) -> ReplayResult:
    """Replay `cfg.input` (see the module docstring).

    Raises:
        UsageError: bad mode, unknown session, output exists without `force`.
        InputFileError: unreadable input. ArtifactError / FeatureError: a model that cannot be used.
        ReplayError: the recording cannot be written.
    """
    import rerun as rr

    from sensorimotor.console import check_output
    from sensorimotor.paths import check_replace, has_magic
    from sensorimotor.replay.annotations import log_annotations
    from sensorimotor.replay.blueprint import build_blueprint
    from sensorimotor.replay.egosphere import log_egosphere
    from sensorimotor.replay.image_overlays import log_image_overlays
    from sensorimotor.replay.overlays import compute_overlays, log_overlays
    from sensorimotor.replay.scene import log_scene

    if cfg.mode not in MODES:
        raise UsageError(f"unknown replay mode {cfg.mode!r}: choose one of {', '.join(MODES)}")
    for a in cfg.annotations:
        a.check()
    out = None
    viewer = viewer_for_spawn() if cfg.mode == "spawn" else None
    if cfg.mode == "save":
        if not Path(cfg.input).exists():
            raise InputFileError(f"{cfg.input}: no such file or dataset folder")
        out = Path(cfg.out) if cfg.out else default_output(Path(cfg.input))
        if out.is_dir():
            raise UsageError(f"cannot write {str(out)!r}: it is a folder; give a file name such as session.rrd")
        out = check_output(out, cfg.force)
        check_replace(out, force=cfg.force, kind="Rerun recording (.rrd file)",
                      is_kind=lambda p: has_magic(p, RRD_MAGIC), inputs=[cfg.input, *cfg.models])
    tmp = Path(tempfile.mkdtemp(prefix="sensorimotor-replay-"))
    result = ReplayResult([])
    try:
        with _sources(cfg, tmp) as (loaders, ds, ids):
            pairs = _load_pairs(cfg.models, ds)
            labels = [str(m) for m in cfg.models]
            parts = []
            for i, (load, sid) in enumerate(zip(loaders, ids)):
                data = load()
                ovs, comp = compute_overlays(ds, data.session, pairs, labels, (data.frame, data.t_ns)) \
                    if pairs else ([], None)
                rec = rr.RecordingStream(APP_ID, recording_id=data.session)
                if cfg.mode == "save":
                    parts.append(tmp / f"{i:04d}.rrd")
                    rec.save(parts[-1])
                elif cfg.mode == "spawn":
                    with analytics_off():
                        rr.spawn(connect=True, executable_path=viewer, recording=rec)
                else:
                    if i == 0:
                        _check_port_free(cfg.port)
                        try:
                            rec.set_sinks(rr.GrpcServerSink(bind_ip=BIND_IP, port=cfg.port))
                        except Exception as exc:  # rerun raises assorted errors; the user gets one line
                            raise ReplayError(f"cannot serve on {BIND_IP}:{cfg.port}: "
                                              f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
                        result.url = f"rerun+http://{BIND_IP}:{cfg.port}/proxy"
                    else:
                        rec.set_sinks(rr.GrpcSink(result.url))
                info = log_scene(rec, data, trail=cfg.trail)
                log_annotations(rec, cfg.annotations)
                roots = log_overlays(rec, ovs, comp)
                log_image_overlays(rec, data, info.camera_path, ovs)
                log_egosphere(rec, data)
                rec.send_blueprint(build_blueprint(info.camera_path, overlay_paths=roots,
                                                   competition=comp is not None, joints=info.joints))
                rec.flush()
                if cfg.mode == "save":
                    rec.disconnect()
                else:
                    result.streams.append(rec)
                result.sessions.append(data.session)
                if on_session:
                    on_session(data.session)
        if out is not None:
            _write(parts, out, tmp)
            result.out, result.size = out, out.stat().st_size
        return result
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _check_port_free(port: int) -> None:
    """Refuse a busy port in one line before Rerun tries it (it prints Rust errors, then raises)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((BIND_IP, port))
        except OSError as exc:
            raise ReplayError(f"port {port} on {BIND_IP} is in use ({exc.strerror or exc}; another `replay --serve`?): "
                              "pass --port with a free port") from None


def _write(parts: list[Path], out: Path, tmp: Path) -> None:
    """Merge the per-session files into `out` (atomically, via a file in `tmp`)."""
    if len(parts) == 1:
        merged = parts[0]
    else:
        merged = tmp / "merged.rrd"
        proc = subprocess.run([rerun_executable(), "rrd", "merge", *map(str, parts), "-o", str(merged)],
                              capture_output=True, text=True, env=rerun_env())
        if proc.returncode != 0 or not merged.is_file():
            last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            raise ReplayError(f"cannot merge the session recordings: rerun rrd merge failed ({last})")
    try:  # copied to an exclusively created temp file beside `out`, then renamed: never written through a link
        write_via_temp(out, lambda dst: shutil.copyfile(merged, dst))
    except OSError as exc:
        raise ReplayError(f"cannot write {str(out)!r}: {exc.strerror or exc}") from None
