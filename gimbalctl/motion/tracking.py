"""Streamed setpoints: the latest target orientation, where it is now, and what the joints need.

A setpoint is an orientation given at a moment, optionally turning at an
angular velocity (feed-forward).  Between updates it is predicted ahead at
that velocity; older than the lapse timeout it is no longer followed.  A
setpoint given without one turns as the stream's last setpoints did, where the
last two steps of the stream agree (a steady motion: not a jump, not a dither),
and is predicted only a couple of the stream's intervals ahead.  A rate command
is a setpoint whose reference orientation is integrated exactly from the
commanded rate over measured time, so it cannot drift.

Pure functions: a model and a time in, joint targets out.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from gimbalctl.errors import UnreachableError
from gimbalctl.mechanism.kinematics import HOLD_BAND, GimbalModel, Joints
from gimbalctl.orientation.frames import RATE_FRAMES
from gimbalctl.orientation.quaternion import AXES, Quaternion, cross, dot

_LOOKAHEAD = 0.01  # s: the step over which the joints' velocity is taken from the solver
_WRAP_HOLD = math.radians(30.0)  # a target this far past the first joint's limit: go round
_AGREE_DEG = 25.0  # two steps of a stream are one motion when their turnings are this near
_AGREE_RATIO = 2.0  # ... in direction, and in speed within this factor of each other
_STREAM_GAP_S = 0.5  # setpoints further apart than this are not read as one stream
_STREAM_STEP_S = 0.004  # ... nor nearer than this: a burst (a file piped in) says no timing
_STREAM_SPIN = math.radians(720.0)  # a turning read off a stream is at most this (rad/s)
_AHEAD_INTERVALS = 2.0  # a turning read off the stream is predicted this many intervals ahead
_ZERO: tuple[float, float, float] = (0.0, 0.0, 0.0)
THROUGH_BAND = math.radians(15.0)  # lock distance within which "through" holds the first joint
WAYS = ("usual", "sweep", "through", "lead")  # how a target may pass the lock: see ``passage``


@dataclass(frozen=True, slots=True)
class Lead:
    """The "lead" way past the lock: the first joint's swing round it begun ahead of the
    target (``passage`` times it about the closest approach).  From ``start`` the first
    joint heads for ``first`` as fast as it may, the others putting the camera as near
    the target as that leaves them (``GimbalModel.held``); before, the usual rule."""

    start: float
    first: float
    end: float  # when the swing is done, at full speed from rest


Way = str | Lead
"""How a target next to the lock is passed: one of WAYS, the lead as a Lead."""


Vector = tuple[float, float, float]


def vector(values: Sequence[float], what: str) -> Vector:
    """Three finite numbers as a vector; ValueError naming ``what`` otherwise."""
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


def turning(q0: Quaternion, q1: Quaternion, dt: float) -> Vector:
    """The steady angular velocity (rad/s, about the base's axes) that turns ``q0`` into
    ``q1`` in ``dt`` s, the shorter way."""
    d = q1 * q0.conjugate()
    w, x, y, z = (d.w, d.x, d.y, d.z) if d.w >= 0.0 else (-d.w, -d.x, -d.y, -d.z)
    sin_half = math.sqrt(x * x + y * y + z * z)
    if sin_half == 0.0:
        return _ZERO
    k = 2.0 * math.atan2(sin_half, w) / (sin_half * dt)
    return x * k, y * k, z * k


def _agree(a: Vector, b: Vector) -> bool:
    """True when two steps' rates are one steady motion: neither zero, turning the same way
    within _AGREE_DEG, at speeds within _AGREE_RATIO (a jump then a hold, or a dither, is
    not; a steady stream whose setpoints arrive unevenly, on a busy host, is)."""
    aa, bb = dot(a, a), dot(b, b)
    if aa == 0.0 or bb == 0.0 or not 1.0 / _AGREE_RATIO ** 2 <= aa / bb <= _AGREE_RATIO ** 2:
        return False
    return dot(a, b) >= math.cos(math.radians(_AGREE_DEG)) * math.sqrt(aa * bb)


@dataclass(frozen=True, slots=True)
class Setpoint:
    """The latest target: ``orientation`` at time ``since``, turning at ``rate`` (rad/s).

    ``given``: the rate came with the setpoint (feed-forward, a rate command, or none
    asked for); otherwise it is read off the stream (``seen``: the turning from the
    setpoint before), and predicted no later than ``until``.
    """

    orientation: Quaternion
    rate: Vector
    frame: str
    since: float
    lapses: float
    given: bool = True
    seen: Vector = _ZERO
    until: float = math.inf
    interval: float = 0.0  # s since the setpoint before, in a stream

    @classmethod
    def make(cls, orientation: Quaternion, rate: Sequence[float] | None, frame: str,
             now: float, timeout: float) -> Setpoint:
        """A checked setpoint given at ``now`` that lapses ``timeout`` s later; without
        ``rate``, one whose turning may be read off the stream (``after``)."""
        if orientation.norm() == 0.0 or not math.isfinite(orientation.norm()):
            raise ValueError("the setpoint is not an orientation (zero or not finite)")
        spin = _ZERO if rate is None else vector(rate, "angular velocity")
        return cls(orientation.normalized(), spin, check_frame(frame), now, now + timeout,
                   given=rate is not None)

    def after(self, previous: Setpoint | None) -> Setpoint:
        """This setpoint, given without a rate, turning as the stream does: at the rate of
        its last two steps, where they agree (else still; never from setpoints in a burst,
        nor faster than _STREAM_SPIN), predicted _AHEAD_INTERVALS of the longer of the last
        two intervals ahead (a stream's intervals vary: one sent late is not a stop)."""
        if self.given or previous is None or previous.given:
            return self
        dt = self.since - previous.since
        if not _STREAM_STEP_S <= dt <= _STREAM_GAP_S:
            return self
        seen = turning(previous.orientation, self.orientation, dt)
        if dot(seen, seen) > _STREAM_SPIN ** 2 or not _agree(seen, previous.seen):
            return replace(self, seen=seen, interval=dt)
        # The turning over both steps: an uneven arrival shortens one and lengthens the other.
        both = dt + previous.interval
        (x, y, z), (u, v, w) = seen, previous.seen
        k = previous.interval
        rate = ((x * dt + u * k) / both, (y * dt + v * k) / both, (z * dt + w * k) / both)
        return replace(self, rate=rate, frame="base", seen=seen, interval=dt,
                       until=self.since + _AHEAD_INTERVALS * max(dt, previous.interval))

    def at(self, t: float) -> Quaternion:
        """The target orientation at time ``t``, predicted at its rate (to ``until``; past
        it, the orientation given: see ``as_of``)."""
        if t >= self.until:
            return self.orientation
        return turned_at(self.orientation, self.rate, self.frame, t - self.since)

    def pointing(self) -> Setpoint:
        """The same setpoint turning only as its optical axis (camera x) does: its turning
        about that axis taken out, for a head that cannot give the roll.  (A look-at's
        orientation, or a yaw and pitch, spins about the optical axis next to the keyhole
        as its pan swings round: read as turning, that spin is no motion to predict.)"""
        axis = (1.0, 0.0, 0.0) if self.frame == "camera" else self.orientation.rotate(
            (1.0, 0.0, 0.0))
        along = dot(self.rate, axis)
        x, y, z = (r - along * a for r, a in zip(self.rate, axis, strict=True))
        return replace(self, rate=(x, y, z))

    def as_of(self, t: float) -> Setpoint:
        """This setpoint as it stands at ``t``: past the end of its prediction (a stream
        that stopped, or a burst read as one), still at the orientation given, the last
        the stream said; nothing downstream reads a turning it no longer has."""
        if t < self.until:
            return self
        return replace(self, rate=_ZERO, until=math.inf)

    def advanced(self, now: float) -> Setpoint:
        """The same motion, its reference moved on to ``now`` (for rate commands)."""
        return replace(self, orientation=self.at(now), since=now)


def _passing_allowance(model: GimbalModel, target: Quaternion, near: Joints,
                       spin: float, way: str) -> float:
    """The orientation error (rad) a streamed target passing next to the lock may be missed by.

    A target turning at ``spin`` (rad/s) and passing a distance δ from the lock needs
    the outer joints to swing half a turn at about spin/sin δ, faster than they can
    nearer than asin(spin / their speed); holding one of them instead costs at most
    4 sin(δ/2) ≈ 2δ.  Allowed within twice that distance (the hold band at least),
    tapering to nothing over the outer half, so the joints meet the exact solution
    without a step as the target moves away.  ``way`` (see ``passage``): "sweep" allows
    nothing (the exact solution all the way), "through" the whole THROUGH_BAND.
    """
    if way == "sweep":
        return 0.0
    delta = model.lock_distance(model.solve(target, near))
    band = max(HOLD_BAND, 2.0 * math.asin(min(1.0, spin / model.joints[0].max_speed)))
    if way == "through":
        band = max(band, THROUGH_BAND)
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
    if setpoint.rate != _ZERO:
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


def _leading(way: Way, t: float) -> Lead | None:
    """The lead under way at ``t``, if ``way`` is one."""
    return way if isinstance(way, Lead) and t >= way.start else None


def _solver(model: GimbalModel, setpoint: Setpoint, target: Quaternion, near: Joints,
            hold_tolerance: float, waits_at_limits: bool, way: Way, t: float
            ) -> Callable[[Quaternion, Joints], Joints]:
    """How ``target`` and those a moment from it are solved: near the joints given, with
    the passing allowance ``target`` has (see ``joint_goal``)."""
    lead = _leading(way, t)
    if lead is not None:
        def led(target: Quaternion, near: Joints) -> Joints:
            held = model.held(target, near)
            if held is None:  # the others cannot follow from there: the exact solution
                return model.solve(target, near, tolerance=hold_tolerance)
            return lead.first, held[1], held[2]
        return led
    rule = way if isinstance(way, str) else "usual"
    allowance = _passing_allowance(model, target, near, math.sqrt(dot(setpoint.rate,
                                                                      setpoint.rate)), rule)
    tolerance = max(hold_tolerance, allowance)

    def solved(target: Quaternion, near: Joints) -> Joints:
        position = model.solve(target, near, tolerance=tolerance)
        if waits_at_limits and abs(position[0] - near[0]) > math.pi:
            return _waiting_at_the_limit(model, target, position, near)
        return position if allowance == 0.0 else _nearest_target(model, setpoint, target,
                                                                 position, near, allowance)
    return solved


def joint_goal(model: GimbalModel, setpoint: Setpoint, t: float, near: Joints,
               hold_tolerance: float, *, waits_at_limits: bool = True,
               way: Way = "usual") -> Joints:
    """The joints that put the camera on ``setpoint`` at ``t``, solved near ``near`` (the
    commanded joints), so the joints never flip.  UnreachableError when outside the
    limits.  ``waits_at_limits``: a target just past the first joint's limit is waited for
    there (not for a rate command, whose turn stops at the limit instead).  ``way``: how
    a target next to the lock is passed (one of WAYS; ``passage`` chooses)."""
    setpoint = setpoint.as_of(t)
    target = setpoint.at(t)
    return _solver(model, setpoint, target, near, hold_tolerance, waits_at_limits,
                   way, t)(target, near)


def joint_target(model: GimbalModel, setpoint: Setpoint, t: float, near: Joints,
                 hold_tolerance: float, *, waits_at_limits: bool = True,
                 way: Way = "usual") -> tuple[Joints, Joints]:
    """``joint_goal`` and the joints' velocity there: the solver's change over a short
    look-ahead, the joints' share of the setpoint's own turning (on a lead, with the
    first joint where it is: its swing is the chase's)."""
    setpoint = setpoint.as_of(t)
    target = setpoint.at(t)
    solved = _solver(model, setpoint, target, near, hold_tolerance, waits_at_limits, way, t)
    position = solved(target, near)
    if setpoint.rate == _ZERO:
        return position, _ZERO
    try:
        ahead = solved(setpoint.at(t + _LOOKAHEAD),
                       near if _leading(way, t) is not None else position)
    except UnreachableError:
        return position, _ZERO  # about to meet a limit: arrive there at rest
    return position, ((ahead[0] - position[0]) / _LOOKAHEAD,
                      (ahead[1] - position[1]) / _LOOKAHEAD,
                      (ahead[2] - position[2]) / _LOOKAHEAD)
