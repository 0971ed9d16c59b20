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
from gimbalctl.mechanism.kinematics import HOLD_BAND, GimbalModel, Joints
from gimbalctl.orientation.frames import RATE_FRAMES
from gimbalctl.orientation.quaternion import AXES, Quaternion, cross, dot

_LOOKAHEAD = 0.01  # s: the step over which the joints' velocity is taken from the solver
_WRAP_HOLD = math.radians(30.0)  # a target this far past the first joint's limit: go round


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
    if frame not in RATE_FRAMES:
        raise ValueError(f"unknown frame {frame!r}: use {' or '.join(RATE_FRAMES)}")
    return frame


def turned_at(q: Quaternion, rate: Vector, frame: str, dt: float) -> Quaternion:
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
        return turned_at(self.orientation, self.rate, self.frame, t - self.since)

    def advanced(self, now: float) -> Setpoint:
        """The same motion, its reference moved on to ``now`` (for rate commands)."""
        return Setpoint(self.at(now), self.rate, self.frame, now, self.lapses)


def _passing_allowance(model: GimbalModel, target: Quaternion, near: Joints,
                       spin: float) -> float:
    """The orientation error (rad) a streamed target passing next to the lock may be missed by.

    A target turning at ``spin`` (rad/s) and passing a distance δ from the lock needs
    the outer joints to swing half a turn at about spin/sin δ, faster than they can
    nearer than asin(spin / their speed); holding one of them instead costs at most
    4 sin(δ/2) ≈ 2δ.  Allowed within twice that distance (the hold band at least),
    tapering to nothing over the outer half, so the joints meet the exact solution
    without a step as the target moves away.
    """
    delta = model.lock_distance(model.solve(target, near))
    band = max(HOLD_BAND, 2.0 * math.asin(min(1.0, spin / model.joints[0].max_speed)))
    edge = 0.5 * band
    if delta >= band:
        return 0.0
    taper = 1.0 if delta <= edge else (band - delta) / edge
    return 4.0 * math.sin(0.5 * delta) * taper


def _nearest_target(model: GimbalModel, setpoint: Setpoint, target: Quaternion,
                    solved: Joints, near: Joints, allowance: float) -> Joints:
    """Next to the lock: the first joint held across the target's path (when the setpoint
    says how it turns) while that misses it by no more than ``allowance``, the target
    passing by faster than the first joint could swing round; else ``solved``, or the
    first joint held where it is where that leaves the camera nearer ``target``."""
    if setpoint.rate != (0.0, 0.0, 0.0):
        axis = target.rotate(AXES[model.sequence.axes[2]])
        spin = setpoint.rate if setpoint.frame == "base" else target.rotate(setpoint.rate)
        first = model.across(cross(axis, cross(spin, axis)), near[0])
        held = None if first is None else model.held(target, (first, near[1], near[2]))
        if held is not None and model.forward(held).angle_to(target) <= allowance:
            return held
    held = model.held(target, near)
    if held is not None and (model.forward(held).angle_to(target)
                             < model.forward(solved).angle_to(target)):
        return held
    return solved


def _waiting_at_the_limit(model: GimbalModel, target: Quaternion, solved: Joints,
                         near: Joints) -> Joints:
    """``solved`` turns the first joint the long way round (the short way crosses its
    limit): unless the target is more than _WRAP_HOLD past it, the first joint waits where
    it is, the others as near the target as they come (``GimbalModel.held``); a target
    passing close by the limit is met there, not after a whole turn."""
    held = model.held(target, near)
    if held is not None and model.forward(held).angle_to(target) <= _WRAP_HOLD:
        return held
    return solved


def joint_target(model: GimbalModel, setpoint: Setpoint, t: float, near: Joints,
                 hold_tolerance: float, *, waits_at_limits: bool = True
                 ) -> tuple[Joints, Joints]:
    """The joints that put the camera on ``setpoint`` at ``t``, and their velocity.

    Solved near ``near`` (the commanded joints), so the joints never flip; the
    velocity is the solver's change over a short look-ahead, the joints' share
    of the setpoint's own turning.  UnreachableError when outside the limits.
    ``waits_at_limits``: a target just past the first joint's limit is waited for
    there (not for a rate command, whose turn stops at the limit instead).
    """
    target = setpoint.at(t)
    allowance = _passing_allowance(model, target, near, math.sqrt(dot(setpoint.rate,
                                                                      setpoint.rate)))
    tolerance = max(hold_tolerance, allowance)

    def solved(target: Quaternion, near: Joints) -> Joints:
        position = model.solve(target, near, tolerance=tolerance)
        if waits_at_limits and abs(position[0] - near[0]) > math.pi:
            return _waiting_at_the_limit(model, target, position, near)
        return position if allowance == 0.0 else _nearest_target(model, setpoint, target,
                                                                 position, near, allowance)
    position = solved(target, near)
    if setpoint.rate == (0.0, 0.0, 0.0):
        return position, (0.0, 0.0, 0.0)
    try:
        ahead = solved(setpoint.at(t + _LOOKAHEAD), position)
    except UnreachableError:
        return position, (0.0, 0.0, 0.0)  # about to meet a limit: arrive there at rest
    return position, ((ahead[0] - position[0]) / _LOOKAHEAD,
                      (ahead[1] - position[1]) / _LOOKAHEAD,
                      (ahead[2] - position[2]) / _LOOKAHEAD)
