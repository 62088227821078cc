#!/usr/bin/env python3
"""A screenshot of a page in headless Chromium, taken once the page has drawn something (for `replay --web`).

Chromium's own `--screenshot` fires at the first load event, while Rerun's web viewer is still fetching and
compiling its wasm bundle ("Loading Application Bundle…"). Here Chromium is driven through the DevTools protocol
over a pipe (`--remote-debugging-pipe`: JSON messages ending in NUL on file descriptors 3 and 4, no port and no
websocket library): the page is opened, then screenshots are taken every `every` s until `ready(image)` says
the viewer is drawn, or `timeout` s pass.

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


def screenshot(url: str, out: Path, ready: Callable[[object], bool], *, timeout: float = 120.0, every: float = 2.0,
               width: int = 1280, height: int = 800, exe: str | None = None, settle: float = 0.0
               ) -> tuple[bool, float, int]:
    """Open `url`, take screenshots until `ready(rgb array (H, W, 3) uint8)` holds or `timeout` s pass; the last
    one is written to `out` (PNG); with `settle` > 0, one more is taken `settle` s after the page got ready (the
    recording may still be streaming in). Returns (ready, seconds until ready, screenshots taken)."""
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
        if ok and settle > 0:
            time.sleep(settle)
            png = base64.b64decode(dt.call("Page.captureScreenshot", {"format": "png"}, session)["data"])
            shots += 1
        Path(out).write_bytes(png)
        return ok, took, shots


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
    ok, secs, n = screenshot(a.url, a.out, view_drawn, timeout=a.timeout, settle=a.settle)
    print(f"{'drawn' if ok else 'NOT drawn'} after {secs:.1f} s, {n} screenshot(s): {a.out}")
    sys.exit(0 if ok else 1)
