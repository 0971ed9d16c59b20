"""Setting up: config check, calibrate, and the simulator's saved state."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import click

from gimbalctl.cli.params import json_option
from gimbalctl.cli.session import Session, emit_json, fail, pass_session
from gimbalctl.cli.sim_base import sim_base

if TYPE_CHECKING:
    from gimbalctl.cli.interactive import Keys
    from gimbalctl.config.rig import GimbalConfig
    from gimbalctl.gimbal import Gimbal



def lock_words(config: GimbalConfig) -> str:
    """Where the mechanism's gimbal lock lies, from its middle axis: on a pan-tilt head,
    its keyhole, where the camera looks along the base joint's axis."""
    from gimbalctl.orientation.euler import EulerSequence

    seq = EulerSequence.parse(config.sequence)
    middle = config.axes[1].name
    at = "0° or 180°" if seq.proper else "±90°"
    if not two_axis(config):
        return f"gimbal lock when {middle} is at {at} (see gimbalctl analyze)"
    from gimbalctl.analysis.lock import lock_set

    return (f"keyhole when {middle} is at {at} ({lock_set(config.sequence).text}): "
            f"{config.axes[0].name} is undefined there (see gimbalctl analyze)")


def two_axis(config: GimbalConfig) -> bool:
    """Whether the config is a pan-tilt head: two axes, no roll to give."""
    return len(config.axes) == 2


def explain(config: GimbalConfig) -> dict[str, Any]:
    """The config in plain terms, as data."""
    from gimbalctl.orientation.euler import EulerSequence
    from gimbalctl.plain import as_dict

    return {
        "name": config.name,
        "source": config.source,
        "bus": {"protocol": config.bus.protocol, "port": config.bus.port,
                "baudrate": config.bus.baudrate, "timeout_ms": config.bus.timeout_ms,
                "retries": config.bus.retries},
        "two_axis": two_axis(config),
        "sequence": config.sequence,
        "sequence_name": EulerSequence.parse(config.sequence).name,
        "gimbal_lock": lock_words(config),
        "axes": [{"name": a.name, "axis": a.axis, "servo_id": a.servo.id,
                  "model": a.servo.model, "min_deg": a.min_deg, "max_deg": a.max_deg,
                  "zero_ticks": a.zero_ticks, "direction": a.direction,
                  "max_speed_dps": a.max_speed_dps, "max_accel_dps2": a.max_accel_dps2,
                  "max_jerk_dps3": a.max_jerk_dps3,
                  "multi_turn": a.needs_multi_turn} for a in config.axes],
        # every table as the config holds it, its defaults filled in
        "control": as_dict(config.control),
        "analysis": as_dict(config.analysis),
        "mavlink": as_dict(config.mavlink),
    }


@click.group("config")
def config_group() -> None:
    """Check and explain gimbal configs."""


@config_group.command("check")
@click.argument("file", type=click.Path(dir_okay=False))
@json_option
def config_check(file: str, as_json: bool) -> None:
    """Validate FILE and explain what it describes."""
    from gimbalctl.config.rig import load_config

    info = explain(load_config(file))
    if as_json:
        emit_json(info)
        return
    bus = info["bus"]
    click.echo(f"{file}: ok — {info['name']}")
    click.echo(f"bus     {bus['protocol']} on {bus['port']} at {bus['baudrate']} baud")
    names = " and ".join(a["name"] for a in info["axes"])
    if info["two_axis"]:
        click.echo(f"head    two axes, {names}: points the optical axis, cannot roll "
                   "the camera (reported as roll_residual_deg)")
    click.echo(f"order   {info['sequence']}: {info['sequence_name']}, base to camera"
               + (" (its x: the roll about the optical axis, free)" if info["two_axis"]
                  else ""))
    click.echo(f"lock    {info['gimbal_lock']}")
    for a in info["axes"]:
        turns = ", multi-turn" if a["multi_turn"] else ""
        click.echo(f"axis    {a['name']:<6} about {a['axis']}  servo {a['servo_id']} "
                   f"{a['model']}  {a['min_deg']:g}..{a['max_deg']:g}°  zero at "
                   f"{a['zero_ticks']} ticks{turns}  {a['max_speed_dps']:g}°/s, "
                   f"{a['max_accel_dps2']:g}°/s²"
                   + (f", {a['max_jerk_dps3']:g}°/s³" if a["max_jerk_dps3"] else ""))
    click.echo("control " + ", ".join(f"{k} {v}" for k, v in info["control"].items()))
    region = info["analysis"]["region"]
    click.echo(f"analyze {region or 'no working region (analyze --region gives one)'}")
    mavlink = info["mavlink"]
    click.echo("mavlink " + (f"on {mavlink['connection']} as system {mavlink['system_id']}, "
                             f"component {mavlink['component_id']}, status at "
                             f"{mavlink['status_hz']:g} Hz" if mavlink["connection"]
                             else "off (serve --mavlink CONN turns it on)"))


def _sim_name(session: Session, name: str | None) -> str:
    """NAME as given, else the name of the config's sim:// port (the simulator checks it)."""
    if name is not None:
        return name
    port = session.config().bus.port
    scheme, sep, rest = port.partition("://")
    if not sep or scheme != "sim":
        fail(f"the port {port} is not the simulator (sim://NAME)")
    return rest.partition("?")[0]


def _firmware_sim(session: Session, name: str | None, command: str, *flags: str) -> str:
    """Run ``python -m firmware_sim COMMAND FLAGS -- NAME`` (NAME as ``_sim_name`` gives it)
    isolated (``-I``: no module from the working directory or PYTHONPATH can stand in for
    it); its output, or its error as ours."""
    import subprocess

    args = [command, *flags, "--", _sim_name(session, name)]
    done = subprocess.run([sys.executable, "-I", "-m", "firmware_sim", *args],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        message = done.stderr.strip().splitlines()[-1:] or ["the simulator failed"]
        fail(message[0].removeprefix("firmware_sim: "), code=done.returncode)
    return done.stdout.rstrip("\n")


sim_name_argument = click.argument("name", required=False)


@click.group("sim")
def sim_group() -> None:
    """The built-in simulator's saved state (servos keep it between commands).

    NAME is the bus of sim://NAME; without it, the config's port (--port) names it.
    """


@sim_group.command("reset")
@sim_name_argument
@click.option("--forget", is_flag=True,
              help="Delete the saved state instead: the next command builds the servos anew.")
@json_option
@pass_session
def sim_reset(session: Session, name: str | None, forget: bool, as_json: bool) -> None:
    """Power-cycle the simulated servos: RAM settings back to their defaults (torque off),
    EEPROM settings and positions kept, as switching a real gimbal off and on."""
    said = _firmware_sim(session, name, "reset", *(["--forget"] if forget else []))
    if as_json:
        emit_json({"reset": said})
    else:
        click.echo(said)


sim_group.add_command(sim_base)


@sim_group.command("status")
@sim_name_argument
@json_option
@pass_session
def sim_status(session: Session, name: str | None, as_json: bool) -> None:
    """What the simulator has saved: its servos, their positions."""
    click.echo(_firmware_sim(session, name, "status", *(["--json"] if as_json else [])))


def _mark(gimbal: Gimbal, keys: Keys, index: int, prompt: str) -> float:
    """Jog one joint with the keys until Enter; its angle in degrees then."""
    from gimbalctl.cli.interactive import STEPS
    from gimbalctl.errors import ServoFaultError
    from gimbalctl.mechanism.calibration import nudged
    from gimbalctl.orientation.targets import JointAngles

    click.echo(f"{prompt}: left/right move, 1-4 step, Enter marks, q aborts", err=True)
    step = 1.0
    note = ""
    while True:
        key = keys.next(0.05)
        if key in ("\r", "\n"):
            click.echo("", err=True)
            return math.degrees(gimbal.joints[index])
        if key == "q":
            raise click.Abort()
        if key in STEPS:
            step = STEPS[key]
        elif key in ("left", "right"):
            goal = nudged(gimbal.joints[:gimbal.model.driven], gimbal.model.joints[index],
                          index, step if key == "right" else -step)
            try:
                gimbal.goto(JointAngles(goal, degrees=True))
                note = ""
            except ServoFaultError as exc:
                if not any("limit" in bit for bit in exc.bits):
                    raise
                # The servo's own position limits stop it: stay, and say so.
                note = "at the servo's own limit (widen Min/Max_Position_Limit to go on)"
        click.echo(f"\r{gimbal.model.names[index]} {math.degrees(gimbal.joints[index]):8.2f}°"
                   f"  step {step:g}°  {note}   ", err=True, nl=False)


@click.command()
@click.option("--output", "output", type=click.Path(dir_okay=False), required=True,
              help="Config file to write (may be the one you read).")
@click.option("--zero-here", is_flag=True,
              help="Mark where the joints are now as their zero, keep the limits' span, "
                   "and ask nothing.")
@json_option
@pass_session
def calibrate(session: Session, output: str, zero_here: bool, as_json: bool) -> None:
    """Find each joint's mechanical zero and limits, and write them to --output.

    Interactive: for each axis, jog it to its zero, then to its lower and upper
    limit, pressing Enter at each.  While calibrating, an axis may move over
    its servo's whole range, slowly: watch the mechanism.
    """
    from gimbalctl.config.edit import source_text, with_axes
    from gimbalctl.gimbal import Gimbal
    from gimbalctl.mechanism.calibration import calibrated, full_range

    config = session.config()
    text = source_text(config)  # the user's file, comments and all, is what gets rewritten
    if not zero_here and not sys.stdin.isatty():
        raise click.UsageError("calibrate asks questions: run it in a terminal, or use "
                               "--zero-here")
    axes = list(config.axes)
    if zero_here:
        with session.open_gimbal() as gimbal:
            here = [math.degrees(v) for v in gimbal.joints[:gimbal.model.driven]]
        axes = [calibrated(a, z, a.min_deg + z, a.max_deg + z) for a, z in zip(axes, here,
                                                                                 strict=True)]
    else:
        wide = replace(config, axes=tuple(replace(full_range(a), max_speed_dps=min(
            a.max_speed_dps, 30.0)) for a in axes))
        from gimbalctl.cli.interactive import Keys, keyboard

        fd = sys.stdin.fileno()
        keys = Keys(fd)
        with Gimbal.open(wide) as gimbal, keyboard(fd):
            try:
                for n, axis in enumerate(axes):
                    zero = _mark(gimbal, keys, n, f"{axis.name}: jog to its mechanical zero")
                    low = _mark(gimbal, keys, n, f"{axis.name}: jog to its lower limit")
                    high = _mark(gimbal, keys, n, f"{axis.name}: jog to its upper limit")
                    axes[n] = calibrated(axis, zero, low, high)
            except KeyboardInterrupt:
                gimbal.stop()  # Ctrl-C while waiting for a key: brake here
                raise
    result = replace(config, axes=tuple(axes))
    with open(output, "w", encoding="utf-8") as file:
        file.write(with_axes(text, result))
    if as_json:
        emit_json({"output": output, "axes": [
            {"name": a.name, "zero_ticks": a.zero_ticks, "min_deg": a.min_deg,
             "max_deg": a.max_deg} for a in axes]})
        return
    for a in axes:
        click.echo(f"{a.name}: zero at {a.zero_ticks} ticks, limits {a.min_deg:g}..{a.max_deg:g}°")
    click.echo(f"written to {output}")


COMMANDS = (config_group, sim_group, calibrate)
