"""A headless Chromium driven over the DevTools protocol (websocket-client): open a page, read it, screenshot it.

For the viewer's real-browser test and for a screenshot of a running viewer. It records every URL the page
requests (`requests`) and every uncaught page error (`errors`). Debian's package: `apt-get install chromium`.
"""

from __future__ import annotations

import base64
import itertools
import json
import shutil
import subprocess
import time
import urllib.request
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
INSTALL_HINT = "install it with `apt-get install chromium` (Debian's package, /usr/bin/chromium)"
FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--no-first-run", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-default-apps", "--disable-extensions", "--mute-audio", "--hide-scrollbars",
)
# the viewer's scene tree, node name → its children's names (null before the client is up)
SCENE_TREE_JS = """(() => { const t = window.__viserSceneTree; if (!t) return null; const out = {};
  for (const [k, v] of Object.entries(t.getState())) { if (v) out[k] = v.children; } return out; })()"""
# the names of the nodes the client has mounted as three.js objects
MOUNTED_JS = """(() => { const m = window.__viserMutable; if (!m) return null;
  return Object.keys(m.nodeRefFromName).filter(k => m.nodeRefFromName[k]); })()"""


class BrowserError(RuntimeError):
    """Chromium missing, or it did not answer in time."""


def find_chromium(binary: str | None = None) -> str:
    """Return the Chromium executable to use, or raise BrowserError with the install command."""
    path = binary or (CHROMIUM if Path(CHROMIUM).is_file() else shutil.which("chromium"))
    if not path or not Path(path).is_file():
        raise BrowserError(f"Chromium not found at {CHROMIUM}: {INSTALL_HINT}")
    return path


class Chromium:
    """A headless Chromium with its own profile in `workdir`; use as a context manager."""

    def __init__(self, workdir: Path, width: int = 1280, height: int = 800, binary: str | None = None,
                 timeout_s: float = 30.0):
        self.workdir, self.timeout_s = Path(workdir), timeout_s
        profile = self.workdir / "chromium-profile"
        profile.mkdir(parents=True, exist_ok=True)
        (profile / "DevToolsActivePort").unlink(missing_ok=True)  # a stale one names a port of an ended browser
        self.process = subprocess.Popen(
            [find_chromium(binary), *FLAGS, "--remote-debugging-port=0", "--remote-debugging-address=127.0.0.1",
             f"--user-data-dir={profile}", f"--window-size={width},{height}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=open(self.workdir / "chromium.log", "wb"),
        )
        self.requests: list[str] = []
        self.errors: list[str] = []
        self._ids = itertools.count(1)
        try:
            port = self._devtools_port(profile / "DevToolsActivePort")
            self._ws = self._connect(port)
            for domain in ("Page", "Network", "Runtime"):
                self.call(f"{domain}.enable")
        except BaseException:
            self.close()
            raise

    def _devtools_port(self, port_file: Path) -> int:
        deadline = time.monotonic() + self.timeout_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise BrowserError(f"Chromium exited with {self.process.returncode}; see {self.workdir}/chromium.log")
            if port_file.is_file() and port_file.read_text().strip():
                return int(port_file.read_text().split()[0])
            time.sleep(0.1)
        raise BrowserError(f"Chromium did not open its DevTools port within {self.timeout_s:g} s")

    def _connect(self, port: int):
        import websocket  # websocket-client

        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=self.timeout_s) as r:
            pages = [t for t in json.load(r) if t.get("type") == "page"]
        if not pages:
            raise BrowserError("Chromium has no page target")
        return websocket.create_connection(pages[0]["webSocketDebuggerUrl"], timeout=self.timeout_s,
                                           suppress_origin=True)

    def _event(self, message: dict) -> None:
        method, params = message.get("method"), message.get("params", {})
        if method == "Network.requestWillBeSent":
            self.requests.append(params["request"]["url"])
        elif method == "Network.webSocketCreated":
            self.requests.append(params["url"])
        elif method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            self.errors.append(details.get("exception", {}).get("description") or details.get("text", ""))

    def call(self, method: str, timeout_s: float | None = None, **params) -> dict:
        """Send a DevTools command and return its result (events that arrive meanwhile are recorded)."""
        mid = next(self._ids)
        self._ws.settimeout(timeout_s or self.timeout_s)
        self._ws.send(json.dumps({"id": mid, "method": method, "params": params}))
        while True:
            message = json.loads(self._ws.recv())
            if message.get("id") == mid:
                if "error" in message:
                    raise BrowserError(f"{method}: {message['error']}")
                return message.get("result", {})
            self._event(message)

    def goto(self, url: str) -> None:
        """Navigate to `url`."""
        self.call("Page.navigate", url=url)

    def evaluate(self, expression: str):
        """Return the JSON value of a JavaScript expression in the page."""
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in result:
            raise BrowserError(f"JavaScript error: {result['exceptionDetails'].get('text')}")
        return result.get("result", {}).get("value")

    def wait_for(self, expression: str, predicate, timeout_s: float | None = None, poll_s: float = 0.25):
        """Return the value of `expression` once `predicate(value)` holds; BrowserError after the timeout."""
        deadline = time.monotonic() + (timeout_s or self.timeout_s)
        value = None
        while time.monotonic() < deadline:
            value = self.evaluate(expression)
            if predicate(value):
                return value
            time.sleep(poll_s)
        raise BrowserError(f"timed out after {timeout_s or self.timeout_s:g} s waiting on the page; last value: "
                           f"{str(value)[:300]}")

    def screenshot(self, path: Path) -> Path:
        """Write a PNG screenshot of the page to `path` and return it."""
        data = self.call("Page.captureScreenshot", timeout_s=4 * self.timeout_s, format="png")["data"]
        Path(path).write_bytes(base64.b64decode(data))
        return Path(path)

    def close(self) -> None:
        """Close the connection and end the browser."""
        ws = getattr(self, "_ws", None)
        if ws is not None:
            ws.close()
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()

    def __enter__(self) -> Chromium:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["CHROMIUM", "Chromium", "BrowserError", "INSTALL_HINT", "MOUNTED_JS", "SCENE_TREE_JS", "find_chromium"]
