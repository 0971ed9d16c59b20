"""ServoBus: the public bus operations, written once; each protocol backend supplies hooks.

As in python-can, the methods a user calls live here and a backend (``dynamixel``,
``feetech``, or one another package adds through the ``gimbalctl.backends`` entry points)
only fills in what differs: the SDK objects (``@abstractmethod`` hooks), status-byte
decoding, and the protocol's facts as class attributes (factory baud, reset and reboot,
the EEPROM lock, the motion-profile registers).  Units are the registers' own
(``models.Register``).  Registers are addressed by name through the model table of the servo
(``attach``), values range-checked before any byte is sent.  Every SDK result goes through
``_run``, the one place that retries transient faults, counts them and turns the rest into
the gimbalctl error tree.
"""

from __future__ import annotations

import contextlib
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from types import TracebackType
from typing import Any, ClassVar, NamedTuple, TypeVar

from gimbalctl.config import plugins
from gimbalctl.config.models import SERVO_MODELS, Register, ServoModel, WireProtocol, servo_model
from gimbalctl.config.rig import BusConfig
from gimbalctl.debuglog import DebugLog
from gimbalctl.errors import BusError, BusTimeoutError, ConfigError, ServoFaultError

from .sdk import PacketHandler, PacketRecorder, PortHandler, SdkResults
from .stats import BusStats

log = DebugLog(__name__)

T = TypeVar("T")
# What one SDK call returns, normalised: (value, SDK result code, {servo id: status byte}).
Outcome = tuple[T, int, dict[int, int]]

#: The built-in backends by protocol; ``plugins.GROUP`` entry points add more.
BACKENDS: Mapping[WireProtocol, str] = {
    "dynamixel2": "gimbalctl.bus.dynamixel:Protocol2Bus",
    "dynamixel1": "gimbalctl.bus.dynamixel:Protocol1Bus",
    "feetech-sts": "gimbalctl.bus.feetech:StsBus",
    "feetech-scs": "gimbalctl.bus.feetech:ScsBus",
}

SDK_SUCCESS = 0  # COMM_SUCCESS in both SDKs

# The registers a telemetry read covers, in one block read per servo.
TELEMETRY = ("Torque_Enable", "Moving", "Present_Velocity", "Present_Position",
             "Present_Input_Voltage", "Present_Temperature")


@dataclass(frozen=True, slots=True)
class Found:
    """A servo that answered a scan."""

    JSON_NAMES: ClassVar[dict[str, str]] = {"servo_id": "id"}  # its record's keys

    servo_id: int
    baudrate: int
    model_number: int
    model: str | None  # the model's name, None for a model gimbalctl does not know
    firmware: int


@dataclass(frozen=True, slots=True)
class SyncWrite:
    """A Sync Write checked and encoded, ready to send (``ServoBus.prepare_sync_write``)."""

    name: str  # the register's
    packet: bytes  # the instruction packet as the SDK builds it


class Telemetry(NamedTuple):
    """One servo's state in physical units (position in the servo's own ticks)."""

    position_ticks: int
    velocity_dps: float
    temperature_c: float
    voltage_v: float
    load_pct: float
    moving: bool
    torque_on: bool
    hardware_errors: tuple[str, ...]


def backend_class(protocol: WireProtocol) -> type[ServoBus]:
    """The ServoBus class of ``protocol``, its module imported only now; ConfigError naming
    the known protocols if no backend has it."""
    target = BACKENDS.get(protocol) or plugins.backend_targets().get(protocol)
    if target is None:
        known = ", ".join([*BACKENDS, *plugins.backend_targets()])
        raise ConfigError(f"no backend speaks {protocol!r}; known protocols: {known}")
    cls = plugins.load(target)
    if not (isinstance(cls, type) and issubclass(cls, ServoBus)):
        raise ConfigError(f"backend {target} of {protocol!r} is not a ServoBus")
    return cls


def open_bus(config: BusConfig) -> ServoBus:
    """The ServoBus of ``config.protocol``, open."""
    return backend_class(config.protocol)(config).open()


def bits_of(error: int, names: Mapping[int, str]) -> tuple[str, ...]:
    """The names of the bits set in ``error``, lowest bit first."""
    return tuple(name for bit, name in sorted(names.items()) if error & (1 << bit))


class ServoBus(ABC):
    """One serial bus of servos of one protocol; a context manager, ``close`` idempotent."""

    protocol: ClassVar[WireProtocol]
    #: The family's models besides the built-in ones of ``protocol`` (a plugin's own).
    MODELS: ClassVar[tuple[ServoModel, ...]] = ()
    #: The SDK module's result codes.
    SDK: ClassVar[SdkResults]
    #: Address of the firmware version byte, the same on every model of the protocol.
    FIRMWARE_ADDRESS: ClassVar[int]
    #: Hardware-fault bits of the status byte (Protocol 1.0, Feetech) or the hardware error
    #: register (Protocol 2.0), by bit number.
    HARDWARE_BITS: ClassVar[Mapping[int, str]]
    #: The register that holds the hardware faults, where the status byte only flags them.
    HARDWARE_ERROR_REGISTER: ClassVar[str | None] = None
    #: Whether the protocol has a Sync Read instruction.
    HAS_SYNC_READ: ClassVar[bool] = True
    #: Where a new servo answers: its ID and baud as shipped.
    FACTORY_ID: ClassVar[int] = 1
    FACTORY_BAUD: ClassVar[int]
    #: The register that guards the EEPROM (cleared before EEPROM writes), if any.
    LOCK_REGISTER: ClassVar[str | None] = None
    #: The servo's own motion profile: its speed register and acceleration register (None
    #: where the family has none; a model without it is skipped).  0 in either is unlimited.
    PROFILE_REGISTERS: ClassVar[tuple[str, str | None]]
    #: Whether the protocol has a Reboot instruction.
    HAS_REBOOT: ClassVar[bool] = False
    #: The factory resets the protocol has: (keep ID, keep baud) -> the instruction's option.
    RESET_OPTIONS: ClassVar[Mapping[tuple[bool, bool], int]] = {}
    #: Why a reset RESET_OPTIONS lacks is refused, and what to do instead.
    RESET_REFUSAL: ClassVar[str] = "{protocol} has no factory reset instruction"

    def __init__(self, config: BusConfig) -> None:
        self.config = config
        self.stats = BusStats()
        self.axes: dict[int, str] = {}
        self.models: dict[int, ServoModel] = {}
        self.firmwares: dict[int, int] = {}
        self._shared: dict[tuple[str, tuple[int, ...]], Register] = {}
        self._port: PortHandler | None = None
        self._handler: PacketHandler | None = None
        self._meanwhile: Callable[[], None] | None = None  # see sync_read

    # ---- the protocol's facts ----------------------------------------------------------

    @classmethod
    def family(cls) -> tuple[ServoModel, ...]:
        """The servo models that speak this protocol."""
        return tuple(m for m in SERVO_MODELS.values() if m.protocol == cls.protocol) + \
            cls.MODELS

    @classmethod
    def ids(cls) -> range:
        """The IDs a servo of this protocol can have."""
        ranges = [model.ids for model in cls.family()]
        return range(min(r.start for r in ranges), max(r.stop for r in ranges))

    @classmethod
    def reboot_refusal(cls) -> str:
        """Why a reboot is refused where the protocol has none."""
        return f"{cls.protocol} has no reboot instruction: power the servo off and on instead"

    @classmethod
    def reset_refusal(cls) -> str:
        """Why a factory reset RESET_OPTIONS lacks is refused."""
        return cls.RESET_REFUSAL.format(protocol=cls.protocol)

    # ---- backend hooks ---------------------------------------------------------------------

    @abstractmethod
    def _new_port(self) -> PortHandler:
        """An unopened SDK PortHandler (with ``UrlPortMixin``) on ``config.port``."""

    @abstractmethod
    def _new_handler(self) -> PacketHandler:
        """The SDK packet handler."""

    @abstractmethod
    def _status_errors(self, error: int) -> tuple[str, ...]:
        """The instruction errors (not hardware faults) a status byte reports."""

    def _result_kind(self, result: int) -> str:
        """``"ok"``, ``"timeouts"``, ``"corrupt"`` or ``"other"`` for an SDK result code."""
        sdk = self.SDK
        if result == sdk.COMM_SUCCESS:
            return "ok"
        return {sdk.COMM_RX_TIMEOUT: "timeouts", sdk.COMM_RX_CORRUPT: "corrupt"}.get(result,
                                                                                    "other")

    def _has_alert(self, error: int) -> bool:
        """Whether a status byte reports a hardware fault."""
        return bool(bits_of(error, self.HARDWARE_BITS))

    def _group_read(self, address: int, size: int,
                    ids: tuple[int, ...]) -> Outcome[dict[int, bytes]]:
        """One Sync Read of ``size`` bytes at ``address`` from ``ids`` (where HAS_SYNC_READ)."""
        raise BusError(f"{self.protocol} has no Sync Read instruction")

    def _read_replies(self, size: int, ids: tuple[int, ...]) -> Outcome[dict[int, bytes]]:
        """The status packets of a Sync Read just sent, one per servo in ``ids`` order."""
        port, handler = self._sdk()
        data: dict[int, bytes] = {}
        errors: dict[int, int] = {}
        self._replies_on_the_wire()
        for servo_id in ids:
            raw, result, errors[servo_id] = handler.readRx(port, servo_id, size)
            if result != SDK_SUCCESS:
                return {}, result, {}
            data[servo_id] = bytes(raw)
        return data, SDK_SUCCESS, errors

    def hardware_errors(self, servo_id: int) -> tuple[str, ...]:
        """The hardware faults a servo reports now (empty when healthy)."""
        if self.HARDWARE_ERROR_REGISTER is not None:
            faults = self.read(servo_id, self.HARDWARE_ERROR_REGISTER, alerts=False)
        else:  # the status byte of any read carries them
            _, faults = self._read_raw(servo_id, self.FIRMWARE_ADDRESS, 1, alerts=False)
        return bits_of(faults, self.HARDWARE_BITS)

    def reboot(self, servo_id: int) -> None:
        """Restart a servo's firmware (clears a latched hardware fault)."""
        raise BusError(self.reboot_refusal())

    def factory_reset(self, servo_id: int, *, keep_id: bool, keep_baud: bool) -> None:
        """Restore a servo's factory settings, but for its ID and/or baud if asked.

        BusError when the protocol has no such reset (see RESET_OPTIONS).
        """
        option = self.RESET_OPTIONS.get((keep_id, keep_baud))
        if option is None:
            raise BusError(self.reset_refusal())
        self._command(servo_id, "factory reset",
                      lambda: self._reset_servo(servo_id, option))

    def _reset_servo(self, servo_id: int, option: int) -> tuple[int, int]:
        """Send the Factory Reset instruction; (result, error) as the SDK gives them."""
        raise BusError(self.reset_refusal())

    # ---- opening and closing ---------------------------------------------------------------

    def open(self) -> ServoBus:
        """Open the port at ``config.baudrate``; PortError naming the port if it cannot."""
        if self._port is None:
            port = self._new_port()
            port.timeout_ms = float(self.config.timeout_ms)
            port.baudrate = self.config.baudrate
            port.setupPort(self.config.baudrate)
            self._port, self._handler = port, self._new_handler()
            log.debug("opened %s: %s at %d baud, reply timeout %d ms, %d retries",
                      self.config.port, self.config.protocol, self.config.baudrate,
                      self.config.timeout_ms, self.config.retries)
        return self

    def recover(self) -> None:
        """Make the bus usable again after a transaction was interrupted (Ctrl-C)."""
        if self._port is not None:
            self._port.recover()

    def close(self) -> None:
        """Close the port; closing a closed bus does nothing."""
        if self._port is not None:
            port, self._port = self._port, None
            port.closePort()

    @property
    def is_open(self) -> bool:
        return self._port is not None

    def __enter__(self) -> ServoBus:
        return self.open()

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()

    @property
    def baudrate(self) -> int:
        return int(self._open_port().baudrate)

    @baudrate.setter
    def baudrate(self, baudrate: int) -> None:
        self._open_port().setBaudRate(baudrate)

    @property
    def timeout_ms(self) -> float:
        """How long to wait for a reply beyond its time on the line."""
        return float(self._open_port().timeout_ms)

    @timeout_ms.setter
    def timeout_ms(self, timeout_ms: float) -> None:
        self._open_port().timeout_ms = float(timeout_ms)

    @property
    def port_clock(self) -> Any:
        """The clock of a port that keeps simulated time (see UrlPortMixin.clock), else None."""
        return self._open_port().clock

    @property
    def sdk_port(self) -> PortHandler:
        """The SDK PortHandler underneath, for SDK code this class does not wrap."""
        return self._open_port()

    def _open_port(self) -> PortHandler:
        return self._sdk()[0]

    def _sdk(self) -> tuple[PortHandler, PacketHandler]:
        """The open port and its packet handler; BusError if the bus is closed."""
        if self._port is None or self._handler is None:
            raise BusError(f"bus on {self.config.port} is closed")
        return self._port, self._handler

    # ---- servos ----------------------------------------------------------------------------

    def attach(self, servo_id: int, model: str, axis: str = "", firmware: int | None = None,
               ) -> None:
        """Declare the model (and axis name, firmware) of a servo, for addressing by name."""
        self.models[servo_id] = servo_model(model)
        self._shared.clear()
        if axis:
            self.axes[servo_id] = axis
        if firmware is not None:
            self.firmwares[servo_id] = firmware

    def model_name(self, model_number: int) -> str | None:
        """The name of the model of this protocol with ``model_number``; None if unknown."""
        return next((m.name for m in self.family() if m.model_number == model_number), None)

    def model_of(self, servo_id: int) -> ServoModel:
        try:
            return self.models[servo_id]
        except KeyError:
            raise ValueError(f"servo {servo_id} has no model: attach() it first") from None

    def where(self, servo_id: int) -> str:
        """``servo 2 (tilt)``: how messages name a servo."""
        axis = self.axes.get(servo_id)
        return f"servo {servo_id} ({axis})" if axis else f"servo {servo_id}"

    # ---- the one place SDK results become values or errors -------------------------------

    def _run(self, ids: tuple[int, ...], attempt: Callable[[], Outcome[T]], what: str,
             *, alerts: bool = True, retries: int | None = None) -> T:
        """Run ``attempt``, retrying timeouts and corrupt replies; raise on anything else.

        A status byte with instruction errors raises ServoFaultError naming them; one with a
        hardware fault raises ServoFaultError naming its bits unless ``alerts`` is False.
        """
        port, handler = self._sdk()
        tries = self.config.retries if retries is None else retries
        stats, ok = self.stats, self.SDK.COMM_SUCCESS
        kind = "timeouts"
        for n in range(tries + 1):
            if n:
                stats.count(ids, "retries")
            stats.count(ids, "transactions")
            value, result, errors = attempt()
            if result == ok:
                for servo_id, error in errors.items():
                    if error:  # a clear status byte reports nothing: the common case
                        self._check_status(servo_id, error, what, alerts)
                return value
            kind = self._result_kind(result)
            if kind == "other":
                text = handler.getTxRxResult(result)
                raise BusError(f"{what} on {self.config.port}: {text}")
            self.stats.count(ids, kind)
            log.debug("%s to %s: %s (try %d of %d)", what, ids or "all", kind, n + 1, tries + 1)
            port.clearPort()  # a late reply must not answer the next request
        who = ", ".join(self.where(i) for i in ids) or f"bus {self.config.port}"
        if kind == "timeouts":
            raise BusTimeoutError(f"{who} did not answer {what} "
                                  f"({tries + 1} tries, {self.config.timeout_ms} ms each)",
                                  servo_id=ids[0] if len(ids) == 1 else None,
                                  axis=self.axes.get(ids[0], "") if len(ids) == 1 else "")
        raise BusError(f"{who}: corrupt reply to {what} ({tries + 1} tries)")

    def _check_status(self, servo_id: int, error: int, what: str, alerts: bool) -> None:
        axis = self.axes.get(servo_id, "")
        if names := self._status_errors(error):
            raise ServoFaultError(f"{self.where(servo_id)} refused {what}: {', '.join(names)}",
                                  servo_id=servo_id, axis=axis, bits=names, code=error)
        if alerts and self._has_alert(error):
            bits = self.hardware_errors(servo_id)
            raise ServoFaultError(f"{self.where(servo_id)} hardware error: "
                                  f"{', '.join(bits) or 'unknown'}",
                                  servo_id=servo_id, axis=axis, bits=bits, code=error)

    # ---- single-servo operations -----------------------------------------------------------

    def ping(self, servo_id: int, *, retries: int | None = None) -> int:
        """The model number of the servo at ``servo_id``; BusTimeoutError if none answers."""
        def attempt() -> Outcome[int]:
            port, handler = self._sdk()
            model, result, error = handler.ping(port, servo_id)
            return int(model), result, {servo_id: error}
        return self._run((servo_id,), attempt, "ping", alerts=False, retries=retries)

    def firmware(self, servo_id: int) -> int:
        """The firmware version of a servo (the major version on Feetech)."""
        data, _ = self._read_raw(servo_id, self.FIRMWARE_ADDRESS, 1, alerts=False)
        return data[0]

    def scan(self, ids: Iterable[int] | None = None, bauds: Sequence[int] | None = None,
             ) -> list[Found]:
        """The servos answering among ``ids`` (default: every ID of the protocol) at each
        baud (default: the configured one).

        The bus is left at the configured baud.
        """
        wanted = set(self.ids() if ids is None else ids)
        found: list[Found] = []
        try:
            for baud in bauds or (self.config.baudrate,):
                self.baudrate = baud
                for servo_id, model_number in sorted(self._find(wanted).items()):
                    found.append(Found(servo_id, baud, model_number,
                                       self.model_name(model_number), self.firmware(servo_id)))
        finally:
            self.baudrate = self.config.baudrate
        return found

    def _find(self, ids: set[int]) -> dict[int, int]:
        """{id: model number} of the servos among ``ids`` that answer a ping."""
        found = {}
        for servo_id in sorted(ids):
            with contextlib.suppress(BusTimeoutError):
                found[servo_id] = self.ping(servo_id, retries=0)
        return found

    def _read_raw(self, servo_id: int, address: int, size: int, *, alerts: bool = True,
                  sent: bool = False, then: Callable[[], None] | None = None,
                  ) -> tuple[bytes, int]:
        """``size`` bytes at ``address``, and the status byte.

        ``sent``: the request is already out, so the first try only awaits the reply.
        ``then``: run the moment a clean reply is in, before it is checked and counted (a run
        of reads sends its next request there).
        """
        def attempt() -> Outcome[tuple[bytes, int]]:
            nonlocal sent
            port, handler = self._sdk()
            if not sent:
                result = handler.readTx(port, servo_id, address, size)
                if result != SDK_SUCCESS:
                    return (b"", 0), result, {}
            sent = False  # a retry sends the request again
            self._replies_on_the_wire()
            data, result, error = handler.readRx(port, servo_id, size)
            if result == SDK_SUCCESS:
                if len(data) != size:
                    result = self.SDK.COMM_RX_CORRUPT  # a short answer is no answer
                elif not error and then is not None:
                    then()
            return (bytes(data), error), result, {servo_id: error}
        return self._run((servo_id,), attempt, f"a read of {size} bytes at {address}",
                         alerts=alerts)

    def read(self, servo_id: int, name: str, *, alerts: bool = True) -> int:
        """The value of register ``name``."""
        model = self.model_of(servo_id)
        reg = model.register(name)
        data, _ = self._read_raw(servo_id, reg.address, reg.size, alerts=alerts)
        return self._decode(model, reg, data)

    def _read_each(self, name: str, ids: tuple[int, ...], alerts: bool) -> dict[int, int]:
        """Register ``name`` of each servo in ``ids``, one read after another.

        Each request after the first goes out as soon as the reply before it is in clean,
        so that reply is checked, counted and decoded while the next one is on the wire.
        """
        port, handler = self._sdk()
        models = [self.model_of(i) for i in ids]
        regs = [m.register(name) for m in models]
        values: dict[int, int] = {}
        ahead = False  # whether the request of the servo being read is already out

        def send_next(k: int) -> None:
            nonlocal ahead
            ahead = handler.readTx(port, ids[k], regs[k].address, regs[k].size) == SDK_SUCCESS

        for k, servo_id in enumerate(ids):
            reg, sent, ahead = regs[k], ahead, False
            then = partial(send_next, k + 1) if k + 1 < len(ids) else None
            data, _ = self._read_raw(servo_id, reg.address, reg.size, alerts=alerts,
                                     sent=sent, then=then)
            values[servo_id] = self._decode(models[k], reg, data)
        return values

    def read_registers(self, servo_id: int, names: Sequence[str], *,
                       alerts: bool = True) -> dict[str, int]:
        """Several registers in one read of the span that covers them."""
        return self._read_span(servo_id, names, alerts)[0]

    def _read_span(self, servo_id: int, names: Sequence[str],
                   alerts: bool) -> tuple[dict[str, int], int]:
        """``read_registers``, and the status byte of the read."""
        model = self.model_of(servo_id)
        regs = {name: model.register(name) for name in names}
        start = min(r.address for r in regs.values())
        end = max(r.address + r.size for r in regs.values())
        data, error = self._read_raw(servo_id, start, end - start, alerts=alerts)
        return {name: self._decode(model, r, data[r.address - start:r.address - start + r.size])
                for name, r in regs.items()}, error

    def write(self, servo_id: int, name: str, value: int, *, alerts: bool = True) -> None:
        """Write register ``name``; ValueError (nothing sent) if it is read-only or out of range."""
        model = self.model_of(servo_id)
        data = self._encode(model, name, value, servo_id)
        reg = model.register(name)
        self._command(servo_id, f"the write of {name} = {value}",
                      lambda: self._sdk()[1].writeTxRx(self._open_port(), servo_id,
                                                       reg.address, reg.size, list(data)),
                      alerts=alerts)

    def _command(self, servo_id: int, what: str, call: Callable[[], tuple[int, int]], *,
                 alerts: bool = False) -> None:
        """Run an SDK call that returns (result, status byte) and carries no data."""
        def attempt() -> Outcome[None]:
            result, error = call()
            return None, result, {servo_id: error}
        self._run((servo_id,), attempt, what, alerts=alerts)

    @staticmethod
    def _decode(model: ServoModel, reg: Register, data: bytes) -> int:
        return reg.decode(int.from_bytes(data, model.byteorder))

    def _encode(self, model: ServoModel, name: str, value: int, servo_id: int,
                reg: Register | None = None) -> bytes:
        """The bytes of ``value`` in register ``name`` (``reg``, where already looked up);
        ValueError naming the servo if the register is read-only or ``value`` out of range."""
        reg = model.register(name) if reg is None else reg
        if reg.access != "RW":
            raise ValueError(f"{self.where(servo_id)}: {model.name} {name} is read-only")
        try:
            raw = reg.encode(value)
        except ValueError as e:
            raise ValueError(f"{self.where(servo_id)}: {model.name} {name}: {e}") from None
        return raw.to_bytes(reg.size, model.byteorder)

    # ---- several servos at once ----------------------------------------------------------

    def _shared_register(self, ids: Iterable[int], name: str) -> Register:
        """The register ``name``, which must sit at one address and size on every servo.

        Looked up once per set of servos (until the next ``attach``): the control loop asks
        every cycle.
        """
        ids = tuple(ids)
        key = (name, ids)
        if (found := self._shared.get(key)) is not None:
            return found
        regs = {self.model_of(i).register(name) for i in ids}
        places = {(r.address, r.size, self.model_of(i).byteorder) for r in regs for i in ids}
        if len(places) != 1:
            raise ValueError(f"{name} is not at one address on servos {sorted(ids)}")
        self._shared[key] = reg = next(iter(regs))
        return reg

    def sync_read(self, name: str, ids: Sequence[int], *, alerts: bool = True,
                  meanwhile: Callable[[], None] | None = None) -> dict[int, int]:
        """Register ``name`` of every servo in ``ids``, in one Sync Read where there is one.

        If the group read keeps failing, each servo is read alone, so the error names the
        servo that does not answer.  ``alerts=False`` reads a servo in hardware alert too.
        ``meanwhile`` is work to do while the replies are on the wire (the control loop's
        goals): it runs once, after the (first) request has gone out, or at the end if no
        request went out; it must not raise.
        """
        self._meanwhile = meanwhile
        try:
            values = self._sync_read(name, tuple(ids), alerts)
        finally:
            pending, self._meanwhile = self._meanwhile, None
        if pending is not None:  # the backend did not get to it
            pending()
        return values

    def _replies_on_the_wire(self) -> None:
        """Run the work ``sync_read`` was given, once: a backend calls this between sending
        a group read and receiving its replies."""
        work, self._meanwhile = self._meanwhile, None
        if work is not None:
            work()

    def _sync_read(self, name: str, ids: tuple[int, ...], alerts: bool) -> dict[int, int]:
        if not self.HAS_SYNC_READ:
            return self._read_each(name, ids, alerts)
        reg = self._shared_register(ids, name)
        try:
            data = self._run(ids, lambda: self._group_read(reg.address, reg.size, ids),
                             f"a sync read of {name}", alerts=alerts)
        except BusError as e:
            if isinstance(e, ServoFaultError):
                raise
            return self._read_each(name, ids, alerts)
        order, decode = self.model_of(ids[0]).byteorder, reg.decode
        return {i: decode(int.from_bytes(data[i], order)) for i in ids}

    def sync_write(self, name: str, values: Mapping[int, int]) -> None:
        """Write register ``name`` on several servos in one Sync Write (no replies).

        Every value is checked before the packet is sent.
        """
        self.send(self.prepare_sync_write(name, values))

    def prepare_sync_write(self, name: str, values: Mapping[int, int]) -> SyncWrite:
        """The Sync Write of ``values`` to register ``name``, checked and encoded but not
        sent (ValueError naming the servo, as ``write``), for ``send`` to send later.

        The SDK builds the packet now, so sending it later is only the write: the control
        loop prepares a cycle's goals while its positions are on the wire.
        """
        reg = self._shared_register(values, name)
        param: list[int] = []
        for servo_id, value in values.items():
            param.append(servo_id)
            param += self._encode(self.models[servo_id], name, value, servo_id, reg)
        recorder = PacketRecorder()
        result = self._sdk()[1].syncWriteTxOnly(recorder, reg.address, reg.size, param,
                                                len(param))
        if result != SDK_SUCCESS:
            raise ValueError(f"a sync write of {name} to {len(values)} servos does not fit "
                             "in one packet")
        return SyncWrite(name, recorder.packet)

    def send(self, packet: SyncWrite) -> None:
        """Send a Sync Write ``prepare_sync_write`` made."""
        port, _ = self._sdk()
        sdk = self.SDK

        def attempt() -> Outcome[None]:
            if port.is_using:  # as the SDK's own send: a transaction is under way
                return None, sdk.COMM_PORT_BUSY, {}
            # No reply is awaited: the next request clears the input before it goes out.
            sent = port.writePort(packet.packet)
            return None, sdk.COMM_SUCCESS if sent == len(packet.packet) else sdk.COMM_TX_FAIL, {}
        self._run((), attempt, f"a sync write of {packet.name}")

    # ---- the servo in physical terms -------------------------------------------------------

    def torque(self, on: bool, ids: Iterable[int]) -> None:
        """Switch torque on or off; switching off works on a servo in a fault state too."""
        for servo_id in ids:
            self.write(servo_id, "Torque_Enable", int(on), alerts=on)

    def set_profile(self, servo_id: int, speed_dps: float | None,
                    accel_dps2: float | None) -> None:
        """The servo's own motion profile; None is unlimited (the firmware default).

        Values are rounded to the register's unit, at least 1 (0 would mean unlimited) and at
        most the register's maximum.
        """
        model = self.model_of(servo_id)
        for name, unit, limit in zip(self.PROFILE_REGISTERS, ("°/s", "°/s²"),
                                     (speed_dps, accel_dps2), strict=True):
            if name is None or name not in model.registers:
                continue
            reg = model.register(name)
            raw = 0 if limit is None else min(max(round(abs(limit) / reg.per(unit)), 1),
                                              reg.max)
            self.write(servo_id, name, raw)

    def telemetry(self, servo_id: int) -> Telemetry:
        """Position, speed, temperature, voltage, load, motion, torque and faults of a servo."""
        model = self.model_of(servo_id)
        current = "Current_Limit" in model.registers
        load = "Present_Current" if current else "Present_Load"
        faults = self.HARDWARE_ERROR_REGISTER  # in the same read, where there is one
        names = (*TELEMETRY, load) if faults is None else (*TELEMETRY, load, faults)
        values, error = self._read_span(servo_id, names, alerts=False)
        if current:
            load_pct = 100.0 * values[load] / model.register("Current_Limit").max
        else:
            load_pct = values[load] * model.register(load).per("%")
        return Telemetry(
            position_ticks=values["Present_Position"],
            velocity_dps=values["Present_Velocity"] * model.register("Present_Velocity").per("°/s"),
            temperature_c=float(values["Present_Temperature"]),
            voltage_v=values["Present_Input_Voltage"] / 10.0,
            load_pct=load_pct,
            moving=bool(values["Moving"]),
            torque_on=bool(values["Torque_Enable"]),
            hardware_errors=bits_of(error if faults is None else values[faults],
                                    self.HARDWARE_BITS),
        )
