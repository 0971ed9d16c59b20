"""The port adapter shared by both SDKs' ``PortHandler``: any port string, explicit timing.

Each backend subclasses its SDK's ``PortHandler`` once with ``UrlPortMixin`` first, so the
SDK's packet code runs unchanged while the port underneath:

- opens through ``serial.serial_for_url`` (device paths, ``socket://``, ``rfc2217://``,
  ``loop://`` and the simulator's ``sim://``, whose handler package is named, not imported);
- changes baud on an open port by setting ``ser.baudrate`` instead of reopening it;
- waits ``timeout_ms`` plus the packet's byte time for a reply, instead of the SDKs' fixed
  2 * 16 + 2 ms USB-latency allowance;
- drops unread input before every transaction (``clearPort``): the Feetech SDK only flushes
  output there, so a late reply would otherwise be taken as the answer to the next request;
- turns a port that fails mid-transaction (an unplugged adapter, a dropped socket) into a
  BusError naming it, and can be ``recover``ed after an interrupted transaction.

``sim_bus_config`` makes a ``sim://`` port the config's own gimbal: it names the config's
servos (IDs, models, baud) in the URL's ``servos=`` option, which the simulator reads, so
gimbalctl passes what the simulator needs through the URL and imports none of it.
"""

from __future__ import annotations

import contextlib
import errno
import os
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from gimbalctl.errors import BusError, PortError

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from gimbalctl.config.rig import BusConfig, GimbalConfig

SIM_HANDLER_PACKAGE = "firmware_sim.urlhandler"


def sim_bus_config(config: GimbalConfig, baudrate: int | None = None) -> BusConfig:
    """The config's bus, at ``baudrate`` if given; on a ``sim://`` port whose URL names no
    ``servos=``, with the config's servos named there (at the config's baud), so a new
    simulated bus holds this gimbal's servos and a saved one of other models is refused."""
    import urllib.parse

    bus = config.with_baud(baudrate).bus
    head, _, query = bus.port.partition("?")
    if not head.startswith("sim://") or "servos" in urllib.parse.parse_qs(query):
        return bus
    spec = ",".join(f"{a.servo.id}:{a.servo.model}@{config.bus.baudrate}" for a in config.axes)
    return replace(bus, port=f"{head}?{query}{'&' if query else ''}servos={spec}")


def open_serial(port: str, baudrate: int) -> Any:
    """``serial_for_url(port)`` non-blocking at ``baudrate``; PortError naming the port."""
    import serial

    if SIM_HANDLER_PACKAGE not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(SIM_HANDLER_PACKAGE)
    try:
        return serial.serial_for_url(port, baudrate=baudrate, bytesize=serial.EIGHTBITS,
                                     timeout=0)
    except (serial.SerialException, OSError, ValueError) as e:
        reason = " ".join(str(e).split()) or type(e).__name__
        if isinstance(number := getattr(e, "errno", None), int):
            reason = os.strerror(number)
        said = f"could not open port {port}: "  # pyserial's words: say them once
        if reason.lower().startswith(said.lower()):
            reason = reason[len(said):]
        if number == errno.ENOENT and "://" not in port:
            reason += " (no servos plugged in yet? --port sim://NAME runs it on the simulator)"
        # a sim:// port as the user named it, without the servos= spec filled in from the config
        shown = port.split("?", 1)[0] if port.startswith("sim://") else port
        raise PortError(f"cannot open port {shown}: {reason}") from None


def input_waiter(ser: Any) -> Callable[[float], object] | None:
    """How to wait up to a time (s) for input on ``ser``: the simulator's own wait, else
    ``select`` on a device's descriptor (a serial adapter, a pty); None where there is
    neither (a socket:// or rfc2217:// port is polled, as the SDKs do)."""
    if (wait := getattr(ser, "wait_for_input", None)) is not None:
        return wait  # type: ignore[no-any-return]
    fd = getattr(ser, "fd", None)
    if not isinstance(fd, int):
        return None
    import select

    return lambda timeout: select.select((fd,), (), (), timeout)


class UrlPortMixin:
    """Overrides of the SDK ``PortHandler`` methods; the attributes are the SDK's own."""

    port_name: str
    baudrate: int
    is_open: bool
    is_using: bool
    ser: Any
    tx_time_per_byte: float
    packet_start_time: float
    packet_timeout: float
    timeout_ms: float = 50.0
    _wait_for_input: Callable[[float], object] | None = None

    @property
    def clock(self) -> Any:
        """The port's own clock where it keeps simulated time (``sim://NAME?clock=manual``),
        else None: a control loop on this port runs on it."""
        return getattr(self.ser, "clock", None)

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 (the SDK's name)
        """Open the port (the SDK calls this from ``setBaudRate`` while closed)."""
        self.ser = open_serial(self.port_name, self.baudrate)
        self._wait_for_input = input_waiter(self.ser)
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = 10_000.0 / self.baudrate
        return True

    def setBaudRate(self, baudrate: int) -> bool:  # noqa: N802 (the SDK's name)
        """Open at ``baudrate``, or change the baud of the open port without reopening."""
        self.baudrate = baudrate
        if not self.is_open:
            return self.setupPort(baudrate)
        self.ser.baudrate = baudrate
        self.tx_time_per_byte = 10_000.0 / baudrate
        return True

    def clearPort(self) -> None:  # noqa: N802 (the SDK's name)
        """Drop unread input, so no stale reply survives into the next transaction.

        Only when there is some: flushing a pty's empty input still wakes the process on
        the other end, which costs it more than the look costs us.
        """
        if self.ser.in_waiting:
            self.ser.reset_input_buffer()

    def readPort(self, length: int) -> bytes:  # noqa: N802 (the SDK's name)
        """Up to ``length`` waiting bytes; BusError naming the port if it is gone.

        The SDKs call this in a loop until the reply is in or the packet's time is up.
        When nothing has arrived it waits for input (up to that time) where the port can
        (``input_waiter``) before it looks again, instead of returning at once: the loop
        would otherwise keep a core busy for every reply's time on the wire.
        """
        try:
            data: bytes = self.ser.read(length)  # pyserial's ports all return bytes
            if not data and self._wait_for_input is not None:
                left_ms = self.packet_timeout - (self.getCurrentTime() - self.packet_start_time)
                if left_ms > 0:
                    self._wait_for_input(left_ms / 1000.0)
                    data = self.ser.read(length)
        except OSError as e:  # pyserial's SerialException is an OSError
            raise self._lost(e) from None
        return data

    def writePort(self, packet: Sequence[int]) -> int:  # noqa: N802 (the SDK's name)
        """Send ``packet``; BusError naming the port if it is gone."""
        try:
            return int(self.ser.write(packet))
        except OSError as e:
            raise self._lost(e) from None

    def _lost(self, error: OSError) -> BusError:
        """The error for a port that failed mid-transaction; the port is left unmarked."""
        self.is_using = False  # the SDK never gets to clear it
        return BusError(f"lost port {self.port_name}: {' '.join(str(error).split())}")

    def recover(self) -> None:
        """Make the port usable after a transaction was cut short (say, by Ctrl-C).

        The SDKs mark the port busy while a packet is out and clear the mark only
        when the reply is handled; an interrupt in between would leave it marked.
        """
        self.is_using = False
        with contextlib.suppress(OSError):
            self.ser.reset_input_buffer()

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 (the SDK's name)
        """Wait ``timeout_ms`` beyond the time ``packet_length`` bytes take on the line."""
        self.setPacketTimeoutMillis(self.timeout_ms + self.tx_time_per_byte * packet_length)

    if TYPE_CHECKING:
        def setPacketTimeoutMillis(self, msec: float) -> None:  # noqa: N802 (the SDK's)
            """Supplied by the SDK's PortHandler."""

        def getCurrentTime(self) -> float:  # noqa: N802 (the SDK's)
            """Supplied by the SDK's PortHandler: milliseconds."""
