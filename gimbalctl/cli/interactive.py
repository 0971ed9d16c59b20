"""Interactive jog from the keyboard, with a live status line.

Keys turn in the camera operator's frame, as ``gimbalctl jog`` does (see
``gimbalctl.orientation.frames``): left/right pan about the base's vertical, up/down tilt about
the camera's horizontal axis (up looks up, the horizon stays level, even with the
camera rolled), ``[``/``]`` roll about the optical axis (a pan-tilt head has no roll:
they say so); ``1``-``4`` pick the step (0.5, 1, 5, 15°), space stops, ``h`` homes,
``q`` (or Ctrl-C) quits.  Key presses queue up: the camera heads for the sum of the steps
asked for, and a step past a joint limit is refused on the spot.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import sys
import termios
import tty
from collections.abc import Iterator

import click

from gimbalctl.errors import UnreachableError
from gimbalctl.gimbal import GimbalLike
from gimbalctl.orientation.frames import turned
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.targets import HOME

STEPS = {"1": 0.5, "2": 1.0, "3": 5.0, "4": 15.0}
_ESCAPES = {b"\x1b[A": "up", b"\x1b[B": "down", b"\x1b[C": "right", b"\x1b[D": "left"}
# key -> (turn, sign) in the operator's frame, as `gimbalctl jog` turns by default:
# right-hand turns; up looks up, which is a negative tilt.
NO_ROLL = "the head cannot roll"
"""What the roll keys say on a pan-tilt head."""
_TURNS = {"left": ("pan", 1), "right": ("pan", -1), "up": ("tilt", -1), "down": ("tilt", 1),
          "[": ("roll", -1), "]": ("roll", 1)}


def parse_keys(data: bytes) -> list[str]:
    """Key names in a chunk read from the terminal (arrows as 'up', 'left' ...)."""
    keys = []
    i = 0
    while i < len(data):
        chunk = data[i:i + 3]
        if chunk in _ESCAPES:
            keys.append(_ESCAPES[chunk])
            i += 3
        else:
            keys.append(chr(data[i]))
            i += 1
    return keys


@contextlib.contextmanager
def keyboard(fd: int) -> Iterator[None]:
    """Keys one at a time, unechoed, for the life of the block."""
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        yield
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


class Keys:
    """Keys from a terminal, kept in order: none is lost between two readers."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self._queue: list[str] = []

    def pending(self, timeout: float) -> list[str]:
        """Every key pressed so far, waiting up to ``timeout`` s for the first."""
        if not self._queue:
            ready, _, _ = select.select([self.fd], [], [], timeout)
            if ready:
                self._queue += parse_keys(os.read(self.fd, 64))
        keys, self._queue = self._queue, []
        return keys

    def next(self, timeout: float) -> str | None:
        """The next key, or None if none comes within ``timeout`` s."""
        keys = self.pending(timeout)
        if not keys:
            return None
        self._queue = keys[1:] + self._queue
        return keys[0]


def interactive_jog(gimbal: GimbalLike) -> None:
    """Drive the gimbal from the keyboard until q."""
    fd = sys.stdin.fileno()
    keys = Keys(fd)
    step = 5.0
    target = gimbal.orientation
    note = ""
    with keyboard(fd):
        # Only now: keys typed before the terminal switched mode would be dropped.
        click.echo("arrows pan/tilt, " + ("" if gimbal.model.two_axis else "[ ] roll, ")
                   + "1-4 step, space stop, h home, q quit", err=True)
        try:
            gimbal.step(0.0)  # engage: torque on, servos set for streaming by this loop
            while True:
                for key in keys.pending(0.02):
                    if key == "q":
                        gimbal.stop()
                        return
                    if key in STEPS:
                        step = STEPS[key]
                    elif key == " ":
                        gimbal.stop()
                        target = gimbal.orientation
                    elif key == "h":
                        gimbal.goto(HOME, wait=False)
                        target = gimbal.model.forward((0.0, 0.0, 0.0))
                    elif key in _TURNS:
                        target, note = _stepped(gimbal, target, key, step)
                if not gimbal.moving and not target.same_rotation(gimbal.orientation, 1e-3):
                    gimbal.goto(target, wait=False)
                gimbal.step(0.02)
                _status_line(gimbal, step, note)
        except KeyboardInterrupt:
            gimbal.stop()  # Ctrl-C between two loop runs: brake here
            raise
        finally:
            click.echo("", err=True)


def _stepped(gimbal: GimbalLike, target: Quaternion, key: str,
             step: float) -> tuple[Quaternion, str]:
    """The target after one key's step, or the same target if a limit is in the way (or,
    for a roll key, on a pan-tilt head).  A head's target is where it points the optical
    axis: the camera then gets there exactly, with no roll it cannot give."""
    axis, sign = _TURNS[key]
    model = gimbal.model
    if axis == "roll" and model.two_axis:
        return target, NO_ROLL
    wanted = turned(target, sign * math.radians(step), axis)
    try:
        model.solve(wanted, gimbal.joints)
    except UnreachableError as exc:
        return target, f"limit: {exc.axis}"
    return model.pointed(wanted, gimbal.joints), ""


def _status_line(gimbal: GimbalLike, step: float, note: str) -> None:
    joints = "  ".join(f"{name} {math.degrees(v):7.2f}°"
                       for name, v in zip(gimbal.model.names,
                                          gimbal.joints[:gimbal.model.driven], strict=True))
    state = "moving" if gimbal.moving else "still "
    click.echo(f"\r{joints}  step {step:g}°  {state} {note:<{len(NO_ROLL)}}", err=True, nl=False)
