#!/usr/bin/env python3
"""A screenshot of a page in headless Chromium, taken once the page has drawn something (for `replay --web`).

Chromium's own `--screenshot` fires at the first load event, while Rerun's web viewer is still fetching and
compiling its wasm bundle ("Loading Application Bundle…"). Here Chromium is driven through the DevTools protocol
over a pipe (`--remote-debugging-pipe`: JSON messages ending in NUL on file descriptors 3 and 4, no port and no
websocket library): the page is opened, then screenshots are taken every `every` s until `ready(image)` says
the viewer is drawn, or `timeout` s pass.

What the viewer holds is read from the viewer itself: the page keeps its `WebHandle` as `window._handle`, whose
`viewer_state()` is the encoded `GetViewerStateResponse` of Rerun's Viewer Control API (`viewer_control.proto`:
every open recording with its timelines, their time ranges and the time cursor). It is read through
`Runtime.evaluate` and decoded here with a minimal protobuf reader (`viewer_timelines`).

    python scripts/web_screenshot.py URL out.png [--timeout 120] [--settle 40]
"""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

FLAGS = ("--headless=new", "--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--no-first-run", "--no-default-browser-check", "--disable-extensions",
         "--hide-scrollbars", "--mute-audio")


def chromium() -> str | None:
    """The Chromium executable on PATH, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


class DevTools:
    """A Chromium process and its DevTools pipe. Use as a context manager; `call` sends one command."""

    def __init__(self, exe: str, width: int, height: int, profile: Path):
        to_child_r, self._w = os.pipe()  # Chromium reads commands on fd 3
        self._r, from_child_w = os.pipe()  # and writes replies on fd 4

        def setup() -> None:  # in the child: the pipe ends onto 3 and 4 (through high numbers: they may be 3, 4)
            high = [os.dup2(to_child_r, 100), os.dup2(from_child_w, 101)]
            os.dup2(high[0], 3), os.dup2(high[1], 4)

        self.proc = subprocess.Popen([exe, *FLAGS, f"--window-size={width},{height}", "--remote-debugging-pipe",
                                      f"--user-data-dir={profile}", "about:blank"], preexec_fn=setup,
                                     stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, close_fds=False)
        os.close(to_child_r), os.close(from_child_w)
        self._buf = b""
        self._id = 0

    def call(self, method: str, params: dict | None = None, session: str | None = None,
             timeout: float = 60.0) -> dict:
        """Send a command and wait for its reply (events in between are dropped); raises RuntimeError on an error
        reply, TimeoutError when none comes in `timeout` s."""
        import select

        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        end = time.monotonic() + timeout
        while True:
            while b"\0" in self._buf:
                raw, self._buf = self._buf.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply.get("result", {})
            left = end - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                raise TimeoutError(f"no reply to {method} within {timeout} s")
            ready, _, _ = select.select([self._r], [], [], left)
            if ready:
                chunk = os.read(self._r, 1 << 20)
                if not chunk:
                    raise TimeoutError(f"Chromium closed the pipe before replying to {method}")
                self._buf += chunk

    def __enter__(self) -> DevTools:
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.call("Browser.close", timeout=5)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._w), os.close(self._r)


@dataclass
class Timeline:
    """One timeline of a recording as the viewer reports it: `start`, `end` in the timeline's unit (ns for
    duration timelines, a count for sequences), None while it holds no data."""

    name: str
    start: int | None
    end: int | None


@dataclass
class Recording:
    """One recording open in the viewer: its store id (`Recording:<app>:<id>`), timelines by name and the time
    cursor (timeline name, value) if set."""

    store_id: str
    timelines: dict[str, Timeline]
    cursor: tuple[str, int] | None


@dataclass
class ViewerState:
    """What `window._handle.viewer_state()` says: the viewer's version, the open recordings, and how many sources
    it is still loading."""

    version: str
    recordings: list[Recording]
    loading: int


@dataclass
class Shot:
    """The result of `screenshot`: drawn (the `ready` check held), seconds until then, screenshots taken, and the
    last viewer state read (None unless asked for, or when the page exposed none) and seconds until it was read."""

    ok: bool
    seconds: float
    shots: int
    state: ViewerState | None = None
    state_seconds: float | None = None


def _varint(b: bytes, i: int) -> tuple[int, int]:
    v = shift = 0
    while True:
        if i >= len(b) or shift > 63:
            raise ValueError("truncated varint")
        c = b[i]
        i += 1
        v |= (c & 0x7F) << shift
        shift += 7
        if not c & 0x80:
            return v, i


def _fields(b: bytes) -> list[tuple[int, int | bytes]]:
    """The (field number, value) pairs of one protobuf message: varints as int, length-delimited as bytes."""
    i, out = 0, []
    while i < len(b):
        key, i = _varint(b, i)
        num, wire = key >> 3, key & 7
        if wire == 0:
            v, i = _varint(b, i)
            out.append((num, v - (1 << 64) if v >= 1 << 63 else v))  # int64 two's complement
        elif wire == 2:
            n, i = _varint(b, i)
            if i + n > len(b):
                raise ValueError("truncated field")
            out.append((num, b[i:i + n]))
            i += n
        elif wire in (1, 5):
            i += 8 if wire == 1 else 4
        else:
            raise ValueError(f"unsupported wire type {wire}")
    return out


def _one(fields: list[tuple[int, int | bytes]], num: int, default: object = None) -> object:
    return next((v for n, v in fields if n == num), default)


def _timeline(b: bytes) -> tuple[str, int | None, int | None]:
    """A `ViewerTimeline` or `TimeCursor`: field 1 the `Timeline` (name = its field 1), field 3 a `TimeRange`
    (start 1, end 2) or the cursor's time (its field 1); proto3 leaves a 0 out. Returns (name, start or the
    cursor's time, end), None for an absent range."""
    f = _fields(b)
    name = _one(_fields(_one(f, 1, b"")), 1, b"").decode()
    rng = _one(f, 3)
    if rng is None:
        return name, None, None
    r = _fields(rng)
    return name, _one(r, 1, 0), _one(r, 2, 0)


def viewer_timelines(raw: bytes) -> ViewerState:
    """Decode the parts of a `GetViewerStateResponse` (Rerun 0.41's `viewer_control.proto`) this checks:
    recordings (3: store id 1, timelines 2, time cursor 3), viewer version (6) and loading sources (7)."""
    top = _fields(raw)
    recordings = []
    for num, rec in top:
        if num != 3:
            continue
        f = _fields(rec)
        tls = {}
        for n, v in f:
            if n == 2:
                name, start, end = _timeline(v)
                tls[name] = Timeline(name, start, end)
        cur = _one(f, 3)
        cursor = None
        if cur is not None:
            name, t, _ = _timeline(cur)
            cursor = (name, t) if t is not None else None
        recordings.append(Recording(_one(f, 1, b"").decode(), tls, cursor))
    return ViewerState(_one(top, 6, b"").decode(), recordings, sum(1 for n, _ in top if n == 7))


#: JavaScript giving the viewer state as base64 (null until the viewer app has started).
_STATE_JS = ("(() => { const h = window._handle; if (!h) return null; const b = h.viewer_state(); let s = '';"
             " for (let i = 0; i < b.length; i += 8192) s += String.fromCharCode(...b.subarray(i, i + 8192));"
             " return btoa(s); })()")


def read_state(dt: DevTools, session: str) -> ViewerState | None:
    """The viewer's state, or None while the page has no started viewer."""
    r = dt.call("Runtime.evaluate", {"expression": _STATE_JS, "returnByValue": True}, session)
    value = r.get("result", {}).get("value")
    return None if not value else viewer_timelines(base64.b64decode(value))


def screenshot(url: str, out: Path, ready: Callable[[object], bool], *, timeout: float = 120.0, every: float = 2.0,
               width: int = 1280, height: int = 800, exe: str | None = None, settle: float = 0.0,
               state_until: Callable[[ViewerState], bool] | None = None) -> Shot:
    """Open `url`, take screenshots until `ready(rgb array (H, W, 3) uint8)` holds or `timeout` s pass; the last
    one is written to `out` (PNG); with `settle` > 0, one more is taken `settle` s after the page got ready (the
    recording may still be streaming in). With `state_until`, the viewer's state is then read every `every` s
    until `state_until(state)` holds or the timeout passes (the last one read is returned)."""
    import tempfile

    import numpy as np
    from PIL import Image

    exe = exe or chromium()
    if exe is None:
        raise FileNotFoundError("no chromium on PATH")
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="sensorimotor-chromium-") as profile, \
            DevTools(exe, width, height, Path(profile)) as dt:
        target = next(t["targetId"] for t in dt.call("Target.getTargets")["targetInfos"] if t["type"] == "page")
        session = dt.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        dt.call("Emulation.setDeviceMetricsOverride", {"width": width, "height": height, "deviceScaleFactor": 1,
                                                       "mobile": False}, session)
        dt.call("Page.navigate", {"url": url}, session)
        shots, ok, png = 0, False, b""
        while time.monotonic() - t0 < timeout:
            time.sleep(every)
            png = base64.b64decode(dt.call("Page.captureScreenshot", {"format": "png"}, session)["data"])
            shots += 1
            if ready(np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))):
                ok = True
                break
        took = time.monotonic() - t0
        state, state_took = None, None
        if ok and state_until is not None:
            while True:
                state = read_state(dt, session)
                if (state is not None and state_until(state)) or time.monotonic() - t0 > timeout:
                    break
                time.sleep(every)
            state_took = time.monotonic() - t0
        if ok and settle > 0:
            time.sleep(settle)
            png = base64.b64decode(dt.call("Page.captureScreenshot", {"format": "png"}, session)["data"])
            shots += 1
        Path(out).write_bytes(png)
        return Shot(ok, took, shots, state, state_took)


#: The viewport's part of a 1280×800 page of Rerun's web viewer (between the side panels, above the timeline).
VIEWPORT = (slice(60, 580), slice(220, 960))


def view_drawn(rgb: object) -> bool:
    """Rerun's viewer shows the recording: in its viewport (not the side panels, which are drawn before any data
    arrives) more than 2% of the pixels differ from the background (the median colour) by over 30 levels (sum
    of RGB). The loading screen (a small logo and progress text on a dark page) has 0.3%, an empty view 0%."""
    import numpy as np

    view = np.asarray(rgb, float)[VIEWPORT]
    background = np.median(view.reshape(-1, 3), axis=0)
    return bool((np.abs(view - background).sum(axis=2) > 30).mean() > 0.02)


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url"), ap.add_argument("out", type=Path)
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--settle", type=float, default=0.0, help="seconds to wait after the view is drawn")
    a = ap.parse_args()
    shot = screenshot(a.url, a.out, view_drawn, timeout=a.timeout, settle=a.settle,
                      state_until=lambda st: st.loading == 0 and bool(st.recordings)
                      and all(r.timelines for r in st.recordings))
    print(f"{'drawn' if shot.ok else 'NOT drawn'} after {shot.seconds:.1f} s, {shot.shots} screenshot(s): {a.out}")
    for rec in shot.state.recordings if shot.state else []:
        spans = ", ".join(f"{t.name} {t.start}..{t.end}" for t in rec.timelines.values())
        print(f"viewer {shot.state.version} after {shot.state_seconds:.1f} s: {rec.store_id}: {spans}; "
              f"cursor {rec.cursor}")
    sys.exit(0 if shot.ok else 1)
