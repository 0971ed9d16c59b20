"""Servo setup: find a servo at any baud, give it an ID and a baud, registers by name in units.

Every new servo ships at ID 1 and its factory baud, so a rig is set up one servo at a time:
``setup_axes`` walks a config's axes, asks for each servo to be connected alone, finds it
(``find_servo``), and writes the axis's ID, the bus baud, Return Delay Time 0 and the position
limits the joint limits give (``axis_settings``).  A servo already set up is left alone.

The same pieces serve single changes (``set_id``, ``set_baud``, ``write_register``,
``reboot``, ``factory_reset``).  The rules they share:

- the model is the one the servo reports (its model number), never assumed;
- anything that would break the bus is refused with a ValueError before a byte is written:
  an ID or baud the model lacks, an ID already answering, a read-only register, a value out
  of range;
- EEPROM writes switch torque off first and back on after if it was on; Feetech servos are
  also unlocked (Lock = 0) and locked again (``Unlocked``);
- every change ends with a read-back of what the servo now says.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType, TracebackType
from typing import Any

from gimbalctl.bus import Found, ServoBus
from gimbalctl.config import AxisConfig, GimbalConfig
from gimbalctl.errors import BusError, BusTimeoutError, GimbalError, ServoFaultError
from gimbalctl.models import Protocol, Register, ServoModel

# Baud a servo of each protocol ships at: X series Baud Rate (8) = 1 (e-Manual
# control_table_baudrate_2.md); AX-12A Baud Rate (4) = 1, 1 Mbps (ax-12a.md); Feetech
# Baud Rate (6) = 0, 1 Mbps (servo-protocols.md §3.1).
FACTORY_BAUD: Mapping[Protocol, int] = MappingProxyType({
    "dynamixel2": 57600, "dynamixel1": 1_000_000, "feetech-sts": 1_000_000,
    "feetech-scs": 1_000_000})
FACTORY_ID = 1

_POSITIONS = ("Goal_Position", "Present_Position", "Min_Position_Limit", "Max_Position_Limit",
              "Homing_Offset", "Position_Trajectory")
# Physical units of raw register values: (unit, units per raw step), by protocol.  Positions
# are in the model's degrees per tick and currents in its mA per unit (below).  Sources: the
# e-Manual X-series, AX-12A pages; FTServo_Python sms_sts.py (Feetech speeds in steps/s,
# acceleration in 100 steps/s²); the Return Delay Time is 2 µs per unit on all of them.
_COMMON_UNITS: Mapping[str, tuple[str, float]] = {
    "Return_Delay_Time": ("µs", 2.0), "Temperature_Limit": ("°C", 1.0),
    "Present_Temperature": ("°C", 1.0), "Max_Voltage_Limit": ("V", 0.1),
    "Min_Voltage_Limit": ("V", 0.1), "Present_Input_Voltage": ("V", 0.1),
    "Present_Load": ("%", 0.1)}
_DXL2_UNITS: Mapping[str, tuple[str, float]] = {
    **_COMMON_UNITS,
    **dict.fromkeys(("Velocity_Limit", "Goal_Velocity", "Present_Velocity",
                     "Velocity_Trajectory", "Moving_Threshold", "Profile_Velocity"),
                    ("rpm", 0.229)),
    "Profile_Acceleration": ("rev/min²", 214.577),
    **dict.fromkeys(("PWM_Limit", "Goal_PWM", "Present_PWM"), ("%", 0.113)),
    "Bus_Watchdog": ("ms", 20.0), "Realtime_Tick": ("ms", 1.0)}
_DXL1_UNITS: Mapping[str, tuple[str, float]] = {
    **_COMMON_UNITS, "Moving_Speed": ("rpm", 0.111), "Present_Velocity": ("rpm", 0.111),
    "Max_Torque": ("%", 0.1), "Torque_Limit": ("%", 0.1)}
_FEETECH_UNITS: Mapping[str, tuple[str, float]] = {
    **_COMMON_UNITS, "Max_Torque_Limit": ("%", 0.1), "Torque_Limit": ("%", 0.1),
    "Goal_Time": ("ms", 1.0)}
_UNITS: Mapping[Protocol, Mapping[str, tuple[str, float]]] = MappingProxyType({
    "dynamixel2": _DXL2_UNITS, "dynamixel1": _DXL1_UNITS, "feetech-sts": _FEETECH_UNITS,
    "feetech-scs": _FEETECH_UNITS})
# Current items: XM430-W350 2.69 mA per unit, XL330-M288 1 mA (e-Manual).
_MA_PER_UNIT: Mapping[str, float] = MappingProxyType({"XM430-W350": 2.69, "XL330-M288": 1.0})
_CURRENTS = ("Current_Limit", "Goal_Current", "Present_Current")


def is_feetech(model: ServoModel) -> bool:
    """Whether the model's EEPROM is guarded by a Lock register to clear before writing."""
    return model.protocol in ("feetech-sts", "feetech-scs")


def baud_of(model: ServoModel, value: int) -> int | None:
    """The baud a Baud_Rate register value selects on ``model``; None if it is none listed."""
    return next((baud for baud, v in model.bauds.items() if v == value), None)


def _baud(model: ServoModel, value: int) -> int:
    """The baud of a Baud_Rate value ``check_write`` accepted."""
    baud = baud_of(model, value)
    if baud is None:
        raise ValueError(f"{model.name} Baud_Rate {value} is not a baud it supports: "
                         f"{_baud_list(model)}")
    return baud


def unit_of(model: ServoModel, name: str) -> tuple[str, float] | None:
    """(unit, units per raw step) of register ``name``; None where it has no physical unit."""
    if name in _POSITIONS:
        return "°", model.deg_per_tick
    if name in _CURRENTS and model.name in _MA_PER_UNIT:
        return "mA", _MA_PER_UNIT[model.name]
    if name in ("Present_Velocity", "Goal_Speed") and is_feetech(model):
        return "°/s", model.deg_per_tick
    if name == "Acceleration" and is_feetech(model):
        return "°/s²", 100.0 * model.deg_per_tick
    return _UNITS[model.protocol].get(name)


@dataclass(frozen=True, slots=True)
class Reading:
    """One register's value, raw and (where it has one) in physical units."""

    name: str
    address: int
    size: int
    access: str
    eeprom: bool
    value: int
    physical: float | None
    unit: str

    @classmethod
    def of(cls, model: ServoModel, name: str, value: int) -> Reading:
        reg = model.register(name)
        physical: float | None = None
        unit = ""
        if name == "Baud_Rate":
            baud = baud_of(model, value)
            physical, unit = (None, "") if baud is None else (float(baud), "baud")
        elif (scale := unit_of(model, name)) is not None:
            unit, step = scale
            physical = round(value * step, 6)
        return cls(name, reg.address, reg.size, reg.access, reg.eeprom, value, physical, unit)

    def shown(self) -> str:
        """``250 (500 µs)``: the raw value, and the physical one where there is one."""
        if self.physical is None:
            return str(self.value)
        number = self.physical
        text = str(int(number)) if number.is_integer() else f"{number:.6g}"
        return f"{self.value} ({text} {self.unit})"

    def text(self) -> str:
        """``Return_Delay_Time = 250 (500 µs)``."""
        return f"{self.name} = {self.shown()}"

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "address": self.address, "size": self.size,
                "access": self.access, "eeprom": self.eeprom, "value": self.value,
                "physical": self.physical, "unit": self.unit}


# ---- finding and naming servos -------------------------------------------------------------


def found_dict(found: Found) -> dict[str, Any]:
    """The JSON form of where a servo answers."""
    return {"id": found.servo_id, "baudrate": found.baudrate, "model": found.model,
            "model_number": found.model_number, "firmware": found.firmware}


def identify(bus: ServoBus, servo_id: int) -> Found:
    """Ping ``servo_id`` at the bus's baud, name its model from its number and attach it.

    BusTimeoutError if it does not answer; ValueError for a model gimbalctl does not know.
    """
    try:
        number = bus.ping(servo_id)
    except BusTimeoutError:
        raise BusTimeoutError(f"servo {servo_id} does not answer at {bus.baudrate} baud on "
                              f"{bus.config.port} (try --baud, or gimbalctl scan)",
                              servo_id=servo_id) from None
    name = bus.model_name(number)
    if name is None:
        raise ValueError(f"servo {servo_id} is model number {number}, not a {bus.protocol} "
                         f"model gimbalctl knows")
    firmware = bus.firmware(servo_id)
    bus.attach(servo_id, name, firmware=firmware)
    return Found(servo_id, bus.baudrate, number, name, firmware)


def answers_at(bus: ServoBus, servo_id: int, baudrate: int) -> int | None:
    """The model number of a servo answering ``servo_id`` at ``baudrate`` (one try), else
    None; the bus is left at its baud."""
    before = bus.baudrate
    bus.baudrate = baudrate
    try:
        return bus.ping(servo_id, retries=0)
    except BusTimeoutError:
        return None
    finally:
        bus.baudrate = before


def search_bauds(model: ServoModel, first: int) -> list[int]:
    """The model's bauds in the order to look: ``first``, the factory baud, then fastest
    first."""
    head = [b for b in dict.fromkeys((first, FACTORY_BAUD[model.protocol])) if b in model.bauds]
    return head + sorted(set(model.bauds) - set(head), reverse=True)


def find_servo(bus: ServoBus, model: ServoModel, likely_ids: Sequence[int],
               bauds: Sequence[int], say: Callable[[str], None] = lambda _: None,
               ) -> Found | None:
    """The one servo on the bus, at any of ``bauds``; None if nothing answers.

    First ``likely_ids`` are pinged at each baud (a new servo is at ID 1), then every ID
    is searched baud by baud (a broadcast ping where the protocol has one).  ValueError if
    several servos answer at one baud: the walk needs each servo alone on the bus.
    """
    for baud in bauds:
        for servo_id in likely_ids:
            if answers_at(bus, servo_id, baud) is not None:
                bus.baudrate = baud
                return identify(bus, servo_id)
    ids = range(model.register("ID").max + 1)
    for baud in bauds:
        say(f"searching every ID at {baud} baud")
        found = bus.scan(ids, [baud])
        if len(found) > 1:
            raise ValueError(f"several servos answer at {baud} baud (IDs "
                             f"{', '.join(str(f.servo_id) for f in found)})")
        if found:
            bus.baudrate = baud
            return identify(bus, found[0].servo_id)
    return None


# ---- registers -----------------------------------------------------------------------------


def resolve_register(model: ServoModel, spec: str) -> str:
    """The register named by ``spec``: a name (any case, ``-`` or ``_``) or ``@ADDRESS[:SIZE]``
    as in the control table; ValueError naming what the table has there."""
    if spec.startswith("@"):
        where, _, size_text = spec[1:].partition(":")
        try:
            address = int(where, 0)
            size = int(size_text, 0) if size_text else None
        except ValueError:
            raise ValueError(f"{spec!r}: expected @ADDRESS or @ADDRESS:SIZE, "
                             f"like @116:4") from None
        at = [(n, r) for n, r in model.registers.items() if r.address == address]
        for name, reg in at:
            if size is None or reg.size == size:
                return name
        there = ", ".join(f"{n} is @{r.address}:{r.size}" for n, r in at)
        raise ValueError(f"{model.name} has no register at {spec}" + (f" ({there})" if there
                                                                      else ""))
    names = {name.casefold(): name for name in model.registers}
    wanted = spec.replace("-", "_").casefold()
    if wanted not in names:
        raise ValueError(f"{model.name} has no register {spec!r} (gimbalctl servo dump "
                         f"lists them)")
    return names[wanted]


def read_register(bus: ServoBus, servo_id: int, spec: str) -> Reading:
    """One register of an identified servo, raw and in units."""
    model = bus.model_of(servo_id)
    name = resolve_register(model, spec)
    return Reading.of(model, name, bus.read(servo_id, name, alerts=False))


def dump(bus: ServoBus, servo_id: int) -> tuple[list[Reading], list[str]]:
    """The whole control table of an identified servo, and the registers it refused to read
    (items its firmware lacks).  One read per register: a span read across an item the
    firmware lacks would fail, or on Feetech come back short, for every item in it."""
    model = bus.model_of(servo_id)
    readings: list[Reading] = []
    refused: list[str] = []
    for name in sorted(model.registers, key=lambda n: model.registers[n].address):
        try:
            readings.append(Reading.of(model, name, bus.read(servo_id, name, alerts=False)))
        except ServoFaultError:
            refused.append(name)
    return readings, refused


def check_write(model: ServoModel, name: str, value: int) -> Register:
    """The register, if ``value`` may be written to it; ValueError saying why not."""
    reg = model.register(name)
    if reg.access != "RW":
        raise ValueError(f"{model.name} {name} is read-only")
    try:
        reg.encode(value)
    except ValueError as e:
        raise ValueError(f"{model.name} {name}: {e}") from None
    if name == "Baud_Rate":
        _baud(model, value)
    return reg


def _baud_list(model: ServoModel) -> str:
    return ", ".join(f"{v} = {b}" for b, v in sorted(model.bauds.items(), key=lambda i: i[1]))


class Unlocked:
    """EEPROM writes to one servo: torque off (Feetech: Lock 0) on entry, both back on exit.

    ``write`` follows the servo when it changes its ID or baud, so the torque and lock are
    restored where it then answers.
    """

    def __init__(self, bus: ServoBus, servo_id: int) -> None:
        self.bus = bus
        self.servo_id = servo_id
        self.model = bus.model_of(servo_id)
        self._restore: list[tuple[str, int]] = []

    def __enter__(self) -> Unlocked:
        names = ["Torque_Enable"] + (["Lock"] if is_feetech(self.model) else [])
        for name, value in self.bus.read_registers(self.servo_id, names, alerts=False).items():
            if value:
                self.bus.write(self.servo_id, name, 0, alerts=False)
                self._restore.insert(0, (name, value))
        return self

    def write(self, name: str, value: int) -> None:
        self.bus.write(self.servo_id, name, value, alerts=False)
        if name == "ID":
            self.servo_id = value
            self.bus.attach(value, self.model.name)
        elif name == "Baud_Rate":
            self.bus.baudrate = _baud(self.model, value)

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        try:
            for name, value in self._restore:
                self.bus.write(self.servo_id, name, value, alerts=False)
        except GimbalError:
            if error is None:
                raise  # else the error that ended the writes is the one to report


def write_settings(bus: ServoBus, servo_id: int, settings: Mapping[str, int]) -> dict[str, int]:
    """Write the registers whose value differs (EEPROM ones through ``Unlocked``); every
    value is checked first.  ``ID`` and ``Baud_Rate`` belong to ``set_id``/``set_baud``.
    Returns the values read back."""
    model = bus.model_of(servo_id)
    for name, value in settings.items():
        if name in ("ID", "Baud_Rate"):
            raise ValueError(f"{name} changes where the servo answers: use set_id/set_baud")
        check_write(model, name, value)
    names = list(settings)
    before = bus.read_registers(servo_id, names, alerts=False) if names else {}
    changes = {n: v for n, v in settings.items() if before[n] != v}
    eeprom = {n: v for n, v in changes.items() if model.register(n).eeprom}
    for name, value in changes.items():
        if name not in eeprom:
            bus.write(servo_id, name, value)
    if eeprom:
        with Unlocked(bus, servo_id) as unlocked:
            for name, value in eeprom.items():
                unlocked.write(name, value)
    return bus.read_registers(servo_id, names, alerts=False) if names else {}


def _refuse_taken(bus: ServoBus, servo_id: int, baudrate: int, why: str) -> None:
    number = answers_at(bus, servo_id, baudrate)
    if number is not None:
        other = bus.model_name(number) or f"model {number}"
        raise ValueError(f"{why}: ID {servo_id} is taken at {baudrate} baud ({other} "
                         f"answers there)")


def set_id(bus: ServoBus, old: int, new: int) -> Found:
    """Give servo ``old`` the ID ``new``; refused if ``new`` is invalid or answers already.
    Returns the servo found at its new ID."""
    model = bus.model_of(old)
    check_write(model, "ID", new)
    if new != old:
        _refuse_taken(bus, new, bus.baudrate, f"cannot give servo {old} ID {new}")
        with Unlocked(bus, old) as unlocked:
            unlocked.write("ID", new)
    found = identify(bus, new)
    if bus.read(new, "ID", alerts=False) != new:
        raise BusError(f"servo {new} reads back another ID")
    return found


def set_baud(bus: ServoBus, servo_id: int, baudrate: int) -> Found:
    """Switch servo ``servo_id`` to ``baudrate`` and find it there; refused if the model
    lacks the baud or another servo has its ID at that baud.  The bus follows it."""
    model = bus.model_of(servo_id)
    if baudrate not in model.bauds:
        raise ValueError(f"{model.name} does not support {baudrate} baud; it supports "
                         f"{', '.join(str(b) for b in sorted(model.bauds))}")
    if baudrate != bus.baudrate:
        _refuse_taken(bus, servo_id, baudrate, f"cannot move servo {servo_id} to {baudrate} baud")
        with Unlocked(bus, servo_id) as unlocked:
            unlocked.write("Baud_Rate", model.bauds[baudrate])
    found = identify(bus, servo_id)
    if bus.read(servo_id, "Baud_Rate", alerts=False) != model.bauds[baudrate]:
        raise BusError(f"servo {servo_id} answers at {baudrate} baud but its Baud_Rate "
                       f"reads another value")
    return found


@dataclass(frozen=True, slots=True)
class Change:
    """A write and what the servo says after it: where it answers, the register before/after."""

    servo: Found
    before: Reading
    after: Reading

    def as_dict(self) -> dict[str, Any]:
        return {"servo": found_dict(self.servo), "before": self.before.as_dict(),
                "after": self.after.as_dict()}


def write_register(bus: ServoBus, servo_id: int, spec: str, value: int,
                   axis: AxisConfig | None = None) -> Change:
    """Write one register by name or address; ``ID`` and ``Baud_Rate`` go through
    ``set_id``/``set_baud`` and their checks.  A Goal_Position for the servo of ``axis``
    must lie within the joint limits."""
    model = bus.model_of(servo_id)
    name = resolve_register(model, spec)
    check_write(model, name, value)
    if name == "Goal_Position" and axis is not None:
        low, high = sorted(axis.ticks(d) for d in (axis.min_deg, axis.max_deg))
        if not low <= value <= high:
            raise ValueError(f"Goal_Position {value} is outside {axis.name}'s joint limits "
                             f"({math.ceil(low)}..{math.floor(high)} ticks)")
    before = Reading.of(model, name, bus.read(servo_id, name, alerts=False))
    if name == "ID":
        found = set_id(bus, servo_id, value)
    elif name == "Baud_Rate":
        found = set_baud(bus, servo_id, _baud(model, value))
    else:
        write_settings(bus, servo_id, {name: value})
        found = Found(servo_id, bus.baudrate, model.model_number, model.name,
                      bus.firmwares.get(servo_id, 0))
    after = read_register(bus, found.servo_id, name)
    return Change(found, before, after)


# ---- reboot and factory reset --------------------------------------------------------------


def _await(bus: ServoBus, servo_id: int, wait_s: float = 1.0) -> Found:
    """The servo found again after a restart, pinged for up to ``wait_s``."""
    tries = max(1, math.ceil(1000.0 * wait_s / bus.config.timeout_ms))
    with contextlib.suppress(BusTimeoutError):
        bus.ping(servo_id, retries=tries)
    return identify(bus, servo_id)


def reboot(bus: ServoBus, servo_id: int) -> Found:
    """Restart a servo's firmware (Protocol 2.0 only) and find it again."""
    if bus.protocol != "dynamixel2":
        raise ValueError(f"{bus.protocol} has no reboot instruction: power the servo off and "
                         f"on instead")
    bus.model_of(servo_id)
    bus.reboot(servo_id)
    return _await(bus, servo_id)


def reset_target(bus: ServoBus, servo_id: int, keep_id: bool, keep_baud: bool,
                 ) -> tuple[int, int]:
    """(ID, baud) a factory reset leaves the servo at; ValueError for a reset the protocol
    does not have."""
    protocol = bus.protocol
    if protocol == "dynamixel2" and (keep_id, keep_baud) not in bus.RESET_OPTIONS:
        raise ValueError("Protocol 2.0 cannot keep the baud without the ID: add --keep-id")
    if protocol == "dynamixel1" and (keep_id or keep_baud):
        raise ValueError("Protocol 1.0 has one factory reset, which also sets the ID to 1 and "
                         "the baud to 1000000: run it without --keep-id/--keep-baud")
    if protocol not in ("dynamixel2", "dynamixel1"):
        raise ValueError(f"{protocol} servos have no factory reset instruction: write the "
                         f"registers back with gimbalctl servo write")
    return (servo_id if keep_id else FACTORY_ID,
            bus.baudrate if keep_baud else FACTORY_BAUD[protocol])


def factory_reset(bus: ServoBus, servo_id: int, *, keep_id: bool = False,
                  keep_baud: bool = False) -> Found:
    """Restore a servo's factory settings and find it where they put it.

    Protocol 2.0 can keep the ID, or the ID and the baud; Protocol 1.0 resets both; Feetech
    servos have no reset.  Refused if another servo already answers where it would land.
    """
    bus.model_of(servo_id)
    new_id, new_baud = reset_target(bus, servo_id, keep_id, keep_baud)
    if (new_id, new_baud) != (servo_id, bus.baudrate):
        _refuse_taken(bus, new_id, new_baud, f"cannot reset servo {servo_id}")
    bus.factory_reset(servo_id, keep_id=keep_id, keep_baud=keep_baud)
    bus.baudrate = new_baud
    return _await(bus, new_id)


# ---- the setup walk ------------------------------------------------------------------------


def position_limits(axis: AxisConfig) -> tuple[int, int] | None:
    """(Min, Max)_Position_Limit in ticks for the axis's joint limits, rounded inward; None
    where the model has no such registers or the joint needs more than one turn."""
    model = axis.servo.servo_model
    if axis.needs_multi_turn or "Min_Position_Limit" not in model.registers:
        return None
    low, high = sorted(axis.ticks(d) for d in (axis.min_deg, axis.max_deg))
    return math.ceil(low - 1e-9), math.floor(high + 1e-9)


def axis_settings(axis: AxisConfig) -> dict[str, int]:
    """The registers setup writes for an axis, besides its ID and baud."""
    settings = {"Return_Delay_Time": 0}
    if (limits := position_limits(axis)) is not None:
        settings["Min_Position_Limit"], settings["Max_Position_Limit"] = limits
    return settings


@dataclass(frozen=True, slots=True)
class AxisSetup:
    """One axis's servo: where it was found, what changed, and what it now reads."""

    axis: str
    found: Found
    now: Found
    changed: dict[str, tuple[int, int]]  # register: (before, after)
    settings: dict[str, int]  # what the registers setup writes read back at the new place

    @property
    def left_alone(self) -> bool:
        return not self.changed

    def as_dict(self) -> dict[str, Any]:
        return {"axis": self.axis, "found": found_dict(self.found), "now": found_dict(self.now),
                "left_alone": self.left_alone,
                "changed": {n: {"before": b, "after": a} for n, (b, a) in self.changed.items()},
                "settings": self.settings}


def set_up_as(bus: ServoBus, config: GimbalConfig, axis: AxisConfig, found: Found,
              ) -> AxisConfig | None:
    """The other axis whose ID, baud and settings the servo ``found`` already has, if any:
    that axis's servo was left connected."""
    for other in config.axes:
        if (other is not axis and (found.servo_id, found.baudrate, found.model) == (
                other.servo.id, config.bus.baudrate, other.servo.model)):
            wanted = axis_settings(other)
            if bus.read_registers(found.servo_id, list(wanted), alerts=False) == wanted:
                return other
    return None


def setup_servo(bus: ServoBus, config: GimbalConfig, axis: AxisConfig, found: Found,
                ) -> AxisSetup:
    """Give the servo ``found`` (the bus at its baud) the axis's ID, baud and settings."""
    if found.model != axis.servo.model:
        raise ValueError(f"the servo found is model {found.model}, but {axis.name}'s is "
                         f"{axis.servo.model}")
    settings = axis_settings(axis)
    target = {**settings, "ID": axis.servo.id,
              "Baud_Rate": axis.servo.servo_model.bauds[config.bus.baudrate]}
    if (other := set_up_as(bus, config, axis, found)) is not None:
        raise ValueError(f"the servo connected is already set up as {other.name} (ID "
                         f"{other.servo.id}): connect only the {axis.name} servo")
    before = bus.read_registers(found.servo_id, list(target), alerts=False)
    write_settings(bus, found.servo_id, settings)
    set_id(bus, found.servo_id, axis.servo.id)
    now = set_baud(bus, axis.servo.id, config.bus.baudrate)
    after = bus.read_registers(now.servo_id, list(target), alerts=False)
    wrong = [n for n, v in target.items() if after[n] != v]
    if wrong:
        raise BusError(f"{axis.name}: servo {now.servo_id} reads back "
                       f"{', '.join(f'{n} = {after[n]}' for n in wrong)}")
    return AxisSetup(axis.name, found, now,
                     {n: (before[n], after[n]) for n in target if before[n] != after[n]},
                     {n: after[n] for n in target})


def setup_axes(bus: ServoBus, config: GimbalConfig, ask: Callable[[str], str],
               say: Callable[[str], None] = lambda _: None, *,
               axes: Iterable[AxisConfig] | None = None,
               bauds: Sequence[int] | None = None) -> list[AxisSetup]:
    """The guided walk: for each axis, ``ask`` the user to connect only its servo (an empty
    answer goes on, ``s`` skips the axis, ``q`` stops), find it, set it up, report with
    ``say``.  A servo not found or refused is reported and asked for again.

    ``bauds`` limits the search (default: every baud the model supports).
    """
    done: list[AxisSetup] = []
    for axis in config.axes if axes is None else axes:
        model = axis.servo.servo_model
        order = list(bauds or search_bauds(model, config.bus.baudrate))
        prompt = (f"connect only the {axis.name} servo ({model.name}) and press Enter "
                  f"(s: skip, q: quit)")
        while True:
            answer = ask(prompt).strip().lower()
            if answer in ("q", "s"):
                break
            try:
                found = find_servo(bus, model, list(dict.fromkeys((axis.servo.id, FACTORY_ID))),
                                   order, say)
                if found is None:
                    raise ValueError(f"no servo answers at {', '.join(map(str, order))} "
                                     f"baud: check its power and cable")
                say(f"{axis.name}: found {found.model} at ID {found.servo_id}, "
                    f"{found.baudrate} baud")
                result = setup_servo(bus, config, axis, found)
            except (ValueError, BusError) as e:
                say(f"{axis.name}: {e}")
                prompt = f"fix that and press Enter to look again (s: skip {axis.name}, q: quit)"
                continue
            say(f"{axis.name}: " + ("already set up, left alone" if result.left_alone else
                                    ", ".join(f"{n} {b} -> {a}"
                                              for n, (b, a) in result.changed.items())))
            done.append(result)
            break
        if answer == "q":
            break
    return done


def replace_baud(config: GimbalConfig, baudrate: int | None) -> GimbalConfig:
    """The config with its bus at ``baudrate`` (unchanged for None)."""
    if baudrate is None:
        return config
    return replace(config, bus=replace(config.bus, baudrate=baudrate))
