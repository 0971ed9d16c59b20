"""Streamed setpoints: the latest target orientation, where it is now, and what the joints need.

A setpoint is an orientation given at a moment, optionally turning at an
angular velocity (feed-forward).  Between updates it is predicted ahead at
that velocity; older than the lapse timeout it is no longer followed.  A rate
command is a setpoint whose reference orientation is integrated exactly from
the commanded rate over measured time, so it cannot drift.

Pure functions: a model and a time in, joint targets out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from gimbalctl.errors import UnreachableError
from gimbalctl.kinematics import GimbalModel, Joints
from gimbalctl.quaternion import Quaternion

FRAMES = ("base", "camera")
_LOOKAHEAD = 0.01  # s: the step over which the joints' velocity is taken from the solver


Vector = tuple[float, float, float]


def _vector(values: Sequence[float], what: str) -> Vector:
    if len(values) != 3:
        raise ValueError(f"{what} takes 3 values, got {len(values)}")
    x, y, z = (float(v) for v in values)
    if not math.isfinite(x + y + z):
        raise ValueError(f"{what} must be finite, got {tuple(values)}")
    return x, y, z


def check_frame(frame: str) -> str:
    """``frame`` if it is base or camera, else ValueError."""
    if frame not in FRAMES:
        raise ValueError(f"unknown frame {frame!r}: use camera or base")
    return frame


def turned(q: Quaternion, rate: Vector, frame: str, dt: float) -> Quaternion:
    """``q`` turned at ``rate`` (rad/s, about the base's or the camera's axes) for ``dt`` s."""
    spin = math.sqrt(rate[0] ** 2 + rate[1] ** 2 + rate[2] ** 2)
    if spin == 0.0 or dt == 0.0:
        return q
    turn = Quaternion.from_axis_angle(rate, spin * dt)
    return (turn * q if frame == "base" else q * turn).normalized()


@dataclass(frozen=True, slots=True)
class Setpoint:
    """The latest target: ``orientation`` at time ``since``, turning at ``rate`` (rad/s)."""

    orientation: Quaternion
    rate: Vector
    frame: str
    since: float
    lapses: float

    @classmethod
    def make(cls, orientation: Quaternion, rate: Sequence[float] | None, frame: str,
             now: float, timeout: float) -> Setpoint:
        """A checked setpoint given at ``now`` that lapses ``timeout`` s later."""
        if orientation.norm() == 0.0 or not math.isfinite(orientation.norm()):
            raise ValueError("the setpoint is not an orientation (zero or not finite)")
        vector = (0.0, 0.0, 0.0) if rate is None else _vector(rate, "angular velocity")
        return cls(orientation.normalized(), vector, check_frame(frame), now, now + timeout)

    def at(self, t: float) -> Quaternion:
        """The target orientation at time ``t``, predicted at its rate."""
        return turned(self.orientation, self.rate, self.frame, t - self.since)

    def advanced(self, now: float) -> Setpoint:
        """The same motion, its reference moved on to ``now`` (for rate commands)."""
        return Setpoint(self.at(now), self.rate, self.frame, now, self.lapses)


def joint_target(model: GimbalModel, setpoint: Setpoint, t: float, near: Joints,
                 hold_tolerance: float) -> tuple[Joints, Joints]:
    """The joints that put the camera on ``setpoint`` at ``t``, and their velocity.

    Solved near ``near`` (the commanded joints), so the joints never flip; the
    velocity is the solver's change over a short look-ahead, the joints' share
    of the setpoint's own turning.  UnreachableError when outside the limits.
    """
    position = model.solve(setpoint.at(t), near, tolerance=hold_tolerance)
    if setpoint.rate == (0.0, 0.0, 0.0):
        return position, (0.0, 0.0, 0.0)
    try:
        ahead = model.solve(setpoint.at(t + _LOOKAHEAD), position, tolerance=hold_tolerance)
    except UnreachableError:
        return position, (0.0, 0.0, 0.0)  # about to meet a limit: arrive there at rest
    return position, ((ahead[0] - position[0]) / _LOOKAHEAD,
                      (ahead[1] - position[1]) / _LOOKAHEAD,
                      (ahead[2] - position[2]) / _LOOKAHEAD)
