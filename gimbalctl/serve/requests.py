"""The API's request bodies, checked and turned into targets, in the CLI's words.

Every check happens here, before a job reaches the loop: a bad request is a
``RequestError`` (a ValueError, answered 400) and nothing moves.  Field names are
the CLI's options without their dashes (``look_at`` for ``--look-at``), in the
CLI's units: degrees, degrees per second, seconds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from gimbalctl.euler import EulerSequence
from gimbalctl.keyframes import Keyframe
from gimbalctl.quaternion import Quaternion
from gimbalctl.targets import Euler, JointAngles

TARGETS = ("quat", "euler", "joints", "look_at")
AXES = ("pan", "tilt", "roll")
FRAMES = ("camera", "base")
JOG_FRAMES = ("operator", *FRAMES)
PATHS = ("auto", "orientation", "joint")


class RequestError(ValueError):
    """A request the API refuses (400); nothing was sent to a servo."""


Target = Quaternion | Euler | JointAngles


@dataclass(frozen=True, slots=True)
class Aim:
    """What to aim at: a target, or a point to look at (resolved against the camera)."""

    target: Target | None
    look_at: tuple[float, float, float] | None = None


@dataclass(frozen=True, slots=True)
class MoveOptions:
    """How to move: speed cap (rad/s), minimum duration (s), path; wait for it; plan only."""

    speed: float | None
    duration: float | None
    path: str | None
    wait: bool
    dry_run: bool


def body_of(data: object) -> Mapping[str, Any]:
    """The request body as a JSON object."""
    if not isinstance(data, dict):
        raise RequestError("the request body must be a JSON object")
    return data


def check_keys(body: Mapping[str, Any], known: tuple[str, ...]) -> None:
    """Refuse keys the route does not know (a typo must not be ignored)."""
    unknown = sorted(set(body) - set(known))
    if unknown:
        raise RequestError(f"unknown field {unknown[0]!r} (known: {', '.join(known)})")


def numbers(body: Mapping[str, Any], name: str, count: int) -> tuple[float, ...]:
    """``count`` finite numbers under ``name``."""
    value = body[name]
    if not isinstance(value, list) or len(value) != count:
        raise RequestError(f"{name}: needs {count} numbers, got {value!r}")
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
        raise RequestError(f"{name}: {value!r} is not {count} numbers")
    if not all(math.isfinite(v) for v in value):
        raise RequestError(f"{name}: {value!r} has a value that is not finite")
    return tuple(float(v) for v in value)


def number(body: Mapping[str, Any], name: str, *, positive: bool = False) -> float | None:
    """An optional finite number under ``name`` (greater than 0 with ``positive``)."""
    value = body.get(name)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
            value) or (positive and value <= 0):
        kind = "a positive number" if positive else "a finite number"
        raise RequestError(f"{name}: must be {kind}, got {value!r}")
    return float(value)


def flag(body: Mapping[str, Any], name: str) -> bool:
    """An optional boolean under ``name`` (default false)."""
    value = body.get(name, False)
    if not isinstance(value, bool):
        raise RequestError(f"{name}: must be true or false, got {value!r}")
    return value


def choice(body: Mapping[str, Any], name: str, choices: tuple[str, ...],
           default: str | None) -> str | None:
    """An optional string from ``choices``."""
    value = body.get(name, default)
    if value is not None and value not in choices:
        raise RequestError(f"{name}: {value!r} is not one of {', '.join(choices)}")
    return str(value) if value is not None else None


def parse_aim(body: Mapping[str, Any]) -> Aim:
    """Exactly one of quat, euler (with an optional order), joints, look_at."""
    given = [name for name in TARGETS if name in body]
    if len(given) != 1:
        raise RequestError("give exactly one of quat, euler, joints, look_at"
                         + (f" (got {', '.join(given)})" if given else ""))
    if "order" in body and "euler" not in body:
        raise RequestError("order goes with euler")
    if "quat" in body:
        w, x, y, z = numbers(body, "quat", 4)
        if w == x == y == z == 0:
            raise RequestError("quat: the zero quaternion is not an orientation")
        return Aim(Quaternion(w, x, y, z).normalized())
    if "euler" in body:
        order = body.get("order")
        if order is not None:
            if not isinstance(order, str):
                raise RequestError(f"order: must be a sequence like ZYX, got {order!r}")
            try:
                EulerSequence.parse(order)
            except ValueError as exc:
                raise RequestError(f"order: {exc}") from None
        a, b, c = numbers(body, "euler", 3)
        return Aim(Euler((a, b, c), order, degrees=True))
    if "joints" in body:
        if "path" in body:
            raise RequestError("path is for orientation targets: joints moves the joints "
                             "straight there")
        a, b, c = numbers(body, "joints", 3)
        return Aim(JointAngles((a, b, c), degrees=True))
    x, y, z = numbers(body, "look_at", 3)
    if x == y == z == 0:
        raise RequestError("look_at: the point is where the camera is")
    return Aim(None, (x, y, z))


def parse_move(body: Mapping[str, Any]) -> MoveOptions:
    """speed (°/s), duration (s), path, wait, dry_run."""
    speed = number(body, "speed", positive=True)
    return MoveOptions(None if speed is None else math.radians(speed),
                       number(body, "duration", positive=True),
                       choice(body, "path", PATHS, None), flag(body, "wait"),
                       flag(body, "dry_run"))


def parse_jog(body: Mapping[str, Any]) -> tuple[float, str | tuple[float, ...], str]:
    """(angle in rad, axis name or vector, frame) of a jog."""
    if "degrees" not in body:
        raise RequestError("degrees: missing (how far to turn)")
    degrees = number(body, "degrees")
    assert degrees is not None
    axis: str | tuple[float, ...]
    raw = body.get("axis", "pan")
    if isinstance(raw, list):
        axis = numbers(body, "axis", 3)
        if not any(axis):
            raise RequestError("axis: the axis must not be the zero vector")
    elif raw in AXES:
        axis = raw
    else:
        raise RequestError(f"axis: {raw!r} is not pan, tilt, roll or [x, y, z]")
    # As on the command line: the operator's frame for a named turn, the camera's for a vector.
    frame = choice(body, "frame", JOG_FRAMES, "camera" if isinstance(axis, tuple) else "operator")
    assert frame is not None
    return math.radians(degrees), axis, frame


def parse_rate(body: Mapping[str, Any]) -> tuple[tuple[float, float, float], str, float]:
    """(rates in rad/s about x, y, z, frame, lapse in s) of a rate command."""
    if "rate_dps" not in body:
        raise RequestError("rate_dps: missing ([x, y, z] in °/s)")
    x, y, z = numbers(body, "rate_dps", 3)
    frame = choice(body, "frame", FRAMES, "camera")
    timeout = number(body, "timeout", positive=True)
    if timeout is not None and timeout > 5:
        raise RequestError(f"timeout: a rate command lapses within 5 s, not {timeout:g}")
    assert frame is not None
    return (math.radians(x), math.radians(y), math.radians(z)), frame, timeout or 0.5


def parse_turning(body: Mapping[str, Any]) -> tuple[tuple[float, float, float] | None, str,
                                                   float | None]:
    """(how a followed target turns, rad/s or None; about which frame; its lapse, s or None)."""
    spin = None
    if "rate_dps" in body:
        x, y, z = numbers(body, "rate_dps", 3)
        spin = (math.radians(x), math.radians(y), math.radians(z))
    frame = choice(body, "frame", FRAMES, "base")
    assert frame is not None
    return spin, frame, number(body, "timeout", positive=True)


def parse_stream(body: Mapping[str, Any]) -> int | None:
    """stream: the stream a setpoint belongs to, as the answer to its first one named it
    (a whole number from 0), or None for a setpoint of its own."""
    stream = body.get("stream")
    if stream is not None and (isinstance(stream, bool) or not isinstance(stream, int)
                               or stream < 0):
        raise RequestError(f"stream: must be a whole number from 0, got {stream!r}")
    return stream


def parse_keyframes(body: Mapping[str, Any]) -> tuple[list[Keyframe], int]:
    """(keyframes, loops) of a run: each keyframe ``quat``, and ``time``, ``speed_dps``,
    ``dwell`` as in a keyframe file."""
    frames = body.get("keyframes")
    if not isinstance(frames, list) or not frames:
        raise RequestError("keyframes: needs a list of at least one keyframe")
    keyframes = []
    for i, raw in enumerate(frames, start=1):
        frame = body_of(raw)
        check_keys(frame, ("quat", "time", "speed_dps", "dwell"))
        if "quat" not in frame:
            raise RequestError(f"keyframe {i}: quat missing")
        w, x, y, z = numbers(frame, "quat", 4)
        if w == x == y == z == 0:
            raise RequestError(f"keyframe {i}: the zero quaternion is not an orientation")
        speed = number(frame, "speed_dps", positive=True)
        try:
            keyframes.append(Keyframe(Quaternion(w, x, y, z).normalized(),
                                      number(frame, "time", positive=True),
                                      None if speed is None else math.radians(speed),
                                      number(frame, "dwell") or 0.0))
        except ValueError as exc:
            raise RequestError(f"keyframe {i}: {exc}") from None
    loops = body.get("loops", 1)
    if isinstance(loops, bool) or not isinstance(loops, int) or loops < 1:
        raise RequestError(f"loops: must be a whole number from 1, got {loops!r}")
    return keyframes, loops


def parse_torque(body: Mapping[str, Any]) -> bool:
    """on: true or false."""
    value = body.get("on")
    if not isinstance(value, bool):
        raise RequestError(f"on: must be true or false, got {value!r}")
    return value
