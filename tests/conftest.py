"""Project-wide test set-up: deterministic hypothesis, a private state directory, and no
leaked ports or threads."""

from __future__ import annotations

import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import settings

# A suite started with SIGINT ignored (under nohup, or as `cmd &` in a script) would hand
# that on to every gimbalctl process it starts, which Ctrl-C then could not stop: the tests
# take Python's own handler instead, which a started process does not inherit.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# Hypothesis runs derandomized, so the suite gives the same verdict on every run.
settings.register_profile("deterministic", derandomize=True, deadline=None, database=None,
                          max_examples=100)
settings.load_profile("deterministic")


def _pty_fds() -> set[str]:
    """Open descriptors of this process that are pty masters or slaves."""
    found = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if target == "/dev/ptmx" or target.startswith("/dev/pts/"):
            found.add(f"{fd} -> {target}")
    return found


def _open_sim_ports() -> list[str]:
    state = sys.modules.get("firmware_sim.state")
    return list(state.open_names()) if state is not None else []


def _new_threads(before: set[threading.Thread], grace_s: float = 2.0) -> list[str]:
    """Threads started during the test still alive after a short grace to finish."""
    deadline = time.monotonic() + grace_s
    while True:
        alive = [t for t in threading.enumerate() if t not in before and t.is_alive()]
        if not alive or time.monotonic() > deadline:
            return [t.name for t in alive]
        time.sleep(0.01)


@pytest.fixture(autouse=True)
def isolated_state(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """Point XDG_STATE_HOME, XDG_CONFIG_HOME (so no user config applies) and
    XDG_RUNTIME_DIR (so no serve of the developer's, nor of another test, answers a
    test's commands) at fresh directories; fail a test that leaves a port open."""
    state_home = tmp_path / "xdg-state"
    monkeypatch.setenv("XDG_STATE_HOME", str(state_home))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg-config"))
    # A serve's Unix socket lives here, and a socket's path must stay under 108 bytes:
    # a short directory of its own, not one under the test's deep tmp_path.
    runtime = tempfile.mkdtemp(prefix="gimbalctl-rt-")
    monkeypatch.setenv("XDG_RUNTIME_DIR", runtime)
    for name in ("GIMBALCTL_CONFIG", "GIMBALCTL_PORT"):
        monkeypatch.delenv(name, raising=False)
    threads, ptys = set(threading.enumerate()), _pty_fds()
    yield state_home
    leaks = []
    if ports := _open_sim_ports():
        leaks.append(f"sim ports still open: {ports}")
    if names := _new_threads(threads):
        leaks.append(f"threads still running: {names}")
    if fds := _pty_fds() - ptys:
        leaks.append(f"pty descriptors still open: {sorted(fds)}")
    shutil.rmtree(runtime, ignore_errors=True)
    if leaks:
        pytest.fail("; ".join(leaks))


@pytest.fixture
def runtime_dir() -> Path:
    """The test's own XDG_RUNTIME_DIR (see ``isolated_state``)."""
    return Path(os.environ["XDG_RUNTIME_DIR"])
