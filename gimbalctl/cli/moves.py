"""Commands that move the gimbal: goto, jog, home, stop, torque, stabilise, run."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import click

from gimbalctl.cli.params import (
    ANGLE,
    ANGLES,
    DURATION,
    JOINTS,
    LOOPS,
    POINT,
    QUATERNION,
    json_option,
    speed_option,
    value,
)
from gimbalctl.cli.session import Session, emit_json, fail, pass_session, progress_bar
from gimbalctl.config.rig import PATHS
from gimbalctl.orientation.frames import JOG_FRAMES
from gimbalctl.plain import degrees_by_name
from gimbalctl.records import plan_record, where_record

if TYPE_CHECKING:
    from gimbalctl.gimbal import GimbalLike
    from gimbalctl.motion.trajectory import Plan
    from gimbalctl.orientation.targets import JointAngles

record_option = click.option(
    "--record", metavar="FILE", type=click.Path(dir_okay=False),
    help="Write telemetry, a row per control cycle (.csv, else JSON lines): time, target "
         "orientation, and per axis by name the goal, measured angle and speed, servo load "
         "and temperature; orientation error (a pan-tilt head's: its pointing error) and "
         "distance to gimbal lock (a head's keyhole). Draw it with gimbalctl plot FILE.")


def planned(gimbal: GimbalLike, plan: Plan) -> dict[str, Any]:
    """The plan as data: path, duration, peak joint rates, final goal."""
    return plan_record(gimbal.model.names, plan)


def run_move(session: Session, as_json: bool, wait: bool,
             make: Callable[[GimbalLike], Plan], record: str | None = None) -> None:
    """Open the gimbal, plan with ``make``, say the plan, carry it out, report.

    The plan (how long, how fast each joint turns) is printed before anything
    moves; a target out of reach stops here with nothing sent.
    """
    with session.open_gimbal() as gimbal:
        plan = make(gimbal)
        if record:
            gimbal.record(record)
        info = planned(gimbal, plan)
        if not as_json:
            rates = ", ".join(f"{n} {v:.0f}" for n, v in info["peak_rates_dps"].items())
            click.echo(f"planned: {plan.duration:.2f} s on the {plan.mode} path "
                       f"(peak °/s: {rates})")
            if note := residual_note(info):
                click.echo(note)
        if not wait:
            gimbal.goto(plan, wait=False)
            if as_json:
                emit_json({"planned": info, "waited": False})
            else:
                click.echo("sent: the servos carry the move out on their own")
            return
        show, done = progress_bar(not as_json and sys.stdout.isatty())
        try:
            gimbal.goto(plan, progress=show)
        finally:
            done()
        if as_json:
            emit_json({"planned": info, "waited": True,
                       **where_record(gimbal.model, gimbal.joints)})
        else:
            click.echo("done: " + "  ".join(
                f"{n} {v:.2f}°"
                for n, v in degrees_by_name(gimbal.model.names, gimbal.joints).items()))


def residual_note(info: dict[str, Any]) -> str | None:
    """The line that says a plan's roll residual (a pan-tilt head's), when there is one
    to say (``info`` is a plan record)."""
    residual = info.get("roll_residual_deg", 0.0)
    if abs(residual) < 0.05:  # 0.0 as shown
        return None
    return f"roll residual {residual:.1f}°: a pan-tilt head cannot roll the camera"


@click.command()
@click.option("--quat", type=QUATERNION, metavar="W,X,Y,Z",
              help="Target orientation as a quaternion.")
@click.option("--euler", type=ANGLES, metavar="A,B,C",
              help="Target as Euler angles (degrees) in --order (three on any rig: a "
                   "pan-tilt head points the optical axis and reports the roll it cannot "
                   "give).")
@click.option("--order", metavar="SEQ",
              help="Euler sequence for --euler: ZYX, zyx, ZXY, ZYZ ... (UPPERCASE intrinsic, "
                   "lowercase extrinsic). Default: the mechanism's own axis order.")
@click.option("--joints", type=JOINTS, metavar="A,B[,C]",
              help="Joint angles (degrees), base to camera: one per joint (two on a "
                   "pan-tilt head).")
@click.option("--look-at", "look_at", type=POINT, metavar="X,Y,Z",
              help="Point the camera at a point (base frame: x forward, y left, z up).")
@speed_option
@click.option("--duration", type=DURATION, metavar="S", help="Take this long (at least).")
@click.option("--path", type=click.Choice(PATHS),
              help="Turn about a fixed axis (orientation), move the joints together "
                   "(joint), or whichever is faster (auto, the default).")
@click.option("--no-wait", is_flag=True,
              help="Hand the move to the servos and return at once.")
@record_option
@json_option
@pass_session
def goto(session: Session, quat: tuple[float, ...] | None, euler: tuple[float, ...] | None,
         order: str | None, joints: tuple[float, ...] | None,
         look_at: tuple[float, ...] | None, speed: float | None,
         duration: float | None, path: str | None, no_wait: bool, record: str | None,
         as_json: bool) -> None:
    """Move the camera to an orientation, joint angles or a point to look at."""
    from gimbalctl.orientation.euler import EulerSequence
    from gimbalctl.orientation.quaternion import Quaternion
    from gimbalctl.orientation.targets import Euler, LookAt

    given = [name for name, value in (("--quat", quat), ("--euler", euler),
                                      ("--joints", joints), ("--look-at", look_at))
             if value is not None]
    if len(given) != 1:
        raise click.UsageError("give exactly one of --quat, --euler, --joints, --look-at"
                               + (f" (got {', '.join(given)})" if given else ""))
    if order is not None and euler is None:
        raise click.UsageError("--order goes with --euler")
    target: Any = None
    if quat is not None:
        if math.hypot(*quat) < 1e-9:
            raise click.BadParameter("the zero quaternion is not an orientation",
                                     param_hint="--quat")
        target = Quaternion(*quat).normalized()
    elif euler is not None:
        if order is not None:
            try:
                EulerSequence.parse(order)
            except ValueError as exc:
                raise click.BadParameter(str(exc), param_hint="--order") from None
        a, b, c = euler
        target = Euler((a, b, c), order, degrees=True)
    elif joints is not None:
        if path is not None:
            raise click.UsageError("--path is for orientation targets: --joints moves the "
                                   "joints straight there")
        target = joint_target(joints, len(session.config().axes))
    else:
        assert look_at is not None
        if math.hypot(*look_at) < 1e-6:
            raise click.BadParameter("the point is where the camera is", param_hint="--look-at")
        x, y, z = look_at
        target = LookAt((x, y, z))  # the horizon level, or on a head its pointing alone
    rad_speed = None if speed is None else math.radians(speed)
    run_move(session, as_json, not no_wait,
             lambda g: g.plan(target, speed=rad_speed, duration=duration, path=path), record)


def joint_target(joints: tuple[float, ...], axes: int) -> JointAngles:
    """``--joints`` as a target, checked as every joint target is (``parse_aim``): one
    angle per joint of a rig with ``axes`` of them; a usage error naming the option."""
    from gimbalctl.motion.inputs import InputError, parse_aim
    from gimbalctl.orientation.targets import JointAngles

    try:
        aim = parse_aim({"joints": list(joints)}, axes)
    except InputError as exc:
        raise click.BadParameter(exc.reason, param_hint="--joints") from None
    assert isinstance(aim.target, JointAngles)
    return aim.target


@click.command(context_settings={"ignore_unknown_options": True})
@click.argument("words", nargs=-1, metavar="[AXIS] [DEGREES]")
@click.option("--axis", "vector", type=POINT, metavar="X,Y,Z", help="Turn about this axis instead.")
@click.option("--frame", type=click.Choice(JOG_FRAMES),
              help="Whose axes: the camera operator's (the default for pan, tilt and roll: "
                   "the horizon stays level), the camera's own (the default for --axis), "
                   "or the base's.")
@speed_option
@record_option
@json_option
@pass_session
def jog(session: Session, words: tuple[str, ...], vector: tuple[float, ...] | None,
        frame: str | None,
        speed: float | None, record: str | None, as_json: bool) -> None:
    """Turn the camera by DEGREES about pan, tilt or roll (or --axis X,Y,Z).

    \b
    pan   turns about the vertical: positive turns left
    tilt  turns about the camera's horizontal axis: positive looks down
    roll  turns about the optical axis: positive rolls right side down
    That is the camera operator's frame (--frame operator, the default): pan and
    tilt keep the horizon level however the camera points.  --frame camera turns
    about the camera's own axes (up z, left y, ahead x: a pan of a tilted camera
    then rolls the horizon), --frame base about the base's.
    A pan-tilt head has no roll: jog roll is refused there, and a turn --axis
    points the optical axis and reports the roll it cannot give.
    With no arguments, jog is interactive: arrow keys pan and tilt, [ and ] roll,
    1-4 pick the step (0.5, 1, 5, 15°), space stops, h homes, q quits.
    """
    if not words and vector is None:
        from gimbalctl.cli.interactive import interactive_jog

        if not sys.stdin.isatty():
            raise click.UsageError("interactive jog needs a terminal; give AXIS DEGREES")
        with session.open_gimbal() as gimbal:
            interactive_jog(gimbal)
        return
    axis: Any
    if vector is not None:
        if len(words) != 1:
            raise click.UsageError("with --axis give only DEGREES")
        axis = vector
        if math.hypot(*axis) < 1e-9:
            raise click.BadParameter("the axis must not be the zero vector", param_hint="--axis")
        if frame == "operator":
            raise click.BadParameter("the operator's frame turns pan, tilt or roll: use "
                                     "camera or base with --axis", param_hint="--frame")
        amount = words[0]
    else:
        names = session.config().attitude_names()
        given = [a.name for a in session.config().axes]
        if len(words) != 2:
            raise click.UsageError(f"give AXIS ({', '.join(given[:-1])} or {given[-1]}) and "
                                   f"DEGREES, e.g. jog {given[0]} 10")
        if words[0] not in names:
            others = sorted(set(names) - set(given))
            raise click.UsageError(f"unknown axis {words[0]!r}: name one of "
                                   f"{', '.join(given)} (or {', '.join(others)})")
        axis, amount = names[words[0]], words[1]
        from gimbalctl.motion.inputs import InputError, refuse_roll

        try:
            refuse_roll(axis, tuple(given))
        except InputError as exc:
            raise click.UsageError(exc.reason) from None
    degrees = value(ANGLE, amount, "DEGREES")
    rad_speed = None if speed is None else math.radians(speed)
    chosen = frame or ("camera" if vector is not None else "operator")
    from gimbalctl.orientation.targets import Turn

    run_move(session, as_json, True,
             lambda g: g.plan(Turn(math.radians(degrees), axis, chosen), speed=rad_speed),
             record)


@click.command()
@speed_option
@json_option
@pass_session
def home(session: Session, speed: float | None, as_json: bool) -> None:
    """Move every joint to zero: the camera looks straight ahead along the base's x axis."""
    rad_speed = None if speed is None else math.radians(speed)
    from gimbalctl.orientation.targets import HOME

    run_move(session, as_json, True, lambda g: g.plan(HOME, speed=rad_speed))


@click.command()
@json_option
@pass_session
def stop(session: Session, as_json: bool) -> None:
    """Brake every joint to a standstill (for a move started with --no-wait)."""
    with session.open_gimbal() as gimbal:
        gimbal.stop()
        joints = degrees_by_name(gimbal.model.names, gimbal.joints)
    if as_json:
        emit_json({"stopped": True, "joints_deg": joints})
    else:
        click.echo("stopped")


@click.command()
@click.argument("state", type=click.Choice(["on", "off"]), metavar="STATE")
@json_option
@pass_session
def torque(session: Session, state: str, as_json: bool) -> None:
    """Switch the servos' torque on (holding where they are) or off (limp).

    STATE is on or off."""
    with session.open_gimbal() as gimbal:
        gimbal.torque(state == "on")
    if as_json:
        emit_json({"torque": state == "on"})
    else:
        click.echo(f"torque {state}")


@click.command()
@click.argument("state", type=click.Choice(["on", "off"]), metavar="[STATE]", required=False)
@click.option("--yaw", type=click.Choice(["follow", "lock"]),
              help="Yaw follows the vehicle's heading, or holds the feed's zero heading.")
@json_option
@pass_session
def stabilise(session: Session, state: str | None, yaw: str | None, as_json: bool) -> None:
    """Hold the camera in the earth frame on a moving base (through a running serve).

    STATE is on or off (left out: as it is, and say which). The serve takes the base's
    attitude from its feed: MAVLink's autopilot, POST /api/base or gimbalctl sim base
    (see README: Stabilisation)."""
    with session.open_gimbal() as gimbal:
        from gimbalctl.serve.remote import RemoteGimbal

        if not isinstance(gimbal, RemoteGimbal):
            fail("stabilise acts on a running serve, which takes the base's attitude: "
                 f"start gimbalctl --port {gimbal.config.bus.port} serve first")
        now = gimbal.stabilise(None if state is None else state == "on", yaw)
    if as_json:
        emit_json({"stabilise": now})
    else:
        click.echo(f"stabilise: {now}")


@click.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--loops", type=LOOPS, help="Play this many times "
              "(default: the file's loops, else once).")
@record_option
@json_option
@pass_session
def run(session: Session, file: str, loops: int | None, record: str | None,
        as_json: bool) -> None:
    """Play a keyframe move from a TOML file (see README: keyframe files).

    The camera first moves to the first keyframe (a planned move at its time or
    speed), then flies through them all; each keyframe is named as the camera
    heads for it, with a progress bar on a terminal.
    """
    from gimbalctl.mechanism.kinematics import GimbalModel
    from gimbalctl.motion.keyframe_file import load_keyframes

    model = GimbalModel.from_config(session.config())
    script = load_keyframes(file, model)  # checked before any servo is touched
    passes = loops or script.loops
    show, done = progress_bar(not as_json and sys.stderr.isatty())
    heading: list[tuple[int, int]] = []

    def progress(pass_number: int, keyframe: int, fraction: float) -> None:
        if not heading or heading[-1] != (pass_number, keyframe):
            heading.append((pass_number, keyframe))
            if not as_json:
                done()
                where = "to the start" if pass_number == 0 else f"pass {pass_number}/{passes}"
                click.echo(f"{where}: heading for {script.names[keyframe]} "
                           f"({keyframe + 1}/{len(script.keyframes)})")
        if show is not None:
            show(fraction)

    with session.open_gimbal() as gimbal:
        if record:
            gimbal.record(record)
        try:
            plan = gimbal.play(script.keyframes, loops=passes, progress=progress)
        finally:
            done()
        info = planned(gimbal, plan)
        if as_json:
            emit_json({"planned": info, "waited": True,
                       **where_record(gimbal.model, gimbal.joints)})
        else:
            click.echo(f"played {len(script.keyframes)} keyframes: {plan.duration:.2f} s a pass")


COMMANDS = (goto, jog, home, stop, torque, stabilise, run)
