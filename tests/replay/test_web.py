"""`replay --web`: Rerun's web viewer and the recording on 127.0.0.1 only, the URL printed, Ctrl-C stops it, a
busy port is one line; in headless Chromium (skipped where it is not installed) the page shows a 3D view."""

from __future__ import annotations

import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.recorder.loop.frame_loop import record
from sensorimotor.recorder.loop.session import BabbleConfig

SCRIPT = str(Path(sys.executable).parent / "sensorimotor")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> list[str]:
    """Local addresses (hex, /proc/net/tcp{,6}) of the sockets listening on `port`."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.rsplit(":", 1)
            if state == "0A" and int(p, 16) == port:
                out.append(addr)
    return out


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    path = tmp_path_factory.mktemp("web") / "a.mcap"
    record(BabbleConfig(arm="left", strategy="rw", duration=2.0, seed=0), path)
    return path


@pytest.fixture()
def served(session):
    grpc, web = _free_port(), _free_port()
    proc = subprocess.Popen([SCRIPT, "replay", str(session), "--web", "--port", str(grpc), "--web-port", str(web),
                             "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "CI": "true"})
    # The URL line, waited for at most 90 s (a reader thread: a blocking readline alone could wait forever for a
    # server that never prints, as seen at load average ~25)
    lines: queue.Queue = queue.Queue()
    proc.lines = []  # everything it printed, for the tests

    def read() -> None:
        for ln in proc.stdout:
            proc.lines.append(ln)
            lines.put(ln)

    proc.reader = threading.Thread(target=read, daemon=True)
    proc.reader.start()
    url = None
    deadline = time.monotonic() + 90
    while url is None and (left := deadline - time.monotonic()) > 0:
        try:
            line = lines.get(timeout=left)
        except queue.Empty:
            break
        if line.strip().startswith("http://"):
            url = line.strip()
    assert url is not None, proc.stderr.read()
    yield proc, url, grpc, web
    if proc.poll() is None:  # SIGTERM first: replay stops its `rerun` server (a SIGKILL would orphan it)
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_serves_on_loopback_only_and_stops_on_ctrl_c_or_sigterm(served, stop):
    proc, url, grpc, web = served
    assert url.startswith(f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy")
    with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=5) as r:
        assert r.status == 200 and b"Rerun" in r.read()
    for port in (grpc, web):
        addrs = _listening(port)
        assert addrs and all(a == "0100007F" for a in addrs), (port, addrs)  # 127.0.0.1 only, no IPv6/any
    proc.send_signal(stop)
    proc.wait(timeout=30)
    proc.reader.join(timeout=10)
    out = "".join(proc.lines)
    assert "stopped" in out
    time.sleep(0.5)
    assert _listening(grpc) == [] and _listening(web) == []


def test_a_busy_port_is_one_line(session, one_line):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        busy = s.getsockname()[1]
        res = CliRunner().invoke(app, ["replay", str(session), "--web", "--web-port", str(busy)])
    one_line(res, 1, f"web port {busy} on 127.0.0.1 is in use", "--web-port")


def _web_screenshot():
    """scripts/web_screenshot.py (Chromium driven through its DevTools pipe), loaded by path."""
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "scripts" / "web_screenshot.py"
    spec = importlib.util.spec_from_file_location("web_screenshot", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, mod)  # its dataclasses look their module up there
    spec.loader.exec_module(sys.modules[spec.name])
    return sys.modules[spec.name]


def _session_span(path: Path) -> tuple[int, int, int]:
    """(frames, first and last message time ns) of a session log, read with the `mcap` package's own reader (not
    the project's): one `/robot/joint_states` message per frame, at its simulated time; the last message of the
    file may come after the last frame (the `/log` line that ends the session, at the session's duration)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        times = [(c.topic, m.log_time) for _, c, m in make_reader(f).iter_messages()]
    frames = [t for topic, t in times if topic == "/robot/joint_states"]
    return len(frames), min(t for _, t in times), max(t for _, t in times)


@pytest.mark.skipif(shutil.which("chromium") is None and shutil.which("chromium-browser") is None,
                    reason="no chromium installed (scripts/chromium.sh installs Debian's chromium with apt)")
def test_headless_chromium_screenshot_is_not_blank_and_the_timeline_spans_the_session(served, session, tmp_path):
    """Screenshots every 2 s until the viewport shows the recording (bounded: 150 s; ~20-50 s here under load),
    instead of Chromium's --screenshot, which fired while the wasm bundle was still loading. Then the viewer's
    own state (the page's `WebHandle.viewer_state()`: its open recordings, their timelines' ranges, the time
    cursor) must hold the session's whole length: `sim_time` from the first to the last message of the MCAP file
    (as the file itself says: the session-end log line at 2.0 s) and `frame` 0 .. that time's frame."""
    import numpy as np
    from PIL import Image

    web = _web_screenshot()
    _, url, _, _ = served
    n, t0, t1 = _session_span(session)
    assert n == 50 and (t0, t1) == (0, 2_000_000_000)  # 2 s at 25 fps: frames at 0 .. 1.96 s, the end at 2 s
    last = round(t1 * 25 / 1e9)  # the frame of the last message (the replay's frame of a log line)

    def loaded(st) -> bool:  # everything arrived: the span stops growing once the last frame is in
        return st.loading == 0 and any(r.timelines.get("sim_time") and r.timelines["sim_time"].end == t1
                                       for r in st.recordings)

    shot = tmp_path / "web.png"
    res = web.screenshot(url, shot, web.view_drawn, timeout=150, state_until=loaded)
    img = np.asarray(Image.open(shot).convert("RGB"), float)
    assert res.ok, f"the viewport is still blank after {res.seconds:.0f} s and {res.shots} screenshots"
    assert img.shape == (800, 1280, 3)
    view = img[web.VIEWPORT]
    assert view.std() > 8  # the robot's grey shapes on the light background
    assert res.state is not None, "the page exposed no viewer state (window._handle)"
    assert res.state.version == "0.41.0"  # the protobuf layout read is this version's
    recs = [r for r in res.state.recordings if "sim_time" in r.timelines]
    assert len(recs) == 1, res.state
    rec = recs[0]
    assert rec.store_id.startswith("Recording:")
    frame, sim = rec.timelines["frame"], rec.timelines["sim_time"]
    why = f"viewer state read {res.state_seconds:.0f} s after the page was opened: {rec}"
    assert (frame.start, frame.end) == (0, last), why
    assert (sim.start, sim.end) == (t0, t1), why
    assert rec.cursor is not None and rec.cursor[0] in ("frame", "sim_time")
    lo, hi = (0, last) if rec.cursor[0] == "frame" else (t0, t1)
    assert lo <= rec.cursor[1] <= hi


def test_the_viewer_state_reader_on_a_captured_state():
    """The protobuf reader on a `viewer_state()` captured from Rerun 0.41's web viewer in Chromium
    (tests/data/rerun041_viewer_state.bin, 325 bytes), of a recording `t`/`abc` holding 50 points logged at
    `time` = 0, 0.1, ..., 4.9 s (and the SDK's own `log_time`): its range and cursor come back as logged."""
    web = _web_screenshot()
    raw = (Path(__file__).resolve().parents[1] / "data" / "rerun041_viewer_state.bin").read_bytes()
    st = web.viewer_timelines(raw)
    assert st.version == "0.41.0" and st.loading == 0
    assert [r.store_id for r in st.recordings] == ["Recording:t:abc"]
    tl = st.recordings[0].timelines
    assert set(tl) == {"log_time", "time"}
    assert (tl["time"].start, tl["time"].end) == (0, 4_900_000_000)
    assert 0 < tl["log_time"].end - tl["log_time"].start < 10**9  # wall clock ns: logged within a second
    assert st.recordings[0].cursor == ("time", 4_900_000_000)  # the viewer follows to the end
    with pytest.raises(ValueError):
        web.viewer_timelines(raw[:40])  # cut inside a field


def test_the_blank_check_tells_a_blank_view():
    """The check itself: a uniform page (as while loading) is not drawn, a page with shapes in the view is."""
    import numpy as np

    web = _web_screenshot()
    page = np.full((800, 1280, 3), 245, np.uint8)
    page[:, :200] = 30  # the side panel drawn before any data arrives
    assert not web.view_drawn(page)
    loading = np.full((800, 1280, 3), 15, np.uint8)
    loading[300:312, 560:700] = 200  # a progress bar and text on the dark loading page
    assert not web.view_drawn(loading)
    page[200:400, 400:600] = 120  # shapes in the viewport
    assert web.view_drawn(page)
