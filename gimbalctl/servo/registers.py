"""A servo's registers by name, in units: read, check, and write them safely.

The rules every register change shares:

- the model is the one the servo reports (its model number), never assumed;
- anything that would break the bus is refused with a ValueError before a byte is written:
  a read-only register, a value out of range, a baud the model lacks;
- EEPROM writes switch torque off first and back on after if it was on; where the family
  guards its EEPROM with a lock register (Feetech's ``Lock``) it is cleared and set again
  (``Unlocked``);
- every change ends with a read-back of what the servo now says.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import TracebackType

from gimbalctl.bus import ServoBus
from gimbalctl.config.models import Register, ServoModel
from gimbalctl.errors import GimbalError, ServoFaultError


def baud_of(model: ServoModel, value: int) -> int | None:
    """The baud a Baud_Rate register value selects on ``model``; None if it is none listed."""
    return next((baud for baud, v in model.bauds.items() if v == value), None)


def baud_from(model: ServoModel, value: int) -> int:
    """The baud of a Baud_Rate value; ValueError listing the model's values if none."""
    baud = baud_of(model, value)
    if baud is None:
        values = ", ".join(f"{v} = {b}" for b, v in sorted(model.bauds.items(),
                                                          key=lambda i: i[1]))
        raise ValueError(f"{model.name} Baud_Rate {value} is not a baud it supports: {values}")
    return baud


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
        elif reg.step:
            physical, unit = round(value * reg.step, 6), reg.unit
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


def resolve_register(model: ServoModel, spec: str) -> str:
    """The register named by ``spec``: a name (any case, ``-`` or ``_``) or ``@ADDRESS[:SIZE]``
    as in the control table; ValueError naming what the table has there."""
    if spec.startswith("@"):
        return _register_at(model, spec)
    names = {name.casefold(): name for name in model.registers}
    wanted = spec.replace("-", "_").casefold()
    if wanted not in names:
        raise ValueError(f"{model.name} has no register {spec!r} (gimbalctl servo dump "
                         f"lists them)")
    return names[wanted]


def _register_at(model: ServoModel, spec: str) -> str:
    """The register at ``@ADDRESS[:SIZE]``."""
    where, _, size_text = spec[1:].partition(":")
    try:
        address = int(where, 0)
        size = int(size_text, 0) if size_text else None
    except ValueError:
        raise ValueError(f"{spec!r}: expected @ADDRESS or @ADDRESS:SIZE, like @116:4") from None
    at = [(n, r) for n, r in model.registers.items() if r.address == address]
    for name, reg in at:
        if size is None or reg.size == size:
            return name
    there = ", ".join(f"{n} is @{r.address}:{r.size}" for n, r in at)
    raise ValueError(f"{model.name} has no register at {spec}" + (f" ({there})" if there
                                                                  else ""))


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
        baud_from(model, value)
    return reg


class Unlocked:
    """EEPROM writes to one servo: torque off (and the family's lock register cleared) on
    entry, both back on exit.

    ``write`` follows the servo when it changes its ID or baud, so the torque and lock are
    restored where it then answers.
    """

    def __init__(self, bus: ServoBus, servo_id: int) -> None:
        self.bus = bus
        self.servo_id = servo_id
        self.model = bus.model_of(servo_id)
        self._restore: list[tuple[str, int]] = []

    def __enter__(self) -> Unlocked:
        lock = self.bus.LOCK_REGISTER
        names = ["Torque_Enable", *([lock] if lock else [])]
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
            self.bus.baudrate = baud_from(self.model, value)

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
