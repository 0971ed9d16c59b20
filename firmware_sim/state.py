"""Persistence of ``sim://NAME`` buses between processes, the port lock, and open ports.

A bus named NAME lives in ``$XDG_STATE_HOME/gimbalctl/sim-NAME.json`` (default
``~/.local/state/gimbalctl``): every servo's control table and physical state, and the
wall-clock time it was saved. Loading advances physics by the time elapsed since, so powered
servos move on between two processes as real ones do between two commands. Saves are
crash-safe (a temporary file renamed over the old one).

Like a serial device, a port is held by one process at a time: ``PortLock`` takes an
exclusive ``flock`` on ``sim-NAME.lock`` and a second open fails with ``PortBusyError``.

The ports open in this process are registered by name: ``open_link(NAME)`` returns the
``Link`` behind ``sim://NAME`` (its ``bus`` and ``clock``), so a test can reach the servos a
driver is talking to.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import tempfile
import time
from pathlib import Path
from types import TracebackType
from typing import TypedDict

from firmware_sim.bus import SimBus
from firmware_sim.link import Link

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_open_links: dict[str, Link] = {}


class PortBusyError(OSError):
    """The simulated port is already held (by another process, or open in this one)."""


def check_name(name: str) -> str:
    """A bus name must be safe in a file name."""
    if not _NAME.fullmatch(name):
        raise ValueError(f"bad sim bus name {name!r}: use letters, digits, '_', '.', '-'")
    return name


def state_dir() -> Path:
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(Path.home(), ".local", "state")
    return Path(base) / "gimbalctl"


def state_path(name: str) -> Path:
    return state_dir() / f"sim-{check_name(name)}.json"


class PortLock:
    """Exclusive hold on ``sim://NAME`` across processes (released on close or exit)."""

    def __init__(self, name: str) -> None:
        path = state_path(name).with_suffix(".lock")
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise PortBusyError(f"sim://{name} is busy: held by pid {holder}") from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._fd: int | None = fd

    def release(self) -> None:
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    def __enter__(self) -> PortLock:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.release()


def save(name: str, bus: SimBus) -> None:
    """Write the bus's state atomically, stamped with the wall-clock time."""
    path = state_path(name)
    path.parent.mkdir(parents=True, exist_ok=True)
    document = {"saved_at": time.time(), "bus": bus.to_state()}
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(document, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def load(name: str) -> SimBus | None:
    """The saved bus with physics run on over the time since it was saved; None if new."""
    path = state_path(name)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: unreadable sim state ({e}); `reset --forget` starts anew") from e
    bus = SimBus.from_state(document["bus"])
    elapsed = time.time() - float(document["saved_at"])
    if elapsed > 0:
        bus.advance(elapsed)
    return bus


def register(name: str, link: Link) -> None:
    if name in _open_links:
        raise PortBusyError(f"sim://{name} is busy: already open in this process")
    _open_links[name] = link


def unregister(name: str) -> None:
    _open_links.pop(name, None)


def open_link(name: str) -> Link:
    """The link behind the ``sim://NAME`` port open in this process (KeyError if none)."""
    try:
        return _open_links[name]
    except KeyError:
        raise KeyError(f"no sim://{name} port is open in this process") from None


def open_names() -> list[str]:
    """Names of the sim ports open in this process."""
    return sorted(_open_links)


def reset(name: str, *, forget: bool = False) -> bool:
    """Power-cycle every servo of ``sim://NAME`` (RAM back to defaults, EEPROM and position
    kept), or with ``forget`` delete its state so the next open builds the rig anew.
    Returns whether there was a saved state. PortBusyError if the port is open."""
    with PortLock(name):
        path = state_path(name)
        if forget:
            existed = path.exists()
            path.unlink(missing_ok=True)
            return existed
        bus = load(name)
        if bus is None:
            return False
        for servo in bus.servos:
            servo.reboot()
        save(name, bus)
        return True


class ServoStatus(TypedDict):
    id: int
    model: str
    baudrate: int
    powered: bool
    torque: bool
    position: int
    goal: int


class BusStatus(TypedDict):
    name: str
    state_file: str
    saved: bool  # False: no state yet (the next open builds a new rig)
    servos: list[ServoStatus]


def status(name: str) -> BusStatus:
    """What ``sim://NAME`` holds now: each servo's model, baud, torque, position and goal
    (physics run on to the present). ``servos`` is empty if no state was saved yet."""
    bus = load(name)
    servos: list[ServoStatus] = [] if bus is None else [
        {
            "id": servo.servo_id,
            "model": servo.model.name,
            "baudrate": servo.baudrate,
            "powered": servo.powered,
            "torque": bool(servo.read_item("Torque_Enable")),
            "position": servo.read_item("Present_Position"),
            "goal": servo.read_item("Goal_Position"),
        }
        for servo in bus.servos
    ]
    return {"name": name, "state_file": str(state_path(name)), "saved": bus is not None,
            "servos": servos}
