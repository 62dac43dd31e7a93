"""Drive a running viewer from a real headless browser, as a person's browser does.

:class:`HeadlessChromium` starts Debian's ``chromium`` headless with software WebGL
(SwiftShader), opens the viewer's page and talks to it over the Chrome DevTools
protocol (a websocket; no driver binary). viser's page keeps its connection in a web
worker; before that worker runs, a small hook is installed on its ``WebSocket``: every
message the page receives from the viewer is time-stamped there (``performance.now()``),
and the page can send a message on the viewer's own connection. So a test moves the
goal *through the page* (the same message viser's gizmo sends when dragged), reads
what the page received, and takes a screenshot of what it rendered.

The wire format is :mod:`rtla.view.wire` (its names are re-exported here). Used by the
browser test, ``benchmarks/bench_view.py`` and the README's screenshot.
"""

from __future__ import annotations

import base64
import contextlib
import itertools
import json
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

from rtla.view.wire import ProtocolClient, decode_frame, goal_move_message, node_positions

#: Executable names of Chromium looked for on PATH.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "chrome")

#: Installed in viser's websocket worker before it runs: time-stamps incoming messages
#: and lets the test send on the viewer's socket.
PAGE_HOOK = """
(() => {
  const Native = globalThis.WebSocket;
  const hook = { sockets: [], received: [], maxBytes: 262144 };
  globalThis.__rtla = hook;
  class Hooked extends Native {
    constructor(...args) {
      super(...args);
      hook.sockets.push(this);
      this.addEventListener('message', (event) => {
        // viser hands each buffer on to the page (detaching it): keep a copy of the
        // small ones (pose updates), only the size of the others (meshes).
        const t = performance.now();
        const data = event.data;
        const size = data.byteLength === undefined ? data.size : data.byteLength;
        const copy = size <= hook.maxBytes && data.slice ? data.slice(0) : null;
        hook.received.push({ t: t, data: copy });
      });
    }
  }
  globalThis.WebSocket = Hooked;
  hook.send = (b64) => {
    const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const socket = hook.sockets[hook.sockets.length - 1];
    const mark = hook.received.length;
    const t = performance.now();
    socket.send(bytes);
    return { t: t, mark: mark };
  };
  hook.since = async (mark, maxBytes) => {
    const out = [];
    for (const entry of hook.received.slice(mark)) {
      let buffer = entry.data;
      if (buffer === null) { out.push({ t: entry.t, b64: null }); continue; }
      if (buffer instanceof Blob) { buffer = await buffer.arrayBuffer(); }
      const bytes = new Uint8Array(buffer);
      if (bytes.length > maxBytes) { out.push({ t: entry.t, b64: null }); continue; }
      let text = '';
      for (let i = 0; i < bytes.length; i += 0x8000) {
        text += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
      }
      out.push({ t: entry.t, b64: btoa(text) });
    }
    return out;
  };
})();
"""


def find_chromium() -> str | None:
    """The path of a Chromium executable, or ``None``."""
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


class HeadlessChromium:
    """A headless Chromium with one page, driven over the DevTools protocol.

    Parameters
    ----------
    executable
        Chromium's path (default: :func:`find_chromium`).
    size
        Window width and height in pixels.
    """

    def __init__(self, executable: str | None = None, size: tuple[int, int] = (1280, 800)) -> None:
        from websockets.sync.client import connect

        executable = executable or find_chromium()
        if executable is None:
            raise FileNotFoundError("no chromium on PATH")
        self._profile = tempfile.mkdtemp(prefix="rtla-chromium-")
        arguments = [
            executable,
            "--headless=new",
            "--no-sandbox",
            "--no-first-run",
            "--disable-gpu-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-background-timer-throttling",
            "--disable-renderer-backgrounding",
            f"--user-data-dir={self._profile}",
            f"--window-size={size[0]},{size[1]}",
            "--remote-debugging-port=0",
            "about:blank",
        ]
        self._process = subprocess.Popen(
            arguments, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        port_file = Path(self._profile) / "DevToolsActivePort"
        deadline = time.monotonic() + 30.0
        while not port_file.is_file() or not port_file.read_text().strip():
            if time.monotonic() > deadline or self._process.poll() is not None:
                self.close()
                raise RuntimeError("chromium did not start its DevTools endpoint")
            time.sleep(0.05)
        port = int(port_file.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as reply:
            targets = json.load(reply)
        page = next(t for t in targets if t.get("type") == "page")
        self._socket = connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=10)
        self._ids = itertools.count(1)
        self._events: list[dict[str, Any]] = []
        #: DevTools session of viser's websocket worker (once the page opened it).
        self.worker: str | None = None
        self.call("Page.enable")
        self.call("Runtime.enable")
        self.call(
            "Target.setAutoAttach", autoAttach=True, waitForDebuggerOnStart=True, flatten=True
        )

    def call(
        self, method: str, timeout: float = 30.0, session: str | None = None, **params: Any
    ) -> dict[str, Any]:
        """One DevTools command (in a child ``session``); its result. Events that
        arrive meanwhile are kept, and a worker that starts is hooked and resumed."""
        number = next(self._ids)
        message: dict[str, Any] = {"id": number, "method": method, "params": params}
        if session is not None:
            message["sessionId"] = session
        self._socket.send(json.dumps(message))
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f"DevTools {method} timed out")
            reply = json.loads(self._socket.recv(timeout=remaining))
            if reply.get("id") == number:
                if "error" in reply:
                    raise RuntimeError(f"DevTools {method}: {reply['error']}")
                return dict(reply.get("result", {}))
            if reply.get("method") == "Target.attachedToTarget":
                self._attached(reply["params"])

    def _attached(self, params: dict[str, Any]) -> None:
        """Hook a worker's WebSocket before it runs; resume every child target."""
        session = params["sessionId"]
        info = params.get("targetInfo", {})
        payload = {"sessionId": session, "params": {}}
        if info.get("type") == "worker":
            hook = {"expression": PAGE_HOOK, "returnByValue": True}
            self._socket.send(
                json.dumps(
                    {**payload, "id": next(self._ids), "method": "Runtime.evaluate", "params": hook}
                )
            )
            self.worker = session
        self._socket.send(
            json.dumps(
                {**payload, "id": next(self._ids), "method": "Runtime.runIfWaitingForDebugger"}
            )
        )

    def evaluate(self, expression: str, timeout: float = 30.0, in_worker: bool = True) -> Any:
        """The value of a JavaScript expression in viser's worker (or the page; promises
        awaited)."""
        result = self.call(
            "Runtime.evaluate",
            timeout=timeout,
            session=self.worker if in_worker else None,
            expression=expression,
            returnByValue=True,
            awaitPromise=True,
        )
        if "exceptionDetails" in result:
            raise RuntimeError(f"page script failed: {result['exceptionDetails']}")
        return result.get("result", {}).get("value")

    def open(self, url: str, timeout: float = 60.0) -> None:
        """Navigate to ``url`` and wait until the page's viser socket is open."""
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + timeout
        script = "globalThis.__rtla && globalThis.__rtla.sockets.some(s => s.readyState === 1)"
        while self.worker is None or not self.evaluate(script):
            if time.monotonic() > deadline:
                raise TimeoutError(f"the page {url} did not connect")
            if self.worker is None:
                self.evaluate("1", in_worker=False)  # reads the events that attach it
            time.sleep(0.1)

    def received_count(self) -> int:
        """Messages the page has received from the viewer so far."""
        return int(self.evaluate("globalThis.__rtla.received.length"))

    def wait_quiet(self, quiet_s: float = 1.0, timeout: float = 120.0) -> None:
        """Wait until the page has received nothing for ``quiet_s`` seconds."""
        deadline = time.monotonic() + timeout
        last, since = -1, time.monotonic()
        while time.monotonic() < deadline:
            count = self.received_count()
            if count != last:
                last, since = count, time.monotonic()
            elif time.monotonic() - since >= quiet_s:
                return
            time.sleep(0.1)

    def send(self, payload: bytes) -> tuple[float, int]:
        """Send ``payload`` on the page's viser socket; (page time in ms, mark)."""
        encoded = base64.b64encode(payload).decode()
        sent = self.evaluate(f"globalThis.__rtla.send('{encoded}')")
        return float(sent["t"]), int(sent["mark"])

    def received_since(self, mark: int, max_bytes: int = 1 << 20) -> list[tuple[float, list]]:
        """Page time (ms) and decoded messages of every frame received after ``mark``."""
        entries = self.evaluate(f"globalThis.__rtla.since({mark}, {max_bytes})")
        return [
            (float(e["t"]), decode_frame(base64.b64decode(e["b64"])) if e["b64"] else [])
            for e in entries
        ]

    def click_button(self, label: str, timeout: float = 60.0) -> None:
        """Click the page's button whose text contains ``label`` (waiting for the GUI
        to be drawn)."""
        script = (
            "(() => { const b = [...document.querySelectorAll('button')].find("
            f"x => x.textContent.includes({json.dumps(label)}));"
            " if (b) b.click(); return !!b; })()"
        )
        deadline = time.monotonic() + timeout
        while not self.evaluate(script, in_worker=False):
            if time.monotonic() > deadline:
                raise TimeoutError(f"no button {label!r} in the page")
            time.sleep(0.2)

    def dismiss_notifications(self) -> int:
        """Close the page's notifications (viser's note on software WebGL); how many."""
        script = (
            "(() => { const buttons = document.querySelectorAll("
            "'[class*=\"Notification\"] button'); buttons.forEach(b => b.click());"
            " return buttons.length; })()"
        )
        return int(self.evaluate(script, in_worker=False))

    def screenshot(self, path: str | Path) -> Path:
        """Save a PNG of the page."""
        data = self.call("Page.captureScreenshot", timeout=120.0, format="png")["data"]
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(base64.b64decode(data))
        return path

    def close(self) -> None:
        """End the browser and remove its profile."""
        with contextlib.suppress(Exception):
            self._socket.close()
        if self._process.poll() is None:
            self._process.terminate()
            try:
                self._process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._process.kill()
        shutil.rmtree(self._profile, ignore_errors=True)

    def __enter__(self) -> HeadlessChromium:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


__all__ = [
    "CHROMIUM_NAMES",
    "PAGE_HOOK",
    "HeadlessChromium",
    "ProtocolClient",
    "decode_frame",
    "find_chromium",
    "free_port",
    "goal_move_message",
    "node_positions",
]
