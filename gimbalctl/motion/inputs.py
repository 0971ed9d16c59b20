"""Targets and commands as data, checked once for every way they arrive.

The serve's HTTP API and WebSocket, ``gimbalctl follow``'s JSON lines and keyframe
files read their fields here: one set of bounds (``gimbalctl.bounds``, those the
command line's options keep) and one set of words.  A bad value is an ``InputError``
(a ValueError: 400 from the API, an error message on the WebSocket, exit 2 from the
CLI) naming the field, raised before anything moves.  Field names are the CLI's
options without their dashes (``look_at`` for ``--look-at``), in the CLI's units:
degrees, degrees per second, seconds.

Limits on the data itself: a JSON text (a request body, a WebSocket message, a line of
``follow``) of at most ``MAX_TEXT_BYTES``, nested at most ``MAX_JSON_DEPTH`` deep, and
a keyframe run of at most ``MAX_KEYFRAMES`` keyframes.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from gimbalctl.bounds import (
    MAX_ANGLE_DEG,
    MAX_COORDINATE,
    MAX_DURATION_S,
    MAX_LOOPS,
    MAX_SPEED_DPS,
)
from gimbalctl.config.rig import AXIS_MODES, PATHS
from gimbalctl.motion.keyframes import Keyframe
from gimbalctl.orientation.euler import EulerSequence
from gimbalctl.orientation.frames import JOG_FRAMES, RATE_FRAMES
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.targets import Absolute, Euler, JointAngles, LookAt, Setpointable

MAX_TEXT_BYTES = 1 << 20
MAX_JSON_DEPTH = 32
MAX_KEYFRAMES = 200  # planning a pass takes some 30 ms a keyframe
MAX_TIMEOUT_S = 3600.0  # a setpoint's lapse: as the config's follow_timeout_s allows
MIN_DURATION_S = 1e-3  # a keyframe's time: shorter is no move a servo can make
MIN_SPEED_DPS = 1e-3  # a speed cap: slower would take more than a day for a turn
MAX_DELAY_S = 1.0  # a base attitude's declared delay: older is no attitude to steer by

BOUNDS = {
    "euler": MAX_ANGLE_DEG, "joints": MAX_ANGLE_DEG, "degrees": MAX_ANGLE_DEG,
    "quat": MAX_COORDINATE, "look_at": MAX_COORDINATE, "axis": MAX_COORDINATE,
    "rate": MAX_SPEED_DPS, "rate_dps": MAX_SPEED_DPS, "speed": MAX_SPEED_DPS,
    "speed_dps": MAX_SPEED_DPS, "time": MAX_DURATION_S, "dwell": MAX_DURATION_S,
    "duration": MAX_DURATION_S, "timeout": MAX_TIMEOUT_S, "delay": MAX_DELAY_S,
}
"""The largest magnitude of each numeric field: beyond it a value is a typo, not a move."""
LEAST = {"time": MIN_DURATION_S, "duration": MIN_DURATION_S, "speed": MIN_SPEED_DPS,
         "speed_dps": MIN_SPEED_DPS}
"""The smallest value of the positive fields where a tiny one makes no move (a time of
1e-300 s, a speed of 1e-300°/s)."""

TARGETS = ("quat", "euler", "joints", "look_at")
AXES = ("pan", "tilt", "roll")


class InputError(ValueError):
    """A field that is missing or wrong; nothing was sent to a servo.  ``field`` names
    it (empty for the text as a whole), ``reason`` says what is wrong."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}" if field else reason)
        self.field = field
        self.reason = reason

    def __reduce__(self) -> tuple[type[InputError], tuple[str, str]]:
        """Pickled by its field and reason (the serve's loop process sends it)."""
        return (InputError, (self.field, self.reason))


def loads(text: str | bytes) -> object:
    """A JSON text as data, within MAX_TEXT_BYTES and MAX_JSON_DEPTH; InputError if it is
    not JSON or too big."""
    if len(text) > MAX_TEXT_BYTES:
        raise InputError("", f"the text is larger than {MAX_TEXT_BYTES // 1024} KiB")
    try:
        data = json.loads(text)
    except RecursionError:
        data = None  # deeper than the parser goes: deeper than the limit too
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError("", f"not JSON ({getattr(exc, 'msg', exc)})") from None
    except ValueError:  # an integer of more digits than Python reads (4300)
        raise InputError("", "not JSON (a number has too many digits)") from None
    if data is None or _deeper_than(data, MAX_JSON_DEPTH):
        if data is None and text.strip() in ("null", b"null"):
            return None
        raise InputError("", f"the JSON is nested more than {MAX_JSON_DEPTH} deep")
    return data


def _deeper_than(data: object, depth: int) -> bool:
    """Whether ``data`` nests lists and objects more than ``depth`` deep."""
    level = [data]
    for _ in range(depth + 1):
        level = [child for item in level if isinstance(item, dict | list)
                 for child in (item.values() if isinstance(item, dict) else item)]
        if not level:
            return False
    return True


@dataclass(frozen=True, slots=True)
class Aim:
    """What to aim at: a target, or a point to look at (resolved against the camera)."""

    target: Absolute | None
    look_at: tuple[float, float, float] | None = None

    @property
    def setpoint(self) -> Setpointable:
        """What it aims at, as a move or a setpoint takes it (a LookAt for a point)."""
        if self.look_at is not None:
            return LookAt(self.look_at)
        assert self.target is not None
        return self.target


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
        raise InputError("", "the request body must be a JSON object")
    return data


def check_keys(body: Mapping[str, Any], known: tuple[str, ...]) -> None:
    """Refuse keys the route does not know (a typo must not be ignored)."""
    unknown = sorted(set(body) - set(known))
    if unknown:
        raise InputError("", f"unknown field {unknown[0]!r} (known: {', '.join(known)})")


def checked(value: object, name: str) -> float:
    """``value`` as the field ``name`` holds it: a finite number within ``BOUNDS``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(name, f"{value!r} is not a number")
    if isinstance(value, int) and abs(value) > sys.float_info.max:  # JSON has ints of any size
        raise InputError(name, f"{_shown(value)} is too large a number")
    if not math.isfinite(value):
        raise InputError(name, f"{value!r} is not finite")
    bound = BOUNDS.get(name, math.inf)
    if abs(value) > bound:
        raise InputError(name, f"{value:g} is outside ±{bound:g}")
    return float(value)


def numbers(body: Mapping[str, Any], name: str, count: int) -> tuple[float, ...]:
    """``count`` numbers under ``name``, each as ``checked``."""
    value = body[name]
    if not isinstance(value, list) or len(value) != count:
        raise InputError(name, f"needs {count} numbers, got {_shown(value)}")
    return tuple(checked(v, name) for v in value)


def number(body: Mapping[str, Any], name: str, *, positive: bool = False) -> float | None:
    """An optional number under ``name`` (as ``checked``; with ``positive``, above 0 and at
    least its ``LEAST``)."""
    raw = body.get(name)
    if raw is None:
        return None
    value = checked(raw, name)
    if positive and value <= 0:
        raise InputError(name, f"must be a positive number, got {value:g}")
    if positive and value < LEAST.get(name, 0.0):
        raise InputError(name, f"{value:g} is below the least of {LEAST[name]:g}")
    return value


def _shown(value: object) -> str:
    """``value`` for a message: its JSON, cut short if long."""
    text = json.dumps(value) if isinstance(value, list | dict | str | int | float) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def flag(body: Mapping[str, Any], name: str) -> bool:
    """An optional boolean under ``name`` (default false)."""
    value = body.get(name, False)
    if not isinstance(value, bool):
        raise InputError(name, f"must be true or false, got {value!r}")
    return value


def choice(body: Mapping[str, Any], name: str, choices: tuple[str, ...],
           default: str | None) -> str | None:
    """An optional string from ``choices`` (null: not given, as for a number)."""
    value = body.get(name)
    if value is None:
        value = default
    if value is not None and value not in choices:
        raise InputError(name, f"{value!r} is not one of {', '.join(choices)}")
    return str(value) if value is not None else None


def parse_aim(body: Mapping[str, Any], joints: int = 3) -> Aim:
    """Exactly one of quat, euler (with an optional order), joints (as many as the rig's
    ``joints``: 2 on a pan-tilt head), look_at."""
    given = [name for name in TARGETS if name in body]
    if len(given) != 1:
        raise InputError("", "give exactly one of quat, euler, joints, look_at"
                         + (f" (got {', '.join(given)})" if given else ""))
    if "order" in body and "euler" not in body:
        raise InputError("", "order goes with euler")
    if "quat" in body:
        w, x, y, z = numbers(body, "quat", 4)
        if w == x == y == z == 0:
            raise InputError("quat", "the zero quaternion is not an orientation")
        return Aim(Quaternion(w, x, y, z).normalized())
    if "euler" in body:
        order = body.get("order")
        if order is not None:
            if not isinstance(order, str):
                raise InputError("order", f"must be a sequence like ZYX, got {order!r}")
            try:
                EulerSequence.parse(order)
            except ValueError as exc:
                raise InputError("order", str(exc)) from None
        a, b, c = numbers(body, "euler", 3)
        return Aim(Euler((a, b, c), order, degrees=True))
    if "joints" in body:
        if "path" in body:
            raise InputError("", "path is for orientation targets: joints moves the joints "
                             "straight there")
        if joints == 2 and isinstance(body["joints"], list) and len(body["joints"]) == 3:
            raise InputError("joints", "a pan-tilt head takes 2 joint angles (it cannot "
                                       f"roll), got {_shown(body['joints'])}")
        return Aim(JointAngles(numbers(body, "joints", joints), degrees=True))
    x, y, z = numbers(body, "look_at", 3)
    if x == y == z == 0:
        raise InputError("look_at", "the point is where the camera is")
    return Aim(None, (x, y, z))


def parse_move(body: Mapping[str, Any]) -> MoveOptions:
    """speed (°/s), duration (s), path, wait, dry_run."""
    speed = number(body, "speed", positive=True)
    return MoveOptions(None if speed is None else math.radians(speed),
                       number(body, "duration", positive=True),
                       choice(body, "path", PATHS, None), flag(body, "wait"),
                       flag(body, "dry_run"))


def refuse_roll(axis: str | tuple[float, ...], names: tuple[str, ...]) -> None:
    """InputError for a named roll jog on a pan-tilt head (``names``: the rig's joints)."""
    if axis == "roll" and len(names) == 2:
        raise InputError("axis", f"a pan-tilt head cannot roll the camera: jog {names[0]} "
                                 f"or {names[1]} (a turn about an axis X,Y,Z reports the "
                                 "roll it cannot give)")


def parse_jog(body: Mapping[str, Any], names: tuple[str, ...] = ()
              ) -> tuple[float, str | tuple[float, ...], str]:
    """(angle in rad, axis name or vector, frame) of a jog; ``names``: the rig's joints
    (a roll refused on a pan-tilt head)."""
    degrees = number(body, "degrees")
    if degrees is None:  # absent, or null
        raise InputError("degrees", "missing (how far to turn)")
    axis: str | tuple[float, ...]
    raw = body.get("axis", "pan")
    if isinstance(raw, list):
        axis = numbers(body, "axis", 3)
        if not any(axis):
            raise InputError("axis", "the axis must not be the zero vector")
    elif raw in AXES:
        axis = raw
        refuse_roll(axis, names)
    else:
        raise InputError("axis", f"{raw!r} is not pan, tilt, roll or [x, y, z]")
    # As on the command line: the operator's frame for a named turn, the camera's for a vector.
    frame = choice(body, "frame", JOG_FRAMES, "camera" if isinstance(axis, tuple) else "operator")
    assert frame is not None
    return math.radians(degrees), axis, frame


def parse_rate(body: Mapping[str, Any]) -> tuple[tuple[float, float, float], str, float]:
    """(rates in rad/s about x, y, z, frame, lapse in s) of a rate command."""
    if "rate_dps" not in body:
        raise InputError("rate_dps", "missing ([x, y, z] in °/s)")
    x, y, z = numbers(body, "rate_dps", 3)
    frame = choice(body, "frame", RATE_FRAMES, "camera")
    timeout = number(body, "timeout", positive=True)
    if timeout is not None and timeout > 5:
        raise InputError("timeout", f"a rate command lapses within 5 s, not {timeout:g}")
    assert frame is not None
    return (math.radians(x), math.radians(y), math.radians(z)), frame, timeout or 0.5


def parse_turning(body: Mapping[str, Any], rate: str = "rate_dps",
                  frame: str | None = "base",
                  ) -> tuple[tuple[float, float, float] | None, str | None, float | None]:
    """(how a followed target turns, rad/s about the frame's axes, from the field ``rate``
    in °/s, or None; about which frame, ``frame`` if not given; its lapse, s or None)."""
    spin = None
    if rate in body:
        x, y, z = numbers(body, rate, 3)
        spin = (math.radians(x), math.radians(y), math.radians(z))
    return spin, choice(body, "frame", RATE_FRAMES, frame), number(body, "timeout", positive=True)


def parse_setpoint(line: str, joints: int = 3
                   ) -> tuple[Aim, tuple[float, float, float] | None, str | None]:
    """One line of ``gimbalctl follow``: a target as for the API's follow, with ``rate``
    (°/s) and ``frame`` optional: (the aim, its rate in rad/s or None, its frame or None).
    ``joints``: the rig's (2 on a pan-tilt head)."""
    record = body_of(loads(line))
    check_keys(record, (*TARGETS, "order", "rate", "frame"))
    aim = parse_aim(record, joints)
    spin, frame, _ = parse_turning(record, "rate", None)
    return aim, spin, frame


def parse_stream(body: Mapping[str, Any]) -> int | None:
    """stream: the stream a setpoint belongs to, as the answer to its first one named it
    (a whole number from 0), or None for a setpoint of its own."""
    stream = body.get("stream")
    if stream is not None and (isinstance(stream, bool) or not isinstance(stream, int)
                               or stream < 0):
        raise InputError("stream", f"must be a whole number from 0, got {stream!r}")
    return stream


def parse_keyframes(body: Mapping[str, Any]) -> tuple[list[Keyframe], int]:
    """(keyframes, loops) of a run: each keyframe ``quat``, and ``time``, ``speed_dps``,
    ``dwell`` as in a keyframe file."""
    frames = body.get("keyframes")
    if not isinstance(frames, list) or not frames:
        raise InputError("keyframes", "needs a list of at least one keyframe")
    if len(frames) > MAX_KEYFRAMES:
        raise InputError("keyframes", f"{len(frames)} keyframes: a run takes at most "
                                      f"{MAX_KEYFRAMES}")
    keyframes = []
    for i, raw in enumerate(frames, start=1):
        try:
            keyframes.append(_keyframe(raw))
        except InputError as exc:
            raise InputError(f"keyframe {i}" + (f" {exc.field}" if exc.field else ""),
                             exc.reason) from None
        except ValueError as exc:
            raise InputError(f"keyframe {i}", str(exc)) from None
    loops = body.get("loops", 1)
    if isinstance(loops, bool) or not isinstance(loops, int) or not 1 <= loops <= MAX_LOOPS:
        raise InputError("loops", f"must be a whole number from 1 to {MAX_LOOPS}, got "
                                  f"{_shown(loops)}")
    return keyframes, loops


def _keyframe(raw: object) -> Keyframe:
    """One keyframe of a run: quat, and time, speed_dps, dwell as in a keyframe file."""
    frame = body_of(raw)
    check_keys(frame, ("quat", "time", "speed_dps", "dwell"))
    if "quat" not in frame:
        raise InputError("", "quat missing")
    w, x, y, z = numbers(frame, "quat", 4)
    if w == x == y == z == 0:
        raise InputError("quat", "the zero quaternion is not an orientation")
    speed = number(frame, "speed_dps", positive=True)
    dwell = number(frame, "dwell") or 0.0
    if dwell < 0:
        raise InputError("dwell", f"must not be negative, got {dwell:g}")
    return Keyframe(Quaternion(w, x, y, z).normalized(), number(frame, "time", positive=True),
                    None if speed is None else math.radians(speed), dwell)


BASE_KEYS = ("quat", "rate_dps", "delay")
STABILISE_KEYS = ("on", "yaw")


def parse_base(body: Mapping[str, Any]) -> tuple[Quaternion, tuple[float, float, float] | None,
                                                 float]:
    """A sample of the base's attitude: ``quat`` [w, x, y, z] (the base in the earth frame),
    ``rate_dps`` [x, y, z] (optional: how it turns, °/s about the earth's axes) and
    ``delay`` (optional, s: how long before its arrival it was true, at most MAX_DELAY_S):
    (the attitude, its rate in rad/s or None, the delay)."""
    check_keys(body, BASE_KEYS)
    if "quat" not in body:
        raise InputError("quat", "missing (the base's attitude, [w, x, y, z])")
    w, x, y, z = numbers(body, "quat", 4)
    if w == x == y == z == 0:
        raise InputError("quat", "the zero quaternion is not an orientation")
    spin = None
    if body.get("rate_dps") is not None:
        rx, ry, rz = numbers(body, "rate_dps", 3)
        spin = (math.radians(rx), math.radians(ry), math.radians(rz))
    delay = number(body, "delay") or 0.0
    if delay < 0:
        raise InputError("delay", f"must not be negative, got {delay:g}")
    return Quaternion(w, x, y, z).normalized(), spin, delay


def parse_stabilise(body: Mapping[str, Any]) -> tuple[bool | None, str | None]:
    """``on`` (true or false) and ``yaw`` ("follow" or "lock"), each optional (None:
    as it is)."""
    check_keys(body, STABILISE_KEYS)
    on = body.get("on")
    if on is not None and not isinstance(on, bool):
        raise InputError("on", f"must be true or false, got {on!r}")
    return on, choice(body, "yaw", AXIS_MODES, None)


def parse_torque(body: Mapping[str, Any]) -> bool:
    """on: true or false."""
    value = body.get("on")
    if not isinstance(value, bool):
        raise InputError("on", f"must be true or false, got {value!r}")
    return value
