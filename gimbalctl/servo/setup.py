"""The setup walk: a rig's servos, one at a time, each given its axis's ID, baud and limits.

Every new servo ships at its family's factory ID and baud, so a rig is set up one servo at
a time: ``setup_axes`` walks a config's axes, asks for each servo to be connected alone,
finds it (``servo.identity.find_servo``), and writes the axis's ID, the bus baud, Return
Delay Time 0 and the position limits the joint limits give (``axis_settings``).  A servo
already set up is left alone.  The register rules are ``servo.registers``'s, the moves
``servo.identity``'s.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from gimbalctl.bus import Found, ServoBus
from gimbalctl.config.models import ServoModel
from gimbalctl.config.rig import AxisConfig, GimbalConfig
from gimbalctl.errors import BusError
from gimbalctl.mechanism import limits
from gimbalctl.servo.identity import find_servo, set_baud, set_id
from gimbalctl.servo.registers import write_settings


def search_bauds(model: ServoModel, first: int, factory: int) -> list[int]:
    """The model's bauds in the order to look: ``first``, the ``factory`` baud, then fastest
    first."""
    head = [b for b in dict.fromkeys((first, factory)) if b in model.bauds]
    return head + sorted(set(model.bauds) - set(head), reverse=True)


def position_limits(axis: AxisConfig) -> tuple[int, int] | None:
    """(Min, Max)_Position_Limit in ticks for the axis's joint limits, rounded inward and
    within the servo's one turn (a joint of exactly one turn, ±180°, ends a tick past its
    last); None where the model has no such registers or the joint needs more than one
    turn."""
    model = axis.servo.servo_model
    if axis.needs_multi_turn or "Min_Position_Limit" not in model.registers:
        return None
    low, high = limits.tick_range(axis)
    return max(low, model.tick_min), min(high, model.tick_max)


def axis_settings(axis: AxisConfig) -> dict[str, int]:
    """The registers setup writes for an axis, besides its ID and baud."""
    settings = {"Return_Delay_Time": 0}
    if (ends := position_limits(axis)) is not None:
        settings["Min_Position_Limit"], settings["Max_Position_Limit"] = ends
    return settings


@dataclass(frozen=True, slots=True)
class Changed:
    """A register's value before and after the setup wrote it."""

    before: int
    after: int


@dataclass(frozen=True, slots=True)
class AxisSetup:
    """One axis's servo: where it was found, what changed, and what it now reads."""

    axis: str
    found: Found
    now: Found
    left_alone: bool  # nothing needed changing
    changed: dict[str, Changed]  # by register
    settings: dict[str, int]  # what the registers setup writes read back at the new place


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
    changed = {n: Changed(before[n], after[n]) for n in target if before[n] != after[n]}
    return AxisSetup(axis.name, found, now, not changed, changed,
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
        order = list(bauds or search_bauds(model, config.bus.baudrate, bus.FACTORY_BAUD))
        prompt = (f"connect only the {axis.name} servo ({model.name}) and press Enter "
                  f"(s: skip, q: quit)")
        while (answer := ask(prompt).strip().lower()) not in ("q", "s"):
            try:
                result = _find_and_set_up(bus, config, axis, order, say)
            except (ValueError, BusError) as e:
                say(f"{axis.name}: {e}")
                prompt = f"fix that and press Enter to look again (s: skip {axis.name}, q: quit)"
                continue
            say(f"{axis.name}: " + ("already set up, left alone" if result.left_alone else
                                    ", ".join(f"{n} {c.before} -> {c.after}"
                                              for n, c in result.changed.items())))
            done.append(result)
            break
        if answer == "q":
            break
    return done


def _find_and_set_up(bus: ServoBus, config: GimbalConfig, axis: AxisConfig,
                     bauds: Sequence[int], say: Callable[[str], None]) -> AxisSetup:
    """Find the one servo connected (at the axis's ID or the factory one first) and set it
    up for ``axis``; ValueError if none answers."""
    likely = list(dict.fromkeys((axis.servo.id, bus.FACTORY_ID)))
    found = find_servo(bus, axis.servo.servo_model, likely, bauds, say)
    if found is None:
        raise ValueError(f"no servo answers at {', '.join(map(str, bauds))} "
                         f"baud: check its power and cable")
    say(f"{axis.name}: found {found.model} at ID {found.servo_id}, {found.baudrate} baud")
    return setup_servo(bus, config, axis, found)
