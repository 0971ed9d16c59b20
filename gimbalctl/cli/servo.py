"""``gimbalctl servo ...``: set servos up one at a time: IDs, bauds, registers, reboot, reset.

The servo commands talk to whatever servo answers at an ID (its model comes from its model
number), at the config's bus protocol and baud unless ``--baud`` says otherwise; the logic is
in ``gimbalctl.servo.registers``, ``servo.identity`` and ``servo.setup``.  ``setup`` asks its
questions on stderr and reads the answers from stdin line by line, so it runs in a terminal,
a pty or a pipe alike.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, TypeVar

import click

from gimbalctl.cli.exit_codes import DECLINED
from gimbalctl.cli.params import BAUD, REGISTER_VALUE, SERVO_ID, baud_option, json_option
from gimbalctl.cli.session import Session, emit_json, fail, pass_session
from gimbalctl.plain import as_dict

if TYPE_CHECKING:
    from gimbalctl.bus import Found, ServoBus
    from gimbalctl.servo.registers import Reading

F = TypeVar("F", bound=Callable[..., Any])



def servo_id_argument(name: str, metavar: str = "ID") -> Callable[[F], F]:
    """A servo ID argument."""
    return click.argument(name, metavar=metavar, type=SERVO_ID)


@contextmanager
def open_servo(session: Session, baud: int | None, servo_id: int,
               ) -> Iterator[tuple[ServoBus, Found]]:
    """The bus at ``baud`` (default the config's) and the servo answering at ``servo_id``."""
    from gimbalctl.bus import open_bus
    from gimbalctl.bus.port import sim_bus_config
    from gimbalctl.servo.identity import identify

    with open_bus(sim_bus_config(session.config(), baud)) as bus:
        yield bus, identify(bus, servo_id)


def where(found: Found) -> str:
    """``servo 2 (XM430-W350, firmware 52, 1000000 baud)``."""
    return (f"servo {found.servo_id} ({found.model}, firmware {found.firmware}, "
            f"{found.baudrate} baud)")


def report(as_json: bool, message: str, before: Found, now: Found,
           readings: Sequence[Reading]) -> None:
    """What a change did: where the servo was, where it answers now, what it reads back."""

    if as_json:
        emit_json({"before": as_dict(before), "now": as_dict(now),
                   "registers": [as_dict(r) for r in readings]})
        return
    click.echo(message)
    click.echo(f"now answers as {where(now)}: " + ", ".join(r.text() for r in readings))


def change_servo(session: Session, baud: int | None, servo_id: int, as_json: bool,
                 change: Callable[[ServoBus, Found], Found], message: Callable[[Found], str],
                 registers: Sequence[str]) -> None:
    """Find servo ``servo_id``, ``change`` it (which returns where it answers now) and
    report that: ``message`` of the servo as it was, ``registers`` read back where it is
    now.  The one path of set-id, set-baud, reboot and factory-reset."""
    from gimbalctl.servo.registers import read_register

    with open_servo(session, baud, servo_id) as (bus, before):
        now = change(bus, before)
        report(as_json, message(before), before, now,
               [read_register(bus, now.servo_id, name) for name in registers])


@click.group("servo")
def servo_group() -> None:
    """Set servos up: IDs, baud rates, registers, reboot, factory reset.

    New servos ship at ID 1 and the factory baud (X series 57600, AX-12A and
    Feetech 1000000): `gimbalctl servo setup` gives each its axis's ID and
    the config's baud, one servo at a time.
    """


def _end_answer() -> None:
    """End the prompt's line where no terminal echoed the answer (stdin is a pipe)."""
    if not sys.stdin.isatty():
        click.echo("", err=True)


def _ask(prompt: str) -> str:
    """One answer from stdin (a terminal, pty or pipe); end of input stops the walk."""
    click.echo(f"{prompt}: ", err=True, nl=False)
    line = sys.stdin.readline()
    _end_answer()
    if not line:
        fail("setup stopped: no more answers on stdin", code=DECLINED)
    return line


def _say(message: str) -> None:
    click.echo(message, err=True)


@servo_group.command("setup")
@click.option("--axis", "axis_names", multiple=True, metavar="NAME",
              help="Set up only this axis (repeat for several). Default: every axis.")
@click.option("--search-baud", "bauds", type=BAUD, multiple=True,
              metavar="BAUD", help="Look for the servos only at this baud (repeat for "
                                   "several). Default: every baud the model supports.")
@json_option
@pass_session
def setup(session: Session, axis_names: tuple[str, ...], bauds: tuple[int, ...],
          as_json: bool) -> None:
    """Walk through the config's axes: connect each servo alone, press Enter, and it gets
    its axis's ID, the bus baud, Return Delay Time 0 and position limits from the joint
    limits.

    Servos are found at any ID and baud.  Running it again leaves servos that are
    already set up alone.
    """
    from gimbalctl.bus import open_bus
    from gimbalctl.bus.port import sim_bus_config
    from gimbalctl.servo.setup import setup_axes

    config = session.config()
    names = [a.name for a in config.axes]
    for name in axis_names:
        if name not in names:
            raise click.BadParameter(f"{name!r} is not an axis of the config "
                                     f"({', '.join(names)})", param_hint="--axis")
    axes = [a for a in config.axes if not axis_names or a.name in axis_names]
    for baud in bauds:
        for axis in axes:
            if baud not in axis.servo.servo_model.bauds:
                raise click.BadParameter(f"{axis.servo.model} ({axis.name}) does not support "
                                         f"{baud} baud", param_hint="--search-baud")
    with open_bus(sim_bus_config(config)) as bus:
        done = setup_axes(bus, config, _ask, _say, axes=axes, bauds=bauds)
    if as_json:
        emit_json({"axes": [as_dict(result) for result in done]})
        return
    for result in done:
        what = "already set up" if result.left_alone else "set up"
        settings = ", ".join(f"{n} {v}" for n, v in result.settings.items())
        click.echo(f"{result.axis}: {what}: servo {result.now.servo_id} at "
                   f"{result.now.baudrate} baud reads {settings}")
    skipped = [a.name for a in axes if a.name not in {r.axis for r in done}]
    if skipped:
        click.echo(f"not set up: {', '.join(skipped)}")


@servo_group.command("set-id")
@servo_id_argument("old", metavar="OLD")
@click.argument("new", type=SERVO_ID)
@baud_option
@json_option
@pass_session
def set_id_command(session: Session, old: int, new: int, baud: int | None,
                   as_json: bool) -> None:
    """Give servo OLD the ID NEW (refused if NEW already answers)."""
    from gimbalctl.servo.identity import set_id

    change_servo(session, baud, old, as_json, lambda bus, _: set_id(bus, old, new),
                 lambda _: f"servo {old} is now servo {new}", ("ID",))


@servo_group.command("set-baud")
@servo_id_argument("servo_id")
@click.argument("new_baud", metavar="BAUD", type=BAUD)
@baud_option
@json_option
@pass_session
def set_baud_command(session: Session, servo_id: int, new_baud: int, baud: int | None,
                     as_json: bool) -> None:
    """Switch servo ID to BAUD and check that it answers there."""
    from gimbalctl.servo.identity import set_baud

    change_servo(session, baud, servo_id, as_json,
                 lambda bus, _: set_baud(bus, servo_id, new_baud),
                 lambda before: f"servo {servo_id} moved from {before.baudrate} to "
                                f"{new_baud} baud", ("Baud_Rate",))


@servo_group.command("reboot")
@servo_id_argument("servo_id")
@baud_option
@json_option
@pass_session
def reboot_command(session: Session, servo_id: int, baud: int | None, as_json: bool) -> None:
    """Restart servo ID's firmware (Protocol 2.0), which clears a latched hardware error."""
    from gimbalctl.servo.identity import reboot

    change_servo(session, baud, servo_id, as_json, lambda bus, _: reboot(bus, servo_id),
                 lambda _: f"servo {servo_id} rebooted",
                 ("Torque_Enable", "Hardware_Error_Status"))


def _confirmed_reset(bus: ServoBus, before: Found, keep_id: bool, keep_baud: bool,
                     yes: bool) -> Found:
    """Factory-reset the servo found as ``before``, once the user says yes (or ``yes``
    does): the question names where it will answer, so nobody loses a servo unawares."""
    from gimbalctl.servo.identity import factory_reset, reset_target

    new_id, new_baud = reset_target(bus, before.servo_id, keep_id, keep_baud)
    if not yes:
        question = (f"reset {where(before)} to factory settings (it will answer at ID "
                    f"{new_id}, {new_baud} baud)?")
        try:
            confirmed = click.confirm(question, err=True)
        except click.Abort:
            confirmed = False
        _end_answer()
        if not confirmed:
            fail("factory reset not confirmed: nothing written", code=DECLINED)
    return factory_reset(bus, before.servo_id, keep_id=keep_id, keep_baud=keep_baud)


@servo_group.command("factory-reset")
@servo_id_argument("servo_id")
@click.option("--keep-id", is_flag=True, help="Keep the servo's ID (Protocol 2.0).")
@click.option("--keep-baud", is_flag=True,
              help="Keep its baud too (Protocol 2.0, with --keep-id).")
@click.option("--yes", is_flag=True, help="Do not ask for confirmation.")
@baud_option
@json_option
@pass_session
def factory_reset_command(session: Session, servo_id: int, keep_id: bool, keep_baud: bool,
                          yes: bool, baud: int | None, as_json: bool) -> None:
    """Restore servo ID's factory settings.

    Protocol 2.0 resets everything, everything but the ID (--keep-id), or everything but
    the ID and baud (--keep-id --keep-baud).  Protocol 1.0 always resets the ID to 1 and
    the baud to 1000000.  Feetech servos have no factory reset.
    """
    change_servo(session, baud, servo_id, as_json,
                 lambda bus, before: _confirmed_reset(bus, before, keep_id, keep_baud, yes),
                 lambda _: f"servo {servo_id} reset to factory settings",
                 ("ID", "Baud_Rate", "Return_Delay_Time"))


@servo_group.command("read")
@servo_id_argument("servo_id")
@click.argument("register", metavar="REGISTER")
@baud_option
@json_option
@pass_session
def read_command(session: Session, servo_id: int, register: str, baud: int | None,
                 as_json: bool) -> None:
    """Read REGISTER of servo ID: a control-table name (Present_Position) or @ADDRESS:SIZE."""
    from gimbalctl.servo.registers import read_register

    with open_servo(session, baud, servo_id) as (bus, found):
        reading = read_register(bus, servo_id, register)
    if as_json:
        emit_json({"servo": as_dict(found), "register": as_dict(reading)})
    else:
        click.echo(f"{where(found)} @{reading.address}:{reading.size} {reading.text()}")


@servo_group.command("write", context_settings={"ignore_unknown_options": True})
@servo_id_argument("servo_id")
@click.argument("register", metavar="REGISTER")
@click.argument("value", type=REGISTER_VALUE)
@baud_option
@json_option
@pass_session
def write_command(session: Session, servo_id: int, register: str, value: int,
                  baud: int | None, as_json: bool) -> None:
    """Write VALUE (raw, negative ones too) to REGISTER of servo ID and read it back.

    EEPROM registers are written with torque off (restored after).  Writing ID or
    Baud_Rate moves the servo, with the checks of set-id and set-baud.  A
    Goal_Position for the servo of a configured axis must be within its joint limits.
    """
    from gimbalctl.servo.identity import write_register

    with open_servo(session, baud, servo_id) as (bus, before):
        axis = next((a for a in session.config().axes
                     if (a.servo.id, a.servo.model) == (servo_id, before.model)), None)
        change = write_register(bus, servo_id, register, value, axis)
    report(as_json, f"servo {servo_id} {change.before.text()} -> {change.after.shown()}",
           before, change.servo, [change.after])


@servo_group.command("dump")
@servo_id_argument("servo_id")
@baud_option
@json_option
@pass_session
def dump_command(session: Session, servo_id: int, baud: int | None, as_json: bool) -> None:
    """Print servo ID's whole control table, raw and in units (E: EEPROM)."""
    from gimbalctl.servo.registers import dump

    with open_servo(session, baud, servo_id) as (bus, found):
        readings, refused = dump(bus, servo_id)
    if as_json:
        emit_json({"servo": as_dict(found), "registers": [as_dict(r) for r in readings],
                   "unreadable": refused})
        return
    click.echo(where(found))
    click.echo(f"{'addr':>4} {'size':>4} {'':2} {'':1} {'register':<26} value")
    for r in readings:
        click.echo(f"{r.address:>4} {r.size:>4} {r.access:<2} {'E' if r.eeprom else ' '} "
                   f"{r.name:<26} {r.shown()}")
    if refused:
        click.echo(f"not readable on this firmware: {', '.join(refused)}")


COMMANDS = (servo_group,)
