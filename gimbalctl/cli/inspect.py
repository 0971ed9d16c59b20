"""Commands that look without moving: status, scan, doctor."""

from __future__ import annotations

import os
import re
import sys
import time
from dataclasses import asdict
from typing import TYPE_CHECKING

import click

from gimbalctl.cli.exit_codes import BAD_INPUT, FAULT
from gimbalctl.cli.params import BAUD, json_option
from gimbalctl.cli.session import Session, emit_json, fail, pass_session
from gimbalctl.cli.status_view import status_lines
from gimbalctl.records import status_record

if TYPE_CHECKING:
    from gimbalctl.bus import ServoBus
    from gimbalctl.config.rig import GimbalConfig


@click.command()
@click.option("--watch", is_flag=True, help="Refresh twice a second until Ctrl-C.")
@json_option
@pass_session
def status(session: Session, watch: bool, as_json: bool) -> None:
    """Where the camera points, the joints, each servo's health, distance to gimbal lock."""
    with session.open_gimbal() as gimbal:
        while True:
            record = status_record(gimbal.status())
            if as_json:
                emit_json(record, line=watch)
            else:
                if watch:
                    click.clear()
                click.echo("\n".join(status_lines(record)))
            if not watch:
                return
            time.sleep(0.5)


def _id_range(text: str | None, every: range) -> range:
    """The IDs ``--ids`` names, within ``every`` ID the protocol has (all of them for None)."""
    if text is None:
        return every
    match = re.fullmatch(r"(\d+)(?:-(\d+))?", text.strip())
    if not match:
        raise click.BadParameter(f"{text!r} is not an ID or a range like 1-20",
                                 param_hint="--ids")
    lo = int(match.group(1))
    hi = int(match.group(2) or lo)
    if hi >= every.stop:
        raise click.BadParameter(f"{text!r}: IDs run from {every.start} to {every.stop - 1}",
                                 param_hint="--ids")
    if lo > hi:
        raise click.BadParameter(f"{text!r}: the range runs backwards (write {hi}-{lo})",
                                 param_hint="--ids")
    return range(lo, hi + 1)


@click.command()
@click.option("--baud", "bauds", type=BAUD, multiple=True, metavar="BAUD",
              help="Baud rate to try (repeat for several). Default: the config's.")
@click.option("--ids", metavar="A-B",
              help="IDs to look for. Default: every ID the bus protocol has.")
@json_option
@pass_session
def scan(session: Session, bauds: tuple[int, ...], ids: str | None, as_json: bool) -> None:
    """Find the servos on the bus: ID, model, firmware and baud rate."""
    from gimbalctl.bus import backend_class, open_bus
    from gimbalctl.bus.port import sim_bus_config

    config = session.config()
    wanted = _id_range(ids, backend_class(config.bus.protocol).ids())
    with open_bus(sim_bus_config(config)) as bus:
        found = bus.scan(wanted, list(bauds) or None)
    if as_json:
        emit_json([asdict(f) for f in found])
        return
    if not found:
        click.echo("no servo answered")
    for f in found:
        click.echo(f"id {f.servo_id:>3}  {f.model or f'model {f.model_number}':<11}  "
                   f"firmware {f.firmware:<3}  {f.baudrate} baud")


def _latency_timer(port: str) -> tuple[str, str] | None:
    """(state, fix) of the USB-serial latency timer behind a Linux tty, if it has one."""
    from pathlib import Path

    name = Path(os.path.realpath(port)).name
    timer = Path("/sys/bus/usb-serial/devices") / name / "latency_timer"
    if not timer.exists():
        return None
    ms = int(timer.read_text().strip())
    if ms <= 1:
        return "ok", f"latency timer {ms} ms"
    return "warn", (f"latency timer {ms} ms caps the loop near {1000 // (2 * ms)} Hz; set it "
                    f"to 1: echo 1 | sudo tee {timer}")


def _check_port(config: GimbalConfig) -> tuple[str, str]:
    port = config.bus.port
    if "://" in port:
        return "ok", f"{port} (a URL: opened below)"
    if not os.path.exists(port):
        return "fail", f"{port} does not exist: is the adapter plugged in? (ls /dev/tty*)"
    if not os.access(port, os.R_OK | os.W_OK):
        return "fail", (f"{port} is not readable and writable by you: add yourself to its "
                        "group (sudo usermod -aG dialout $USER, then log in again)")
    return "ok", f"{port} exists and is accessible"


def _check_servos(bus: ServoBus, config: GimbalConfig) -> list[tuple[str, str]]:
    """Each configured servo: found at the configured baud, else where; its Return Delay."""
    results = []
    for axis in config.axes:
        sid = axis.servo.id
        found = bus.scan([sid])
        if not found:
            model = axis.servo.servo_model
            others = [b for b in model.bauds if b != config.bus.baudrate]
            elsewhere = bus.scan([sid], others)
            if elsewhere:
                results.append(("fail", f"servo {sid} ({axis.name}) answers at "
                                f"{elsewhere[0].baudrate} baud, the config says "
                                f"{config.bus.baudrate}: change bus.baudrate, or set the "
                                f"servo's baud (gimbalctl servo set-baud)"))
            else:
                results.append(("fail", f"servo {sid} ({axis.name}) does not answer at any "
                                "baud: check power, wiring and ID (gimbalctl scan)"))
            continue
        bus.attach(sid, axis.servo.model, axis.name)
        results.append(("ok", f"servo {sid} ({axis.name}) answers: "
                        f"{found[0].model or found[0].model_number}, firmware "
                        f"{found[0].firmware}"))
        delay = bus.read(sid, "Return_Delay_Time") * 2
        if delay > 0:
            results.append(("warn", f"servo {sid} waits {delay} µs before every reply: "
                            f"set Return_Delay_Time to 0 (gimbalctl servo write {sid} "
                            "Return_Delay_Time 0)"))
        else:
            results.append(("ok", f"servo {sid} replies at once (Return Delay Time 0)"))
    return results


@click.command()
@json_option
@pass_session
def doctor(session: Session, as_json: bool) -> None:
    """Check the port, the baud rate, the USB latency timer and the servos' reply delay."""
    from gimbalctl.bus import open_bus
    from gimbalctl.bus.port import sim_bus_config
    from gimbalctl.errors import GimbalError

    config = session.config()
    checks = [_check_port(config)]
    if checks[0][0] == "fail" and not as_json:  # no port to talk to: nothing was sent
        fail(checks[0][1], code=BAD_INPUT)
    if timer := _latency_timer(config.bus.port):
        checks.append(timer)
    if checks[0][0] != "fail":
        try:
            with open_bus(sim_bus_config(config)) as bus:
                checks += _check_servos(bus, config)
        except GimbalError as exc:
            checks.append(("fail", str(exc)))
    if as_json:
        emit_json([{"status": s, "message": m} for s, m in checks])
    else:
        for s, m in checks:
            click.echo(f"{s:>4}  {m}")
    if checks[0][0] == "fail":
        sys.exit(BAD_INPUT)
    if any(s == "fail" for s, _ in checks):
        fail("some checks failed (see above)", code=FAULT)


COMMANDS = (status, scan, doctor)
