"""``sim://NAME?options``: a simulated servo bus in this process, behind a pyserial port.

Options (``&``-separated; an unknown option or a bad value raises ``SimUrlError``, which is
both a ``SerialException`` and a ``ValueError``, naming it):

- ``log=PATH``: append the bus log (JSON lines) to PATH.
- ``timing=wire|none``: pace replies at the baud plus Return Delay Time (default), or not.
- ``drop=P``, ``corrupt=P``, ``delay_ms=D``, ``seed=N``, ``vanish=ID@T0-T1``,
  ``fault=ID:KIND@T``: fault injection (``firmware_sim.faults``).
- ``servos=ID:MODEL[@BAUD],...``: the servos of a new bus, BAUD defaulting to 1 Mbps
  (default: three XM430-W350 at IDs 1-3, 1 Mbps). A saved bus holding a model not among
  these is refused, naming both and the fix.
- ``state=none``: no persistence (a fresh bus each open); by default the bus is loaded from
  and saved to the state file of ``firmware_sim.state`` (in the background as the host
  changes the servos, and on close), and held exclusively while open.
- ``clock=manual``: stepped simulated time (``firmware_sim.clock.ManualClock``), reachable as
  ``firmware_sim.state.open_link(NAME).clock``; default ``clock=real``.

Setting ``baudrate`` on the port sets the line baud: only servos at that baud answer.
"""

from __future__ import annotations

import time
import urllib.parse
from typing import NamedTuple

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from firmware_sim import rig, state
from firmware_sim.bus import SimBus
from firmware_sim.buslog import BusLog
from firmware_sim.clock import ManualClock, SimBusClock, WallClock
from firmware_sim.faults import NO_FAULTS, FaultPlan, parse_faults
from firmware_sim.link import Link
from firmware_sim.servo import SimServo

_POLL_S = 0.001  # how long a blocking read sleeps between looks at a real-time wire
_EARLY_S = 0.0001  # how much sooner than a reply is due ``wait_for_input`` wakes


class SimUrlError(SerialException, ValueError):
    """A ``sim://`` URL that cannot be opened as written."""


class SimUrl(NamedTuple):
    """A parsed ``sim://`` URL; ``servos`` are those ``servos=`` names, made once: the
    servos of a new bus, and what a saved one is checked against.  (A named tuple: a
    dataclass would take a millisecond of every start to define.)"""

    name: str
    log: str | None = None
    timing: bool = True
    faults: FaultPlan = NO_FAULTS
    servos: list[SimServo] | None = None
    persist: bool = True
    manual_clock: bool = False


def _is_default(options: dict[str, list[str]], key: str, default: str, other: str) -> bool:
    """Whether option ``key`` (one of two values) keeps its default."""
    value = options.pop(key, [default])[-1]
    if value not in (default, other):
        raise ValueError(f"option {key}={value}: expected {default} or {other}")
    return value == default


def parse_url(url: str) -> SimUrl:
    """Parse ``sim://NAME?options``; ValueError names a bad part."""
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != "sim":
        raise ValueError(f"expected a sim://NAME URL, got {url!r}")
    name = state.check_name(parts.netloc + parts.path)
    try:
        options = urllib.parse.parse_qs(parts.query, keep_blank_values=True, strict_parsing=True)
    except ValueError:
        raise ValueError(f"malformed options in {url!r}: expected key=value&...") from None
    faults = parse_faults(options)
    log = options.pop("log", [None])[-1]
    servos = options.pop("servos", [None])[-1]
    timing = _is_default(options, "timing", "wire", "none")
    persist = _is_default(options, "state", "file", "none")
    manual = not _is_default(options, "clock", "real", "manual")
    if options:
        raise ValueError(f"unknown option {', '.join(sorted(options))} in {url!r}")
    # Made here, so a bad spec is rejected even when a saved state makes it moot.
    asked = rig.parse_servos(servos) if servos is not None else None
    return SimUrl(name, log or None, timing, faults, asked, persist, manual)


def _check_saved(url: SimUrl, saved: SimBus) -> None:
    """ValueError if the saved bus holds a model ``servos=`` does not ask for. (Other IDs,
    bauds or fewer servos are what setting servos up leaves, and a real bus keeps them.)"""
    asked = url.servos
    assert asked is not None
    if {s.model.name for s in saved.servos} - {s.model.name for s in asked}:
        raise ValueError(f"the saved bus holds {state.describe(saved.servos)}, not the "
                         f"{state.describe(asked)} asked for; "
                         f"`gimbalctl sim reset --forget {url.name}` starts it anew")


class Serial(SerialBase):
    """A pyserial port onto an in-process SimBus (``serial.serial_for_url("sim://...")``)."""

    _link: Link | None = None
    _url: SimUrl | None = None
    _lock: state.PortLock | None = None
    _writer: state.StateWriter | None = None

    @property
    def clock(self) -> ManualClock | None:
        """The bus's stepped clock (``clock=manual``), for a controller to run on, so that
        motion takes simulated time, not wall time; None on real time."""
        link = self._link
        return link.clock if link is not None and isinstance(link.clock, ManualClock) else None

    def open(self) -> None:
        if self.is_open:
            raise SerialException("Port is already open.")
        if self.port is None:
            raise SerialException("Port must be configured before it can be used.")
        try:
            url = parse_url(str(self.port))
        except ValueError as e:
            raise SimUrlError(str(e)) from None
        try:
            self._lock = state.PortLock(url.name) if url.persist else None
            saved = state.load(url.name) if url.persist else None
            if saved is not None and url.servos:
                _check_saved(url, saved)
            bus = saved or self._new_bus(url)
            clock: SimBusClock = ManualClock() if url.manual_clock else WallClock()
            log = BusLog(url.log) if url.log else None
            self._link = Link(bus, clock, timing=url.timing, faults=url.faults, log=log)
            state.register(url.name, self._link)
            self._writer = state.StateWriter(url.name, self._link) if url.persist else None
        except state.StateError as e:  # the message names the file and the fix
            self._release()
            raise SimUrlError(str(e)) from e
        except ValueError as e:  # an option that does not fit the bus
            self._release()
            raise SimUrlError(f"could not open sim://{url.name}: {e}") from e
        except OSError as e:
            self._release()
            raise SerialException(f"could not open sim://{url.name}: {e}") from e
        self._url = url
        self.is_open = True
        self._reconfigure_port()

    def _new_bus(self, url: SimUrl) -> SimBus:
        return SimBus(url.servos or rig.default_rig(), baudrate=int(self.baudrate))

    def _release(self) -> None:
        """Let go of what ``open`` took: the link (and its log), then the port lock."""
        if self._link is not None:
            self._link.close()
            self._link = None
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def close(self) -> None:
        """Stop the bus; with persistence, save it and free the port for others."""
        if self.is_open and self._link is not None and self._url is not None:
            try:
                if self._writer is not None:
                    self._writer.close()
                    self._writer = None
            finally:
                state.unregister(self._url.name)
                self._release()
        self.is_open = False

    def _reconfigure_port(self) -> None:
        """The host changed the line settings: only the baud matters on the bus."""
        if self._link is not None:
            self._link.bus.baudrate = int(self.baudrate)

    def _open_link(self) -> Link:
        if not self.is_open or self._link is None:
            raise PortNotOpenError()
        return self._link

    @property
    def in_waiting(self) -> int:
        return self._open_link().in_waiting

    def read(self, size: int = 1) -> bytes:
        """Bytes that have arrived; with a timeout, wait up to it for ``size`` of them."""
        link = self._open_link()
        first = link.read(size)
        if self.timeout == 0 or len(first) >= size:  # the SDKs poll with timeout 0
            return first
        data = bytearray(first)
        deadline = None if self.timeout is None else time.monotonic() + self.timeout
        while len(data) < size and (deadline is None or time.monotonic() < deadline):
            time.sleep(_POLL_S)
            data += link.read(size - len(data))
        return bytes(data)

    def wait_for_input(self, timeout: float) -> None:
        """Sleep until a reply's bytes have arrived, at most ``timeout`` seconds: what
        ``select`` on a device's descriptor does, so a host waiting for a reply need not
        poll.  It wakes ``_EARLY_S`` before the reply is due (a sleep can overshoot by
        about that); nothing on the wire sleeps the whole ``timeout``.  A stepped clock
        does not wait: its reads move it to the reply's arrival."""
        link = self._open_link()
        if not link.timing or isinstance(link.clock, ManualClock):
            return
        due = link.next_arrival()
        left = timeout if due is None else min(timeout, due - link.clock.now() - _EARLY_S)
        if left > 0:
            time.sleep(left)

    def write(self, b: bytes | bytearray | memoryview) -> int:  # type: ignore[override]
        data = bytes(b)
        self._open_link().write(data)
        if self._writer is not None:
            self._writer.poke()
        return len(data)

    def reset_input_buffer(self) -> None:
        self._open_link().reset_input()

    def reset_output_buffer(self) -> None:
        """Writes reach the bus at once: nothing is ever waiting to go out."""
        self._open_link()

    def flush(self) -> None:
        self._open_link()

    @property
    def out_waiting(self) -> int:
        self._open_link()
        return 0
