"""Headless Chromium driven over the DevTools protocol, and a static file server, for tests.

No selenium or playwright: Debian's ``chromium`` plus ``websockets``. The browser
is started with every host but 127.0.0.1 mapped away, so a page that needs the
internet shows up as failed requests. Typical use::

    with StaticServer(site_dir) as server, Chromium() as browser:
        report = browser.load(server.url + "tutorials/", ready="document.title !== ''")
        assert not report.problems(), report.problems()

Both are context managers and stop what they started: the server through
``shutdown()``, the browser through its own process handle (PID).
"""

from __future__ import annotations

import base64
import contextlib
import dataclasses
import functools
import http.server
import json
import shutil
import socket
import subprocess
import tempfile
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

from websockets.sync.client import connect

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
    "--remote-debugging-address=127.0.0.1",
]


def chromium_path() -> str | None:
    """The Chromium (or Chrome) executable on PATH, if any."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    extensions_map = {
        **http.server.SimpleHTTPRequestHandler.extensions_map,
        ".js": "text/javascript",
        ".viser": "application/octet-stream",
    }

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
        pass


class StaticServer:
    """Serve a folder on 127.0.0.1 (a free port) from a thread; ``url`` ends with ``/``."""

    def __init__(self, root: str | Path):
        handler = functools.partial(_QuietHandler, directory=str(root))
        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/"
        self._thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def __enter__(self) -> "StaticServer":
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self._thread.join(10)


@dataclasses.dataclass
class PageReport:
    """What happened while a page loaded."""

    url: str
    ready: bool
    """Whether the ``ready`` expression became true before the timeout."""
    value: Any
    """The value of the ``expr`` evaluated at the end."""
    failed_requests: list[str]
    exceptions: list[str]
    console_errors: list[str]
    responses: dict[str, int]
    """URL -> HTTP status of every response."""
    screenshot: Path | None = None

    def problems(self) -> list[str]:
        out = [f"failed request: {r}" for r in self.failed_requests]
        out += [f"JS exception: {e}" for e in self.exceptions]
        out += [f"console error: {e}" for e in self.console_errors]
        if not self.ready:
            out.append("page never became ready")
        return out


class Chromium:
    """One headless Chromium with one tab, loaded page after page."""

    def __init__(self, executable: str | None = None, size: tuple[int, int] = (1280, 900), timeout: float = 30.0):
        self.executable = executable or chromium_path()
        if self.executable is None:
            raise FileNotFoundError("chromium is not installed")
        self.size, self.timeout = size, timeout
        self._events: list[dict] = []
        self._id = 0

    # -- lifecycle --------------------------------------------------------------------------------

    def __enter__(self) -> "Chromium":
        self._profile = tempfile.mkdtemp(prefix="hc_chromium_")
        port = free_port()
        self._proc = subprocess.Popen(
            [
                self.executable,
                *FLAGS,
                f"--remote-debugging-port={port}",
                f"--user-data-dir={self._profile}",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            ws_url = self._page_ws_url(port)
            self._ws = connect(ws_url, max_size=None, open_timeout=self.timeout)
            for domain in ("Page", "Runtime", "Network"):
                self.send(f"{domain}.enable")
            self.send(
                "Emulation.setDeviceMetricsOverride",
                width=self.size[0],
                height=self.size[1],
                deviceScaleFactor=1,
                mobile=False,
            )
        except BaseException:
            self._stop()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        with contextlib.suppress(Exception):
            self._ws.close()
        self._stop()

    def _stop(self) -> None:
        self._proc.terminate()
        try:
            self._proc.wait(10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(10)
        shutil.rmtree(self._profile, ignore_errors=True)

    def _page_ws_url(self, port: int) -> str:
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            if self._proc.poll() is not None:
                raise RuntimeError(f"chromium exited with status {self._proc.returncode}")
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=2) as r:
                    tabs = json.load(r)
                return next(t for t in tabs if t["type"] == "page")["webSocketDebuggerUrl"]
            except (OSError, StopIteration, ValueError):
                time.sleep(0.1)
        raise TimeoutError("chromium's DevTools endpoint did not come up")

    # -- protocol ---------------------------------------------------------------------------------

    def send(self, method: str, **params: Any) -> dict:
        """Call a DevTools method and return its result; events met meanwhile are kept."""
        self._id += 1
        self._ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        deadline = time.monotonic() + self.timeout
        while True:
            msg = json.loads(self._ws.recv(timeout=max(0.01, deadline - time.monotonic())))
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self._events.append(msg)

    def pump(self, seconds: float) -> None:
        """Collect events for ``seconds``."""
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                self._events.append(json.loads(self._ws.recv(timeout=left)))
            except TimeoutError:
                break

    def evaluate(self, expression: str) -> Any:
        result = self.send("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression!r} threw: {result['exceptionDetails'].get('text')}")
        return result.get("result", {}).get("value")

    def errors(self) -> list[str]:
        """The JS exceptions and console errors of the page since it was loaded."""
        report = self._report("", True, None, None)
        return report.exceptions + report.console_errors

    # -- input ------------------------------------------------------------------------------------

    def mouse(self, kind: str, x: float, y: float, buttons: int = 0) -> None:
        """One real mouse event at viewport ``(x, y)``: ``"move"``, ``"press"`` or ``"release"``."""
        method = {"move": "mouseMoved", "press": "mousePressed", "release": "mouseReleased"}[kind]
        extra = {} if kind == "move" else {"button": "left", "clickCount": 1}
        self.send("Input.dispatchMouseEvent", type=method, x=x, y=y, buttons=buttons, **extra)

    def click(self, x: float, y: float) -> None:
        """Move to ``(x, y)``, press and release the left button."""
        self.mouse("move", x, y)
        self.mouse("press", x, y, buttons=1)
        self.mouse("release", x, y)

    def drag(self, x0: float, y0: float, x1: float, y1: float, steps: int = 8) -> None:
        """Press at ``(x0, y0)``, move in ``steps`` to ``(x1, y1)``, release there."""
        self.mouse("move", x0, y0)
        self.mouse("press", x0, y0, buttons=1)
        for k in range(1, steps + 1):
            self.mouse("move", x0 + (x1 - x0) * k / steps, y0 + (y1 - y0) * k / steps, buttons=1)
        self.mouse("release", x1, y1)

    def type_text(self, text: str) -> None:
        """Type ``text`` into the focused element."""
        self.send("Input.insertText", text=text)

    def press_key(self, key: str, code: str, key_code: int, modifiers: int = 0) -> None:
        """Press and release one key (e.g. ``"Enter", "Enter", 13``; ``modifiers`` 2 = Ctrl)."""
        for kind in ("rawKeyDown", "keyUp"):
            self.send(
                "Input.dispatchKeyEvent",
                type=kind,
                key=key,
                code=code,
                modifiers=modifiers,
                windowsVirtualKeyCode=key_code,
                nativeVirtualKeyCode=key_code,
            )

    def screenshot(self, path: str | Path) -> Path:
        """Save a PNG of the viewport."""
        path = Path(path)
        path.write_bytes(base64.b64decode(self.send("Page.captureScreenshot", format="png")["data"]))
        return path

    def wait_for(self, expression: str, timeout: float, poll: float = 0.25) -> Any:
        """Poll a JS expression until it is truthy; its last value (falsy at the timeout)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                value = self.evaluate(expression)
            except RuntimeError:
                value = None
            if value or time.monotonic() > deadline:
                return value
            self.pump(poll)

    # -- pages ------------------------------------------------------------------------------------

    def load(
        self,
        url: str,
        ready: str = "document.readyState === 'complete'",
        expr: str = "document.title",
        timeout: float | None = None,
        settle: float = 1.0,
        screenshot: str | Path | None = None,
    ) -> PageReport:
        """Open ``url``, wait until ``ready`` is true, let it run ``settle`` s more, report.

        Args:
            url: the page.
            ready: JS expression polled until truthy (or ``timeout``).
            expr: JS expression whose value is returned in the report (promises awaited).
            timeout: seconds to wait for ``ready`` (default: the browser's timeout).
            settle: seconds to keep collecting events after ``ready``.
            screenshot: where to save a PNG of the viewport.
        """
        self.send("Page.navigate", url="about:blank")
        self.pump(0.2)
        self._events.clear()
        self.send("Page.navigate", url=url)
        deadline = time.monotonic() + (timeout or self.timeout)
        is_ready = False
        while time.monotonic() < deadline:
            try:
                is_ready = bool(self.evaluate(f"document.readyState === 'complete' && ({ready})"))
            except RuntimeError:
                is_ready = False
            if is_ready:
                break
            self.pump(0.25)
        self.pump(settle)
        value = self.evaluate(expr)
        shot = None
        if screenshot is not None:
            shot = Path(screenshot)
            data = self.send("Page.captureScreenshot", format="png")["data"]
            shot.write_bytes(base64.b64decode(data))
        return self._report(url, is_ready, value, shot)

    def _report(self, url: str, ready: bool, value: Any, shot: Path | None) -> PageReport:
        urls, responses, failed, exceptions, console = {}, {}, [], [], []
        for msg in self._events:
            p, method = msg.get("params", {}), msg.get("method")
            if method == "Network.requestWillBeSent":
                urls[p["requestId"]] = p["request"]["url"]
            elif method == "Network.responseReceived":
                status = int(p["response"]["status"])
                responses[p["response"]["url"]] = status
                if status >= 400:
                    failed.append(f"{p['response']['url']} (HTTP {status})")
            elif method == "Network.loadingFailed" and not p.get("canceled"):
                failed.append(f"{urls.get(p['requestId'], '?')} ({p.get('errorText')})")
            elif method == "Runtime.exceptionThrown":
                d = p["exceptionDetails"]
                exceptions.append(str(d.get("exception", {}).get("description") or d.get("text")))
            elif method == "Runtime.consoleAPICalled" and p.get("type") == "error":
                console.append(" ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
        return PageReport(url, ready, value, failed, exceptions, console, responses, shot)


class JupyterLab:
    """A JupyterLab server on 127.0.0.1 (a free port, a random token) serving a folder.

    Started with ``--expose-app-in-browser`` (``window.jupyterapp`` in the page, so a
    test can run JupyterLab commands), no browser, and stopped through its own
    process handle (PID). ``url(path)`` is the address of a notebook with the token.

    Args:
        root: the folder served (the notebooks, a temporary copy).
        env: extra environment of the server and its kernels (e.g. ``{"CI": "1"}``).
        settings: user settings, ``{"@jupyterlab/notebook-extension:tracker": {...}}``.
        timeout: seconds to wait for the server to answer.
    """

    def __init__(
        self,
        root: str | Path,
        env: dict[str, str] | None = None,
        settings: dict[str, dict] | None = None,
        timeout: float = 60.0,
    ):
        import os
        import secrets
        import sys

        self.root, self.timeout = Path(root), timeout
        self.token = secrets.token_hex(16)
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}/"
        self._state = Path(tempfile.mkdtemp(prefix="hc_jupyterlab_"))  # runtime, settings, workspaces
        for plugin, values in (settings or {}).items():
            package, name = plugin.split(":")
            target = self._state / "settings" / package / f"{name}.jupyterlab-settings"
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(json.dumps(values))
        self._env = {**os.environ, "JUPYTER_RUNTIME_DIR": str(self._state / "runtime"), **(env or {})}
        base = Path(sys.base_prefix) / "share" / "jupyter"
        if (
            sys.prefix != sys.base_prefix
            and base.is_dir()
            and any(p.startswith(sys.base_prefix) and p.endswith("site-packages") for p in sys.path)
        ):
            # a venv made with --system-site-packages imports the base's packages but would miss
            # their JupyterLab extensions (the widget managers), kept under the base's share/jupyter
            paths = [p for p in self._env.get("JUPYTER_PATH", "").split(os.pathsep) if p]
            self._env["JUPYTER_PATH"] = os.pathsep.join([*paths, str(base)])
        self._cmd = [
            sys.executable,
            "-m",
            "jupyterlab",  # not ``jupyter lab``: that runs the first jupyter-lab on PATH, maybe another Python's
            "--no-browser",
            "--expose-app-in-browser",
            "--ServerApp.ip=127.0.0.1",
            f"--ServerApp.port={self.port}",
            "--ServerApp.port_retries=0",
            f"--IdentityProvider.token={self.token}",
            f"--ServerApp.root_dir={self.root}",
            "--LabApp.check_for_updates_class=jupyterlab.handlers.announcements.NeverCheckForUpdate",
            f"--LabApp.user_settings_dir={self._state / 'settings'}",
            f"--LabApp.workspaces_dir={self._state / 'workspaces'}",
        ]
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            self._cmd.append("--allow-root")  # containers and CI runners often run as root

    def __enter__(self) -> "JupyterLab":
        self._log = tempfile.TemporaryFile()
        self._proc = subprocess.Popen(
            self._cmd, cwd=self.root, env=self._env, stdout=self._log, stderr=subprocess.STDOUT
        )
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            if self._proc.poll() is not None:
                raise RuntimeError(f"jupyter lab exited with status {self._proc.returncode}:\n{self.log()}")
            try:
                with urllib.request.urlopen(f"{self.base}api/status?token={self.token}", timeout=2):
                    return self
            except OSError:
                time.sleep(0.2)
        self._stop()
        raise TimeoutError(f"jupyter lab did not answer in {self.timeout:.0f} s:\n{self.log()}")

    def __exit__(self, *exc: Any) -> None:
        self._stop()

    def _stop(self) -> None:
        self._proc.terminate()  # the server shuts its kernels down on SIGTERM
        try:
            self._proc.wait(20)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(10)
        shutil.rmtree(self._state, ignore_errors=True)

    def log(self) -> str:
        """What the server printed so far."""
        self._log.seek(0)
        return self._log.read().decode(errors="replace")

    def url(self, path: str, workspace: str | None = None) -> str:
        """The JupyterLab address of a file under ``root``, with the token.

        With ``workspace``, the file opens in that (fresh) workspace: nothing opened
        earlier in another one is restored next to it.
        """
        where = f"workspaces/{workspace}/" if workspace else ""
        return f"{self.base}lab/{where}tree/{path}?reset&token={self.token}"
