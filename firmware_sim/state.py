"""Persistence of ``sim://NAME`` buses between processes, the port lock, and open ports.

A bus named NAME lives in ``$XDG_STATE_HOME/gimbalctl/sim-NAME.json`` (default
``~/.local/state/gimbalctl``): every servo's control table and physical state, and the
wall-clock time it was saved. Loading advances physics by the time elapsed since (in closed
form, so a month-old state loads as fast as a fresh one), so powered servos move on between
two processes as real ones do between two commands, and a servo whose power was cut until a
time now past is powered up then. Saves are atomic (a temporary file renamed over the old
one), and a ``StateWriter`` saves in the background as the host changes the servos, so a
process killed mid-move leaves the goals it sent: the next load carries the motion on.
A state file that is not what ``save`` writes raises ``StateError`` naming the file and
the fix.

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
import math
import os
import re
import threading
import time
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType
from typing import TypedDict

from firmware_sim.bus import SimBus
from firmware_sim.link import Link
from firmware_sim.servo import SimServo

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_open_links: dict[str, Link] = {}
SAVE_INTERVAL_S = 0.02  # the background writer saves at most this often


class PortBusyError(OSError):
    """The simulated port is already held (by another process, or open in this one)."""


class StateError(ValueError):
    """A saved state that cannot be loaded; the message names the file and the fix."""


def check_name(name: str) -> str:
    """A bus name is a plain file-name part: letters, digits, '_', '.', '-', starting with a
    letter or digit (so no empty name, no '/', no '..', no leading '-')."""
    if not _NAME.fullmatch(name):
        raise ValueError(f"bad sim bus name {name!r}: use letters, digits, '_', '.', '-', "
                         "starting with a letter or digit")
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
    _write(name, bus.to_state(), time.time(), durable=True)


def _write(name: str, bus_state: dict[str, object], saved_at: float, *, durable: bool) -> None:
    """Replace the state file in one rename; ``durable`` also survives a power cut."""
    path = state_path(name)
    path.parent.mkdir(parents=True, exist_ok=True)
    # A name of this process's and thread's own (not tempfile's: its import is slow).
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump({"saved_at": saved_at, "bus": bus_state}, f)
            if durable:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def load(name: str) -> SimBus | None:
    """The saved bus with physics run on over the time since it was saved; None if new.

    StateError (one line naming the file and the fix) if the file is not a saved state."""
    path = state_path(name)
    fix = f"`gimbalctl sim reset --forget {name}` starts it anew"
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except (OSError, UnicodeError) as e:
        raise StateError(f"{path}: unreadable sim state ({e.__class__.__name__}); {fix}") from None
    try:
        document = json.loads(text)
        if not isinstance(document, dict):
            raise ValueError(f"a JSON {type(document).__name__}, not an object")
        saved_at = document["saved_at"]
        if (isinstance(saved_at, bool) or not isinstance(saved_at, int | float)
                or not math.isfinite(saved_at)):
            raise ValueError(f"saved_at is {saved_at!r}, not a time")
        bus = SimBus.from_state(document["bus"])
    except (ValueError, KeyError, TypeError, AttributeError, IndexError) as e:
        reason = f"no {e}" if isinstance(e, KeyError) else " ".join(str(e).split())
        raise StateError(f"{path}: corrupt sim state ({reason}); {fix}") from None
    _catch_up(bus, saved_at, time.time())
    return bus


def _catch_up(bus: SimBus, saved_at: float, now: float) -> None:
    """Run the physics from ``saved_at`` to ``now``, powering up servos whose power
    returned in between (an unpowered servo stands still until then)."""
    for servo in bus.servos:
        returns_at = servo.returns_at
        if not servo.powered and returns_at is not None and returns_at <= now:
            servo.power_on()
            servo.advance(now - max(returns_at, saved_at))
        elif servo.powered and now > saved_at:
            servo.advance(now - saved_at)


class StateWriter:
    """Saves a link's bus in the background whenever the host has changed its servos.

    ``poke`` after each host write; the thread saves at most every SAVE_INTERVAL_S, outside
    the host's transaction, so a process that dies mid-move loses at most that much.
    """

    def __init__(self, name: str, link: Link) -> None:
        self._name, self._link = name, link
        self._saved_changes = link.bus.changes
        self._wake = threading.Event()
        self._closing = False
        self._thread = threading.Thread(target=self._run, name=f"sim-{name}-writer", daemon=True)
        self._thread.start()

    def poke(self) -> None:
        """The host wrote to the bus: save soon if that changed a servo."""
        if self._link.bus.changes != self._saved_changes:
            self._wake.set()

    def _run(self) -> None:
        while True:
            self._wake.wait()
            if self._closing:
                return
            self._wake.clear()
            self._save_now(durable=False)
            time.sleep(SAVE_INTERVAL_S)

    def _save_now(self, *, durable: bool) -> None:
        changes, snapshot = self._link.snapshot()
        _write(self._name, snapshot, time.time(), durable=durable)
        self._saved_changes = changes

    def close(self) -> None:
        """Stop the thread and save the final state durably."""
        self._closing = True
        self._wake.set()
        self._thread.join()
        self._save_now(durable=True)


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


def describe(servos: Iterable[SimServo]) -> str:
    """Servos as a ``servos=`` spec: ``1:XM430-W350,2:XM430-W350``."""
    return ",".join(f"{s.servo_id}:{s.model.name}" for s in servos)


def reset(name: str, *, forget: bool = False) -> bool:
    """Power-cycle every servo of ``sim://NAME`` (RAM back to defaults, EEPROM and position
    kept), or with ``forget`` delete its state so the next open builds the rig anew.
    Returns whether there was a saved state. PortBusyError if the port is open."""
    with PortLock(name):
        path = state_path(name)
        if forget:
            existed = path.exists()
            path.unlink(missing_ok=True)
            # and its lock file: held here, so no other process is using it
            path.with_suffix(".lock").unlink(missing_ok=True)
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
