"""What the panel tests share: serve on the simulator, headless Chromium, a cuttable link."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--window-size=1280,1000")
SERVE_COMMAND = [sys.executable, "-m", "gimbalctl"]


def browser_missing() -> str | None:
    """Why the browser tests cannot run here, or None."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    try:
        import aiohttp  # noqa: F401
    except ImportError:
        return "serve's extra is not installed (pip install -e '.[serve]')"
    if importlib.util.find_spec("gimbalctl.serve.api") is None:
        return "this build has no gimbalctl serve API to test the panel against"
    for path in (CHROMIUM, CHROMEDRIVER):
        if not os.access(path, os.X_OK):
            return f"no {Path(path).name} here (apt-get install chromium chromium-driver)"
    return None


def wait_for(check: Callable[[], Any], what: str, timeout: float = 20.0) -> Any:
    """Poll ``check`` until it returns something true; fail naming ``what``.  An element
    not there yet, or gone with the page it was on (a page still loading), is not yet."""
    from selenium.common.exceptions import NoSuchElementException, StaleElementReferenceException

    deadline = time.monotonic() + timeout
    while True:
        try:
            result = check()
        except (NoSuchElementException, StaleElementReferenceException) as exc:
            result = f"<{exc.__class__.__name__}>"  # shown if it never comes
        else:
            if result:
                return result
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what} (last: {result!r})")
        time.sleep(0.05)


class Serve:
    """``gimbalctl serve --http`` on a simulated bus, in a subprocess."""

    def __init__(self, home: Path, *extra: str, port: str = "sim://panel",
                 http: str = "127.0.0.1:0", config: str | None = None) -> None:
        # the socket's path must stay short (AF_UNIX): not under a test's deep tmp_path
        self.runtime = tempfile.mkdtemp(prefix="gimbalctl-run-")
        env = {**os.environ, "XDG_STATE_HOME": str(home / "state"),
               "XDG_RUNTIME_DIR": self.runtime, "PYTHONUNBUFFERED": "1"}
        self.process = subprocess.Popen(
            [*SERVE_COMMAND, *(["--config", config] if config else []), "--port", port,
             "serve", "--http", http, *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        assert self.process.stdout is not None
        self.ready = self.process.stdout.readline()
        found = re.search(r"http://[^\s,]+", self.ready)
        if found is None:
            self.process.kill()
            _, err = self.process.communicate()
            pytest.fail(f"serve did not start: {self.ready!r} {err!r}")
        self.url = found.group(0).replace("0.0.0.0", "127.0.0.1")
        self.headers: dict[str, str] = {}
        self.stderr = ""  # what serve said on stderr, once closed

    def call(self, route: str, body: dict[str, Any] | None = None) -> tuple[int, Any]:
        """An API call straight to serve (not through the page): status and JSON."""
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(f"{self.url}/api/{route}", data=data,
                                         headers={"Content-Type": "application/json",
                                                  **self.headers})
        try:
            with urllib.request.urlopen(request, timeout=30) as r:
                return r.status, json.load(r)
        except urllib.error.HTTPError as exc:
            return exc.code, json.load(exc)

    def status(self) -> dict[str, Any]:
        code, record = self.call("status")
        assert code == 200, record
        return record

    def joints(self) -> list[float]:
        return list(self.status()["joints_deg"].values())

    def still(self, gap: float = 0.3) -> list[float]:
        """The joints once two readings ``gap`` s apart agree (the gimbal has stopped)."""
        def settled() -> list[float] | None:
            first = self.joints()
            time.sleep(gap)
            second = self.joints()
            moved = max(abs(a - b) for a, b in zip(first, second, strict=True))
            return second if moved < 0.05 else None

        return wait_for(settled, "the gimbal to stand still")

    def move(self, **body: Any) -> None:
        """A goto through the API, waited for."""
        code, answer = self.call("goto", {**body, "wait": True})
        assert code == 200, answer

    def close(self) -> None:
        self.process.terminate()
        try:
            _, self.stderr = self.process.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.process.kill()
            _, self.stderr = self.process.communicate()
        shutil.rmtree(self.runtime, ignore_errors=True)


@contextlib.contextmanager
def chromium() -> Iterator[Any]:
    """A fresh headless Chromium under chromedriver, with the page's console kept."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    with tempfile.TemporaryDirectory(prefix="gimbalctl-chromium-") as profile:
        options.add_argument(f"--user-data-dir={profile}")
        options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
        try:
            yield driver
        finally:
            driver.quit()


class Link:
    """A TCP relay between the browser and serve that the test can cut and restore."""

    def __init__(self, target: str) -> None:
        host, _, port = target.removeprefix("http://").rpartition(":")
        self.target = (host, int(port))
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}"
        self.up = True
        self.sockets: list[socket.socket] = []
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._accept, name="panel-link", daemon=True)
        self.thread.start()

    def _accept(self) -> None:
        while True:
            try:
                client, _ = self.listener.accept()
            except OSError:
                return
            if not self.up:
                client.close()
                continue
            upstream = socket.create_connection(self.target)
            with self.lock:
                self.sockets += [client, upstream]
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    @staticmethod
    def _pump(source: socket.socket, sink: socket.socket) -> None:
        with contextlib.suppress(OSError):
            while data := source.recv(65536):
                sink.sendall(data)
        for s in (source, sink):
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)

    def cut(self) -> None:
        """Drop every connection at once, and refuse new ones, as a lost Wi-Fi would."""
        self.up = False
        with self.lock:
            for s in self.sockets:
                with contextlib.suppress(OSError):
                    s.shutdown(socket.SHUT_RDWR)
                s.close()
            self.sockets.clear()

    def restore(self) -> None:
        self.up = True

    def close(self) -> None:
        self.cut()
        with contextlib.suppress(OSError):
            self.listener.shutdown(socket.SHUT_RDWR)  # wakes the accepting thread
        self.listener.close()
        self.thread.join(timeout=5)
