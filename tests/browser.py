"""Open a report in a real headless Chromium and read back what it drew.

The browser is Debian's ``chromium`` (``.ci/run`` installs it when absent). It is driven over
the Chrome DevTools protocol on a pipe (``--remote-debugging-pipe``: file descriptors 3 and 4 of
the browser, messages as JSON ended by a NUL byte), so no port is opened and no client package
is needed. The page is opened from ``file://`` with a fresh profile, the network switched off
(every host name resolves to nothing, and a request to anything but ``file:``, ``data:`` or
``blob:`` is recorded as a failure), and read back once its scripts have drawn it:

- ``figures``: per plotly figure of the page, its traces and how many of them drew something
  (a line path with points, or markers), counted in the SVG the figures left in the DOM;
- ``errors``: uncaught exceptions, ``console.error`` messages and the browser's own error log;
- ``requests``: every URL the page asked for;
- ``screenshot``: PNG of the first screen, with :func:`pixel_spread` to tell it from a blank one.

    with Browser() as browser:            # pytest.skip where chromium cannot be found
        view = browser.open(path)
        assert view.state == "rendered" and not view.errors
"""

from __future__ import annotations

import base64
import fcntl
import io
import json
import os
import select
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: where Debian puts the browser, then whatever ``chromium`` is on the PATH
CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser")

FLAGS = (
    "--headless",
    "--no-sandbox",  # CI runs as root
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--disable-default-apps",
    "--mute-audio",
    "--hide-scrollbars",
    "--host-resolver-rules=MAP * ~NOTFOUND",  # no name resolves: nothing can be fetched
    "--proxy-server=127.0.0.1:9",  # and anything that tried would meet a closed port
    "--remote-debugging-pipe",
)

#: puts the protocol pipe on the browser's fds 3 and 4, then becomes the browser
TRAMPOLINE = (
    "import os, sys; os.dup2(int(sys.argv[1]), 3); os.dup2(int(sys.argv[2]), 4); os.execv(sys.argv[3], sys.argv[3:])"
)

#: counts what each plotly figure drew, from the SVG it left in the DOM
PROBE = r"""
(() => {
  const figures = [];
  for (const div of document.querySelectorAll(".js-plotly-plot")) {
    let drawn = 0, points = 0, vertices = 0;
    const traces = div.querySelectorAll(".scatterlayer .trace");
    for (const trace of traces) {
      let line = 0;
      for (const path of trace.querySelectorAll("path.js-line")) {
        line += ((path.getAttribute("d") || "").match(/[ML]/g) || []).length;
      }
      const marks = trace.querySelectorAll("path.point").length;
      vertices += line;
      points += marks;
      if (line > 1 || marks > 0) drawn += 1;
    }
    figures.push({
      id: div.id,
      traces: (div.data || []).length,
      visible: (div.data || []).filter((t) => t.visible === undefined || t.visible === true).length,
      drawn: drawn,
      vertices: vertices,
      points: points,
      subplots: div.querySelectorAll("g.cartesianlayer > g.subplot").length,
      legend_items: div.querySelectorAll(".infolayer .traces").length,
    });
  }
  return figures;
})()
"""


def find_chromium() -> str | None:
    """Path of a Chromium executable, or None."""
    for name in CANDIDATES:
        found = shutil.which(name)
        if found:
            return found
    return None


def _above_nine(fd: int) -> int:
    high = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return high


def pixel_spread(png: bytes) -> tuple[float, float]:
    """(standard deviation of the grey levels [0-255], share of pixels that are not white [1])
    of a PNG: a blank page has both near 0."""
    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=np.float64)
    return float(image.std()), float(np.mean(image < 250))


@dataclass
class View:
    """What a page showed: see the module's docstring."""

    url: str
    state: str
    seconds: float
    figures: list[dict]
    errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    screenshot: bytes = b""

    @property
    def foreign_requests(self) -> list[str]:
        """Requests to anything but the file system or inline data."""
        return [u for u in self.requests if not u.startswith(("file:", "data:", "blob:"))]


class Browser:
    """A headless Chromium driven over the DevTools protocol (see the module's docstring)."""

    def __init__(self, width: int = 1280, height: int = 900, timeout: float = 120.0):
        self.width, self.height, self.timeout = width, height, timeout
        self._next = 0
        self._buffer = b""
        self.events: list[dict] = []

    def __enter__(self) -> Browser:
        import pytest

        executable = find_chromium()
        if executable is None:
            pytest.skip("Chromium not found (/usr/bin/chromium or chromium on PATH): apt-get install chromium")
        self._profile = tempfile.TemporaryDirectory(prefix="lugretool-chromium-")
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()
        # the browser's ends above 9, so that moving them to 3 and 4 cannot overwrite one
        to_browser_r, from_browser_w = _above_nine(to_browser_r), _above_nine(from_browser_w)
        # the protocol pipe is the browser's fds 3 (commands) and 4 (answers)
        command = [
            sys.executable,
            "-c",
            TRAMPOLINE,
            str(to_browser_r),
            str(from_browser_w),
            executable,
            *FLAGS,
            f"--user-data-dir={self._profile.name}",
            f"--window-size={self.width},{self.height}",
            "about:blank",
        ]
        self._process = subprocess.Popen(
            command,
            pass_fds=(to_browser_r, from_browser_w),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(to_browser_r)
        os.close(from_browser_w)
        try:
            target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
            self.page = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
            for domain in ("Runtime", "Log", "Network", "Page"):
                self.call(f"{domain}.enable", page=self.page)
            self.call(
                "Emulation.setDeviceMetricsOverride",
                {"width": self.width, "height": self.height, "deviceScaleFactor": 1, "mobile": False},
                page=self.page,
            )
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.call("Browser.close", timeout=10)
        except Exception:
            pass
        try:
            self._process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        os.close(self._to_browser)
        os.close(self._from_browser)
        self._profile.cleanup()

    # ------------------------------------------------------------------ protocol

    def _read(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("Chromium did not answer in time")
            ready, _, _ = select.select([self._from_browser], [], [], left)
            if ready:
                chunk = os.read(self._from_browser, 1 << 20)
                if not chunk:
                    raise RuntimeError(f"Chromium closed the protocol pipe (exit code {self._process.poll()})")
                self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method: str, params: dict | None = None, page: str | None = None, timeout: float = 60.0):
        """Send one command and return its result (events that arrive meanwhile are kept)."""
        self._next += 1
        message: dict = {"id": self._next, "method": method, "params": params or {}}
        if page:
            message["sessionId"] = page
        os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            answer = self._read(deadline)
            if answer.get("id") == self._next:
                if "error" in answer:
                    raise RuntimeError(f"{method}: {answer['error']}")
                return answer.get("result", {})
            self.events.append(answer)

    def evaluate(self, expression: str, timeout: float = 60.0):
        """The value of a JavaScript expression in the page (promises awaited)."""
        result = self.call(
            "Runtime.evaluate",
            {"expression": expression, "returnByValue": True, "awaitPromise": True},
            page=self.page,
            timeout=timeout,
        )
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression[:60]}...: {result['exceptionDetails']}")
        return result["result"].get("value")

    def click(self, x: float, y: float) -> None:
        """A left click at page coordinates (x, y) [px], as a user's mouse makes it."""
        for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
            self.call(
                "Input.dispatchMouseEvent",
                {"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1},
                page=self.page,
            )

    def double_click(self, x: float, y: float) -> None:
        """Two left clicks at (x, y) in quick succession. [px]"""
        for count in (1, 2):
            for kind in ("mousePressed", "mouseReleased"):
                self.call(
                    "Input.dispatchMouseEvent",
                    {"type": kind, "x": x, "y": y, "button": "left", "buttons": 1, "clickCount": count},
                    page=self.page,
                )

    def drag(self, x0: float, y0: float, x1: float, y1: float, steps: int = 8) -> None:
        """Press the left button at (x0, y0), move to (x1, y1) in ``steps`` and release. [px]"""
        self.call("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": x0, "y": y0}, page=self.page)
        pressed = {"button": "left", "buttons": 1, "clickCount": 1}
        self.call("Input.dispatchMouseEvent", {"type": "mousePressed", "x": x0, "y": y0, **pressed}, page=self.page)
        for k in range(1, steps + 1):
            x, y = x0 + (x1 - x0) * k / steps, y0 + (y1 - y0) * k / steps
            self.call("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": x, "y": y, **pressed}, page=self.page)
        self.call("Input.dispatchMouseEvent", {"type": "mouseReleased", "x": x1, "y": y1, **pressed}, page=self.page)

    def hover(self, x: float, y: float) -> None:
        self.call("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": x, "y": y}, page=self.page)

    # ---------------------------------------------------------------------- pages

    def open(self, path: str | Path, ready: str = "document.body && document.body.dataset.lugretool") -> View:
        """Open ``path`` from ``file://``, wait until ``ready`` evaluates to something other than
        ``loading`` (lugretool's pages set ``rendered`` or ``error``), then read it back."""
        url = Path(path).resolve().as_uri()
        self.events.clear()
        start = time.monotonic()
        self.call("Page.navigate", {"url": url}, page=self.page)
        state = None
        while time.monotonic() - start < self.timeout:
            try:
                state = self.evaluate(f"({ready}) || 'loading'")
            except RuntimeError:  # the document is still being replaced
                state = None
            if state not in (None, "loading"):
                break
            time.sleep(0.05)
        seconds = time.monotonic() - start
        figures = self.evaluate(PROBE)
        shot = self.call("Page.captureScreenshot", {"format": "png"}, page=self.page)
        view = View(url, str(state), seconds, figures, screenshot=base64.b64decode(shot["data"]))
        self.collect(view)
        return view

    def collect(self, view: View) -> None:
        """Add the errors and requests of the events seen so far to ``view``."""
        for event in self.events:
            method, params = event.get("method"), event.get("params", {})
            if method == "Runtime.exceptionThrown":
                details = params.get("exceptionDetails", {})
                view.errors.append(details.get("exception", {}).get("description") or details.get("text", ""))
            elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
                view.errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in params["args"]))
            elif method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
                view.errors.append(params["entry"].get("text", ""))
            elif method == "Network.requestWillBeSent":
                view.requests.append(params.get("request", {}).get("url", ""))
        self.events.clear()
