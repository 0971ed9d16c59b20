"""Where a servo answers: identify and find it, move it to another ID or baud, restart or
reset it, and the register writes that may move it.

Every new servo ships at its family's factory ID and baud (``ServoBus.FACTORY_ID``,
``FACTORY_BAUD``).  A change that would make two servos answer at one place is refused
before a byte is written, and every change ends by finding the servo where it now answers.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gimbalctl.bus import Found, ServoBus
from gimbalctl.config.models import ServoModel
from gimbalctl.config.rig import AxisConfig
from gimbalctl.errors import BusError, BusTimeoutError
from gimbalctl.mechanism import limits
from gimbalctl.servo.registers import (
    Reading,
    Unlocked,
    baud_from,
    check_write,
    read_register,
    resolve_register,
    write_settings,
)


def identify(bus: ServoBus, servo_id: int) -> Found:
    """Ping ``servo_id`` at the bus's baud, name its model from its number and attach it.

    ValueError for an ID the protocol lacks or a model gimbalctl does not know;
    BusTimeoutError if it does not answer.
    """
    ids = bus.ids()
    if servo_id not in ids:
        raise ValueError(f"servo ID {servo_id} is outside {ids.start}..{ids.stop - 1} on "
                         f"{bus.protocol}")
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


def find_servo(bus: ServoBus, model: ServoModel, likely_ids: Sequence[int],
               bauds: Sequence[int], say: Callable[[str], None] = lambda _: None,
               ) -> Found | None:
    """The one servo on the bus, at any of ``bauds``; None if nothing answers.

    First ``likely_ids`` are pinged at each baud (a new servo is at its factory ID), then
    every ID is searched baud by baud (a broadcast ping where the protocol has one).
    ValueError if several servos answer at one baud: the walk needs each servo alone.
    """
    for baud in bauds:
        for servo_id in likely_ids:
            if answers_at(bus, servo_id, baud) is not None:
                bus.baudrate = baud
                return identify(bus, servo_id)
    for baud in bauds:
        say(f"searching every ID at {baud} baud")
        found = bus.scan(model.ids, [baud])
        if len(found) > 1:
            raise ValueError(f"several servos answer at {baud} baud (IDs "
                             f"{', '.join(str(f.servo_id) for f in found)})")
        if found:
            bus.baudrate = baud
            return identify(bus, found[0].servo_id)
    return None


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


def write_register(bus: ServoBus, servo_id: int, spec: str, value: int,
                   axis: AxisConfig | None = None) -> Change:
    """Write one register by name or address; ``ID`` and ``Baud_Rate`` go through
    ``set_id``/``set_baud`` and their checks.  A Goal_Position for the servo of ``axis``
    must lie within the joint limits."""
    model = bus.model_of(servo_id)
    name = resolve_register(model, spec)
    check_write(model, name, value)
    if name == "Goal_Position" and axis is not None:
        limits.check(axis.name, math.radians(axis.angle_deg(value)), *limits.axis_limits(axis),
                     context=f"Goal_Position {value}: ")
    before = Reading.of(model, name, bus.read(servo_id, name, alerts=False))
    if name == "ID":
        found = set_id(bus, servo_id, value)
    elif name == "Baud_Rate":
        found = set_baud(bus, servo_id, baud_from(model, value))
    else:
        write_settings(bus, servo_id, {name: value})
        found = Found(servo_id, bus.baudrate, model.model_number, model.name,
                      bus.firmwares.get(servo_id, 0))
    after = read_register(bus, found.servo_id, name)
    return Change(found, before, after)


def _await(bus: ServoBus, servo_id: int, wait_s: float = 1.0) -> Found:
    """The servo found again after a restart, pinged for up to ``wait_s``."""
    tries = max(1, math.ceil(1000.0 * wait_s / bus.config.timeout_ms))
    with contextlib.suppress(BusTimeoutError):
        bus.ping(servo_id, retries=tries)
    return identify(bus, servo_id)


def reboot(bus: ServoBus, servo_id: int) -> Found:
    """Restart a servo's firmware (where the protocol can) and find it again."""
    if not bus.HAS_REBOOT:
        raise ValueError(bus.reboot_refusal())
    bus.model_of(servo_id)
    bus.reboot(servo_id)
    return _await(bus, servo_id)


def reset_target(bus: ServoBus, servo_id: int, keep_id: bool, keep_baud: bool,
                 ) -> tuple[int, int]:
    """(ID, baud) a factory reset leaves the servo at; ValueError for a reset the protocol
    does not have."""
    if (keep_id, keep_baud) not in bus.RESET_OPTIONS:
        raise ValueError(bus.reset_refusal())
    return (servo_id if keep_id else bus.FACTORY_ID,
            bus.baudrate if keep_baud else bus.FACTORY_BAUD)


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
