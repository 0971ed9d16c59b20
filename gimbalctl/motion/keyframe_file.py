"""Keyframe files for ``gimbalctl run``: TOML describing a camera move.

::

    loops = 1                 # optional: how many times to play it
    [[keyframe]]
    name = "wide"             # optional: what `run` calls it (default "keyframe 1" ...)
    euler = [0, -10, 0]       # degrees in the mechanism's order (or order = "ZYX" ...)
    dwell = 1.0               # seconds to stay (optional)
    [[keyframe]]
    look_at = [5.0, 2.0, -1.0]
    time = 3.0                # seconds from the previous keyframe (or speed_dps = 20)

Each keyframe gives exactly one of ``euler`` (with an optional ``order``),
``quat`` ([w, x, y, z]), ``joints`` (degrees, base to camera) or ``look_at``
(a point in the base frame).  Errors name the file and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from gimbalctl.bounds import MAX_LOOPS
from gimbalctl.config.rig import read_toml
from gimbalctl.errors import ConfigError
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.motion.inputs import LEAST, MAX_KEYFRAMES, InputError, checked
from gimbalctl.motion.keyframes import Keyframe
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.targets import look_at_orientation

_TARGETS = ("euler", "quat", "joints", "look_at")
_KEYS = {*_TARGETS, "name", "order", "time", "speed_dps", "dwell"}


@dataclass(frozen=True, slots=True)
class KeyframeScript:
    """The keyframes of a file and how often to play them."""

    keyframes: tuple[Keyframe, ...]
    loops: int
    names: tuple[str, ...] = ()
    """Each keyframe's ``name`` from the file, else ``keyframe N`` (counting from 1)."""


def load_keyframes(path: str | Path, model: GimbalModel) -> KeyframeScript:
    """Read and check a keyframe file; orientations are resolved with ``model``."""
    source = str(path)
    data = read_toml(path, "keyframe file")
    unknown = set(data) - {"loops", "keyframe"}
    if unknown:
        raise ConfigError(f"{source}: unknown key {sorted(unknown)[0]!r} "
                          "(expected loops and [[keyframe]] tables)")
    loops = data.get("loops", 1)
    if not isinstance(loops, int) or isinstance(loops, bool) or not 1 <= loops <= MAX_LOOPS:
        raise ConfigError(f"{source}: loops: must be a whole number from 1 to {MAX_LOOPS}")
    frames = data.get("keyframe")
    if not isinstance(frames, list) or not frames:
        raise ConfigError(f"{source}: keyframe: give at least one [[keyframe]] table")
    if len(frames) > MAX_KEYFRAMES:
        raise ConfigError(f"{source}: keyframe: {len(frames)} keyframes, a run takes at most "
                          f"{MAX_KEYFRAMES}")
    keyframes: list[Keyframe] = []
    names: list[str] = []
    for n, table in enumerate(frames):
        where = f"{source}: keyframe[{n}]"
        previous = keyframes[-1].orientation if keyframes else model.forward((0.0, 0.0, 0.0))
        keyframes.append(_keyframe(table, where, model, previous))
        name = table.get("name", f"keyframe {n + 1}")
        if not isinstance(name, str) or not name.strip() or not name.isprintable():
            raise ConfigError(f"{where}.name: must be a line of text, not {name!r}")
        names.append(name.strip())
    return KeyframeScript(tuple(keyframes), loops, tuple(names))


def _checked(value: object, key: str, where: str) -> float:
    """A finite number within the key's bound (see gimbalctl.motion.inputs)."""
    try:
        return checked(value, key)
    except InputError as exc:
        raise ConfigError(f"{where}.{key}: {exc.reason}") from None


def _number(table: dict[str, object], key: str, where: str) -> float | None:
    value = table.get(key)
    if value is None:
        return None
    number = _checked(value, key, where)
    least = LEAST.get(key)
    if least is not None and number < least:
        raise ConfigError(f"{where}.{key}: {number:g} is below the least of {least:g}")
    return number


def _numbers(table: dict[str, object], key: str, count: int, where: str) -> list[float]:
    value = table[key]
    if not isinstance(value, list) or len(value) != count:
        raise ConfigError(f"{where}.{key}: must be a list of {count} numbers"
                          + (" (a pan-tilt head has two joints)" if key == "joints"
                             and count == 2 else ""))
    return [_checked(v, key, where) for v in value]


def _keyframe(table: object, where: str, model: GimbalModel, previous: Quaternion) -> Keyframe:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: must be a table")
    unknown = set(table) - _KEYS
    if unknown:
        raise ConfigError(f"{where}: unknown key {sorted(unknown)[0]!r}")
    given = [k for k in _TARGETS if k in table]
    if len(given) != 1:
        raise ConfigError(f"{where}: give exactly one of {', '.join(_TARGETS)}")
    kind = given[0]
    if "order" in table and kind != "euler":
        raise ConfigError(f"{where}.order: goes with euler")
    try:
        if kind == "euler":
            order = table.get("order", model.sequence.text)
            if not isinstance(order, str):
                raise ConfigError(f"{where}.order: must be a sequence like 'ZYX'")
            q = Quaternion.from_euler(order, _numbers(table, "euler", 3, where), degrees=True)
        elif kind == "quat":
            q = Quaternion(*_numbers(table, "quat", 4, where)).normalized()
        elif kind == "joints":
            q = model.forward(model.goal_of(
                [math.radians(v) for v in _numbers(table, "joints", model.driven, where)]))
        else:  # (on a head: the direction alone, with no roll residual)
            q = model.pointed(look_at_orientation(_numbers(table, "look_at", 3, where),
                                                  previous), None)
        return Keyframe(q, time=_number(table, "time", where),
                        speed=_radians(_number(table, "speed_dps", where)),
                        dwell=_number(table, "dwell", where) or 0.0)
    except ConfigError:
        raise
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _radians(degrees: float | None) -> float | None:
    return None if degrees is None else math.radians(degrees)
