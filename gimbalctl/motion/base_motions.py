"""Moving bases to try stabilising on: a wobble, a banked turn, a step.

A vehicle's attitude as a function of time (seconds from the start), in the earth frame
(z up): roll and pitch each a bank plus a sine wobble plus a step at a moment, yaw
turning at a steady rate.  ``gimbalctl sim base`` feeds one to a running serve, the
stabilisation tests and ``bench/bench_stabilise.py`` fly the gimbal on them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from gimbalctl.orientation.quaternion import Quaternion

TILTS = ("roll", "pitch")


@dataclass(frozen=True, slots=True)
class Tilt:
    """One axis's motion, degrees: ``bank`` held, ± ``wobble`` at ``hz``, and ``step`` added
    from ``step_at`` s on."""

    bank: float = 0.0
    wobble: float = 0.0
    hz: float = 1.0
    step: float = 0.0
    step_at: float = 0.0

    def at(self, t: float) -> float:
        """The angle (rad) at ``t``."""
        angle = self.bank + self.wobble * math.sin(2.0 * math.pi * self.hz * t)
        return math.radians(angle + (self.step if t >= self.step_at else 0.0))


@dataclass(frozen=True, slots=True)
class BaseMotion:
    """A base's attitude over time: ``roll`` and ``pitch`` (REP-103: pitch + tips the nose
    down) and yaw turning at ``turn_dps`` (+ to the left) from ``heading_deg``."""

    roll: Tilt = field(default_factory=Tilt)
    pitch: Tilt = field(default_factory=Tilt)
    turn_dps: float = 0.0
    heading_deg: float = 0.0

    def at(self, t: float) -> Quaternion:
        """The base's attitude in the earth frame at ``t``."""
        yaw = math.radians(self.heading_deg + self.turn_dps * t)
        return Quaternion.from_euler("ZYX", (yaw, self.pitch.at(t), self.roll.at(t)))


def wobble(roll_deg: float = 0.0, pitch_deg: float = 0.0, hz: float = 1.0,
           turn_dps: float = 0.0) -> BaseMotion:
    """Roll and pitch ±``roll_deg`` and ±``pitch_deg`` at ``hz``, turning at ``turn_dps``."""
    return BaseMotion(Tilt(wobble=roll_deg, hz=hz), Tilt(wobble=pitch_deg, hz=hz), turn_dps)


def banked(roll_deg: float, turn_dps: float = 0.0) -> BaseMotion:
    """Banked ``roll_deg``, turning at ``turn_dps`` (a banked turn)."""
    return BaseMotion(Tilt(bank=roll_deg), turn_dps=turn_dps)


MAX_TILT_DEG = 90.0  # a bank, wobble or step beyond this is no vehicle's attitude
MAX_HZ = 20.0


def _number(text: str, what: str, low: float, high: float) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{what}: {text!r} is not a number") from None
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"{what}: {text} is outside {low:g}..{high:g}")
    return value


def _axis(spec: str, what: str) -> tuple[str, str]:
    axis, sep, rest = spec.partition("=")
    if not sep or axis not in TILTS:
        raise ValueError(f"{what} {spec!r}: give roll=... or pitch=...")
    return axis, rest


def parse_motion(wobbles: Sequence[str] = (), banks: Sequence[str] = (),
                 steps: Sequence[str] = (), turn_dps: float = 0.0) -> BaseMotion:
    """A motion from the command line's words: wobbles ``roll=DEG,HZ``, banks ``roll=DEG``,
    steps ``roll=DEG@S`` (pitch likewise), and a turn; ValueError naming the word."""
    tilts = {"roll": Tilt(), "pitch": Tilt()}
    for spec in wobbles:
        axis, rest = _axis(spec, "wobble")
        amplitude, sep, hz = rest.partition(",")
        if not sep:
            raise ValueError(f"wobble {spec!r}: give AXIS=DEG,HZ")
        tilts[axis] = replace(tilts[axis], wobble=_number(amplitude, "wobble", 0, MAX_TILT_DEG),
                              hz=_number(hz, "wobble's Hz", 1e-3, MAX_HZ))
    for spec in banks:
        axis, rest = _axis(spec, "bank")
        tilts[axis] = replace(tilts[axis], bank=_number(rest, "bank", -MAX_TILT_DEG,
                                                        MAX_TILT_DEG))
    for spec in steps:
        axis, rest = _axis(spec, "step")
        size, sep, when = rest.partition("@")
        if not sep:
            raise ValueError(f"step {spec!r}: give AXIS=DEG@SECONDS")
        tilts[axis] = replace(tilts[axis], step=_number(size, "step", -MAX_TILT_DEG,
                                                        MAX_TILT_DEG),
                              step_at=_number(when, "step's time", 0, 86400))
    return BaseMotion(tilts["roll"], tilts["pitch"], turn_dps)
