"""``gimbalctl follow``: track setpoints streamed as JSON lines on stdin.

Any tracker, joystick bridge or autopilot script can pipe into it, one line
per setpoint::

    {"quat": [w, x, y, z]}
    {"euler": [pan, tilt, roll], "order": "ZYX"}     (degrees; order optional)
    {"joints": [pan, tilt, roll]}                    (degrees; [pan, tilt] on a head)
    {"look_at": [x, y, z]}
    ... with an optional "rate": [x, y, z] (deg/s, how the target turns)

The control loop tracks the latest setpoint; one that is not renewed within
the timeout lapses and the gimbal slows to a stop and holds.  At the end of
input the last setpoint is followed until it lapses.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import IO, TYPE_CHECKING

import click

from gimbalctl.cli.params import DURATION
from gimbalctl.cli.session import Session, fail, pass_session
from gimbalctl.errors import StreamStoppedError
from gimbalctl.orientation.frames import RATE_FRAMES
from gimbalctl.records import where_record

if TYPE_CHECKING:
    from gimbalctl.gimbal import GimbalLike
    from gimbalctl.orientation.targets import Setpointable


def parse_setpoint(line: str, joints: int = 3,
                   ) -> tuple[Setpointable, tuple[float, float, float] | None, str | None]:
    """One JSON line as (target, rate in rad/s or None, frame or None) for a rig of
    ``joints`` joints (2 on a pan-tilt head); ValueError naming what is wrong (the API's
    words: see ``gimbalctl.motion.inputs``)."""
    from gimbalctl.motion.inputs import parse_setpoint as parse

    aim, rate, frame = parse(line, joints)
    return aim.setpoint, rate, frame


@dataclass
class _Reader:
    """Reads setpoints from a stream in a thread and hands each to the gimbal."""

    gimbal: GimbalLike
    stream: IO[str]
    frame: str
    timeout: float
    error: str | None = None
    stopped: bool = False  # a stop (another command, through a serve) ended the stream
    count: int = 0
    done: threading.Event = field(default_factory=threading.Event)

    def run(self) -> None:
        try:
            for number, line in enumerate(self.stream, start=1):
                if not line.strip():
                    continue
                try:
                    target, rate, frame = parse_setpoint(line, self.gimbal.model.driven)
                    self.gimbal.follow(target, rate, frame or self.frame, timeout=self.timeout)
                except ValueError as exc:
                    self.error = f"stdin line {number}: {exc}"
                    return
                except StreamStoppedError:
                    self.stopped = True
                    return
                self.count += 1
        finally:
            self.done.set()


@click.command()
@click.option("--frame", type=click.Choice(RATE_FRAMES), default="base",
              show_default=True, help="Whose axes a setpoint's \"rate\" turns about.")
@click.option("--timeout", type=DURATION, metavar="S",
              help="A setpoint not renewed within S seconds lapses and the gimbal holds "
                   "(default: the config's control.follow_timeout_s, 1 s).")
@click.option("--json", "as_json", is_flag=True,
              help="Write a status line (JSON) to stdout every --status-every seconds.")
@click.option("--status-every", type=DURATION, default=0.1, show_default=True, metavar="S",
              help="Seconds between status lines with --json.")
@pass_session
def follow(session: Session, frame: str, timeout: float | None, as_json: bool,
           status_every: float) -> None:
    """Track setpoints streamed as JSON lines on stdin.

    \b
    One setpoint per line:
      {"quat": [w, x, y, z]}
      {"euler": [pan, tilt, roll]}          degrees, the mechanism's order
      {"euler": [...], "order": "zyx"}      or any sequence (as goto --order)
      {"joints": [pan, tilt, roll]}         degrees ([pan, tilt] on a pan-tilt head)
      {"look_at": [x, y, z]}                a point, base frame
    Optional: "rate": [x, y, z] in deg/s, how the target turns (the loop leads
    instead of lagging), about the --frame axes ("frame" per line overrides).
    The latest setpoint is tracked with every joint inside its limits; one not
    renewed within --timeout lapses and the gimbal slows to a stop. At the end
    of input the last setpoint is followed until it lapses. A pan-tilt head
    points the optical axis; its --json lines say the roll it cannot give
    (roll_residual_deg). A bad line stops
    the gimbal and exits 2 naming the line. Through a serve, a stop from any
    client ends the stream: follow exits 0 then, and the gimbal stays stopped
    until a new follow (or another command) starts.
    """
    with session.open_gimbal() as gimbal:
        lapse = gimbal.config.control.follow_timeout_s if timeout is None else timeout
        reader = _Reader(gimbal, sys.stdin, frame, lapse)
        threading.Thread(target=reader.run, name="setpoints", daemon=True).start()
        gimbal.step(0.0)  # engage: torque on, servos set for streaming
        while not (reader.done.is_set() and not gimbal.following):
            if reader.error is not None:
                gimbal.stop()
                fail(reader.error)
            gimbal.step(status_every)
            if as_json:
                _status_line(gimbal)
        if reader.error is not None:
            gimbal.stop()
            fail(reader.error)
        if not reader.stopped:  # (else it is stopped already)
            gimbal.stop()
    if not as_json:
        click.echo(f"followed {reader.count} setpoint{'' if reader.count == 1 else 's'}"
                   + ("; then a stop ended the stream" if reader.stopped else ""))


def _status_line(gimbal: GimbalLike) -> None:
    """One JSON line: when (the host's monotonic clock, which every process on it shares),
    the camera orientation, the joints (and a head's roll residual), the error to the
    setpoint."""
    error = gimbal.tracking_error
    click.echo(json.dumps({
        "t": round(time.monotonic(), 4),
        "following": gimbal.following,
        **where_record(gimbal.model, gimbal.joints),
        "error_deg": None if error is None else round(math.degrees(error), 4),
    }))
    sys.stdout.flush()


COMMANDS = (follow,)
