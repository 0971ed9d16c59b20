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

from gimbalctl.bounds import MAX_ANGLE_DEG, MAX_BAUD, MAX_COORDINATE, MAX_DURATION_S, MAX_SPEED_DPS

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


class Number(click.ParamType):  # type: ignore[type-arg]
    """One number in ``[low, high]``; with ``positive``, zero is refused too."""

    name = "number"

    def __init__(self, low: float, high: float, positive: bool = False) -> None:
        self.low, self.high, self.positive = low, high, positive

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> float:
        if isinstance(value, float):
            return value
        try:
            number = parse_number(str(value))
            if self.positive and number <= 0:
                raise ValueError(f"must be a positive number, got {value}")
            return parse_number(str(value), self.low, self.high)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


class Integer(click.ParamType):  # type: ignore[type-arg]
    """A whole number in ``[low, high]``, ASCII digits only."""

    name = "integer"

    def __init__(self, low: int, high: int) -> None:
        self.low, self.high = low, high

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        try:
            return parse_integer(str(value), self.low, self.high)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


class Vector(click.ParamType):  # type: ignore[type-arg]
    """``count`` comma-separated numbers, each within ``±limit``."""

    name = "numbers"

    def __init__(self, count: int, limit: float) -> None:
        self.count, self.limit = count, limit

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> tuple[float, ...]:
        if isinstance(value, tuple):
            return value
        parts = str(value).split(",")
        if len(parts) != self.count:
            self.fail(f"needs {self.count} comma-separated numbers, got {value!r}", param, ctx)
        try:
            return tuple(parse_number(p, -self.limit, self.limit) for p in parts)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


class ServoID(click.ParamType):  # type: ignore[type-arg]
    """A servo ID of any family; the bus protocol's own range is checked when the servo is
    identified.  The model tables load only when an ID is given, not for ``--help``."""

    name = "id"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> int:
        from gimbalctl.models import MAX_SERVO_ID

        return int(Integer(0, MAX_SERVO_ID).convert(value, param, ctx))


ANGLES = Vector(3, MAX_ANGLE_DEG)
QUATERNION = Vector(4, MAX_COORDINATE)
POINT = Vector(3, MAX_COORDINATE)
ANGLE = Number(-MAX_ANGLE_DEG, MAX_ANGLE_DEG)
SPEED = Number(0.0, MAX_SPEED_DPS, positive=True)
DURATION = Number(0.0, MAX_DURATION_S, positive=True)
BAUD = Integer(1, MAX_BAUD)
SERVO_ID = ServoID()
REGISTER_VALUE = Integer(-(1 << 31), (1 << 32) - 1)
"""A raw register value: the widest register is four bytes, signed or not."""


def value(kind: Number, text: str, hint: str) -> Any:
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
