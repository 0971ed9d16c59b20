"""Moving bases to try stabilising on: a wobble, a banked turn, a step.

A vehicle's attitude as a function of time (seconds from the start), in the earth frame
(z up): roll and pitch each a bank plus a sine wobble plus a step at a moment, yaw
turning at a steady rate.  ``gimbalctl sim base`` feeds one to a running serve, the
stabilisation tests and ``bench/bench_stabilise.py`` fly the gimbal on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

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
