"""The command line's value types and shared options, in one place.

Every number a user types goes through ``parse_number``: ASCII digits only (no
``1_0``, no other scripts' digits, which Python's ``float`` and ``int`` accept), finite,
and inside a range that makes sense for what it is, so an absurd value is a usage
error naming the option rather than a move.  Kept to click and the standard library:
``gimbalctl --help`` imports this.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any, TypeVar

import click

from gimbalctl.bounds import (
    MAX_ANGLE_DEG,
    MAX_BAUD,
    MAX_COORDINATE,
    MAX_DURATION_S,
    MAX_LOOPS,
    MAX_SPEED_DPS,
)

F = TypeVar("F", bound=Callable[..., Any])

_DECIMAL = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_INTEGER = re.compile(r"[+-]?[0-9]+")



def parse_number(text: str, low: float = -math.inf, high: float = math.inf) -> float:
    """A finite decimal number written in ASCII, in ``[low, high]``; ValueError says why."""
    text = text.strip()
    if not _DECIMAL.fullmatch(text):
        raise ValueError(f"{text!r} is not a number")
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not finite")
    if not low <= value <= high:
        raise ValueError(f"{text} is outside {low:g}..{high:g}")
    return value


def parse_integer(text: str, low: int, high: int) -> int:
    """A whole number written in ASCII digits, in ``[low, high]``; ValueError says why."""
    text = text.strip()
    if not _INTEGER.fullmatch(text):
        raise ValueError(f"{text!r} is not a whole number")
    value = int(text)
    if not low <= value <= high:
        raise ValueError(f"{text} is outside {low}..{high}")
    return value


class Checked(click.ParamType):  # type: ignore[type-arg]
    """A value read from the text by ``parse``; its ValueError becomes a usage error
    naming the option.  A value that is already converted (a default) passes as it is."""

    kind: type = object

    def parse(self, text: str) -> Any:
        """The value of ``text``; ValueError saying what is wrong with it."""
        raise NotImplementedError

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> Any:
        if isinstance(value, self.kind) and not isinstance(value, bool | str):
            return value
        try:
            return self.parse(str(value))
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


class Number(Checked):
    """One number in ``[low, high]``; with ``positive``, zero is refused too."""

    name = "number"
    kind = float

    def __init__(self, low: float, high: float, positive: bool = False) -> None:
        self.low, self.high, self.positive = low, high, positive

    def parse(self, text: str) -> float:
        if self.positive and parse_number(text) <= 0:
            raise ValueError(f"must be a positive number, got {text}")
        return parse_number(text, self.low, self.high)


class Integer(Checked):
    """A whole number in ``[low, high]``, ASCII digits only."""

    name = "integer"
    kind = int

    def __init__(self, low: int, high: int) -> None:
        self.low, self.high = low, high

    def parse(self, text: str) -> int:
        return parse_integer(text, self.low, self.high)


class Vector(Checked):
    """``count`` comma-separated numbers (or any of the counts ``count`` lists), each
    within ``±limit``."""

    name = "numbers"
    kind = tuple

    def __init__(self, count: int | tuple[int, ...], limit: float) -> None:
        self.counts = (count,) if isinstance(count, int) else count
        self.limit = limit

    def parse(self, text: str) -> tuple[float, ...]:
        parts = text.split(",")
        if len(parts) not in self.counts:
            counts = " or ".join(map(str, self.counts))
            raise ValueError(f"needs {counts} comma-separated numbers, got {text!r}")
        return tuple(parse_number(p, -self.limit, self.limit) for p in parts)


class ServoID(Checked):
    """A servo ID of any family; the bus protocol's own range is checked when the servo is
    identified.  The model tables load only when an ID is given, not for ``--help``."""

    name = "id"
    kind = int

    def parse(self, text: str) -> int:
        from gimbalctl.config.models import MAX_SERVO_ID

        return parse_integer(text, 0, MAX_SERVO_ID)


ANGLES = Vector(3, MAX_ANGLE_DEG)
JOINTS = Vector((2, 3), MAX_ANGLE_DEG)
"""Joint angles: three on a pan-tilt-roll gimbal, two on a pan-tilt head (the rig's own
count is checked with the rest of the target: ``motion.inputs.parse_aim``)."""
QUATERNION = Vector(4, MAX_COORDINATE)
POINT = Vector(3, MAX_COORDINATE)
ANGLE = Number(-MAX_ANGLE_DEG, MAX_ANGLE_DEG)
SPEED = Number(0.0, MAX_SPEED_DPS, positive=True)
DURATION = Number(0.0, MAX_DURATION_S, positive=True)
BAUD = Integer(1, MAX_BAUD)
LOOPS = Integer(1, MAX_LOOPS)
SERVO_ID = ServoID()
REGISTER_VALUE = Integer(-(1 << 31), (1 << 32) - 1)
"""A raw register value: the widest register is four bytes, signed or not."""


def value(kind: Checked, text: str, hint: str) -> Any:
    """``text`` converted by ``kind`` outside option parsing (an argument read by hand);
    a usage error naming ``hint`` if it does not fit."""
    try:
        return kind.convert(text, None, None)
    except click.BadParameter as exc:
        raise click.BadParameter(exc.message, param_hint=hint) from None


json_option = click.option("--json", "as_json", is_flag=True, help="Report as JSON.")
speed_option = click.option("--speed", type=SPEED, metavar="DEG/S",
                            help="Cap the camera's turning speed.")
baud_option = click.option("--baud", type=BAUD, metavar="BAUD",
                           help="Talk to the servo at this baud. Default: the config's "
                                "bus.baudrate.")
