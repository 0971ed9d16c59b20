"""Motion planning: moves timed to the joint limits, on the geodesic or in joint space.

- A *joint* move (and *auto*, the default) is ruckig's time-optimal,
  synchronised trajectory from the joints' current state, moving or not, to
  the target's solution (gimbalctl.motion.trajectory): the joints move together on a
  straight line from rest, and a move that starts while they move blends out
  of that motion.  Between the same end joints no path is faster, so auto
  takes it.
- An *orientation* path follows the geodesic (slerp) from the current
  orientation to the target, so the camera turns about one fixed axis; every
  sample is solved near the previous one, so the joints never flip, and
  samples crowd in where the joints move fast (next to gimbal lock a small
  turn of the camera needs a large turn of the outer joints).

A path is timed by time-optimal path parameterisation (``time_path``): the
speed along the path is the largest that keeps every joint within its speed
and acceleration limits (the path's curvature included) and the camera within
the requested speed, found by a backward and a forward pass over the
samples.  So where a path passes close to the singularity the motion slows
there instead of the joints jumping; a repeated sample or a dwell is a pause,
not a slowdown of the moves around it.  The last sample of every path is the
target's exact solution.

Where a joint has a jerk limit, the path is a C2 spline through the samples
and that timing is averaged over a window of a/j seconds (SmoothPathMove):
the average turns each step of the acceleration into a ramp within the jerk
limit, as it turns a trapezoid into the time-optimal S-curve, provided the
speed cruises a window wherever the acceleration turns round; the timing is
given those plateaus where the checks find the jerk over its limit.  From a
moving start such a path is joined on its own timing by a jerk-limited move
(JoinedMove).
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import partial

from gimbalctl.config.rig import PATHS
from gimbalctl.errors import MotionError, UnreachableError
from gimbalctl.mechanism.kinematics import GimbalModel, Joints
from gimbalctl.motion.trajectory import (
    ZERO,
    JointState,
    OnlineMove,
    Plan,
    capped_joint_move,
    check_within_a_day,
    joint_move,
)
from gimbalctl.orientation.quaternion import Quaternion, cross, dot
from gimbalctl.orientation.targets import Absolute, Euler, JointAngles, LookAt, Target, aim

_OPTICAL = (1.0, 0.0, 0.0)  # the camera looks along its x axis
_STEP = math.radians(1.0)  # a path sample every degree of camera turn, refined below
_MAX_JOINT_STEP = math.radians(1.0)  # refine until no joint steps further between samples
_MIN_SPLIT = 1e-7  # fraction of the path below which a segment is not split again
_JUMP = math.radians(20.0)  # a step this large after refining is a discontinuity
_SAME = 1e-6  # rad: samples closer than this are one (a direction between them is noise)
_MIN_SEGMENTS = 32  # a path gets at least this many segments to time
# The share of each joint's acceleration limit the timing plans with: the rest covers
# the corners of the sampled path (its direction changes at each sample).
_ACCEL_SHARE = 0.97
_CHECKS = 30  # rounds of local slow-downs where the curve between samples bends more
# Where in each segment's time the timed curve is checked against the joint limits: its
# ends and four points between, since next to the lock it bends more than the samples show.
_CHECK_FRACTIONS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
# The share of a segment's time its last check stops short of its end: at the end itself the
# plan is on the next segment already (or at rest, after the last).
_END_SHORT = 1e-9
_OVER_TOLERANCE = 1e-9  # a ratio to a limit this little over 1 is rounding, not an overshoot
_SLOWDOWN = 0.98  # a segment over a limit slows 2% more than its overshoot asks: a margin
_JERK_CHECK_STEP = 2e-3  # s between the checks of a jerk-limited plan against the limits
_PIECE_INSIDE = 1e-6  # how far inside its piece of time (a share of it) a check is taken
_PEAK_PROBES = 512  # samples of a jerk-limited plan its peak rates are found at
_ARRIVAL_HALVINGS = 40  # bisection steps to the time a jerk-limited plan reaches a sample
_JOINS = 32  # the points along a path tried for joining it from a moving start
_TWIST_SHARE = 0.5  # the share of a jerk limit a path's third derivative may ask at a ceiling


@dataclass(frozen=True, slots=True)
class PathMove:
    """A timed path: ``joints[i]`` at ``times[i]``, constant acceleration along the path between.

    ``rates[i]`` is the speed along the path (joint-space length per second)
    at sample i and ``slopes[i]`` the path's direction there (d joints / d
    length); between samples the joints follow the cubic Hermite curve of
    those directions, so the joint velocity is continuous through every
    sample.  A segment of zero length is a pause (a dwell).  ``quats[i]`` is
    the camera orientation the path means at sample i.
    """

    mode: str
    times: tuple[float, ...]
    joints: tuple[Joints, ...]
    quats: tuple[Quaternion, ...]
    rates: tuple[float, ...]
    slopes: tuple[Joints, ...]

    @property
    def duration(self) -> float:
        """Seconds from start to standstill at the target."""
        return self.times[-1]

    @property
    def final(self) -> Joints:
        """The last goal: the target's exact solution."""
        return self.joints[-1]

    @property
    def peak_rates(self) -> Joints:
        """The fastest each joint turns along the path, rad/s (at the samples and between)."""
        return self._peaks(lambda state: state.velocity)

    @property
    def peak_accels(self) -> Joints:
        """The largest acceleration of each joint along the path, rad/s²."""
        return self._peaks(lambda state: state.acceleration)

    def _peaks(self, of: Callable[[JointState], Joints]) -> Joints:
        peak = [0.0, 0.0, 0.0]
        for t in self._probes():
            values = of(self.state(t))
            for k in range(3):
                peak[k] = max(peak[k], abs(values[k]))
        return peak[0], peak[1], peak[2]

    def _probes(self) -> list[float]:
        """The times the peaks are looked for at: each segment's start and middle."""
        return [self.times[i] + f * (self.times[i + 1] - self.times[i])
                for i in range(len(self.times) - 1) for f in (0.0, 0.5)]

    def arrival(self, i: int) -> float:
        """When the plan first reaches sample ``i``."""
        return self.times[i]

    def _locate(self, t: float) -> tuple[int, float, float]:
        """(segment, fraction of its length, path speed) at time ``t``; past the end: the end."""
        if t <= 0.0:
            return 0, 0.0, 0.0
        if t >= self.times[-1]:
            return len(self.times) - 1, 0.0, 0.0
        i = bisect.bisect_right(self.times, t) - 1
        h = self.times[i + 1] - self.times[i]
        tau = t - self.times[i]
        r0, r1 = self.rates[i], self.rates[i + 1]
        if r0 + r1 == 0.0:
            return i, 0.0, 0.0  # a pause
        u = (r1 - r0) / h
        travelled = r0 * tau + 0.5 * u * tau * tau
        whole = 0.5 * (r0 + r1) * h
        return i, min(1.0, travelled / whole), r0 + u * tau

    def state(self, t: float) -> JointState:
        """Position, velocity and acceleration at ``t`` (at rest at the ends)."""
        i, f, rate = self._locate(t)
        if i == len(self.times) - 1:
            return JointState(self.joints[-1])
        a, b = self.joints[i], self.joints[i + 1]
        length = _length(a, b)
        if length == 0.0:
            return JointState(a)
        h = self.times[i + 1] - self.times[i]
        sd = rate / length  # d fraction / dt
        sdd = (self.rates[i + 1] - self.rates[i]) / h / length
        f2, f3 = f * f, f * f * f
        m0 = [v * length for v in self.slopes[i]]
        m1 = [v * length for v in self.slopes[i + 1]]
        pos, vel, acc = [], [], []
        for k in range(3):
            p = ((2 * f3 - 3 * f2 + 1) * a[k] + (f3 - 2 * f2 + f) * m0[k]
                 + (3 * f2 - 2 * f3) * b[k] + (f3 - f2) * m1[k])
            d1 = ((6 * f2 - 6 * f) * (a[k] - b[k]) + (3 * f2 - 4 * f + 1) * m0[k]
                  + (3 * f2 - 2 * f) * m1[k])
            d2 = (12 * f - 6) * (a[k] - b[k]) + (6 * f - 4) * m0[k] + (6 * f - 2) * m1[k]
            pos.append(p)
            vel.append(d1 * sd)
            acc.append(d2 * sd * sd + d1 * sdd)
        return JointState((pos[0], pos[1], pos[2]), (vel[0], vel[1], vel[2]),
                          (acc[0], acc[1], acc[2]))

    def sample(self, t: float) -> Joints:
        """The joint goals at time ``t`` (clamped to the ends)."""
        return self.state(t).position

    def orientation(self, t: float) -> Quaternion:
        """The camera orientation the path means at time ``t``."""
        i, f, _ = self._locate(t)
        if i == len(self.times) - 1:
            return self.quats[-1]
        return self.quats[i].slerp(self.quats[i + 1], f)

    def stretched(self, duration: float) -> PathMove:
        """The same path, uniformly slowed to last ``duration`` seconds."""
        k = duration / self.duration
        return replace(self, times=tuple(t * k for t in self.times),
                       rates=tuple(r / k for r in self.rates))


@dataclass(frozen=True, slots=True)
class Curve:
    """The C2 curve through a path's samples, for jerk-limited plans.

    Per joint the natural cubic spline in the joint-space length along the
    samples (``knots``): its second derivative is continuous, so the joints'
    acceleration is too and their jerk bounded (the Hermite curve of a
    PathMove bends by steps at its samples).  ``bends[i]`` is the second
    derivative at sample i, ``twists[i]`` the third on segment i (constant
    along it).
    """

    knots: tuple[float, ...]
    points: tuple[Joints, ...]
    quats: tuple[Quaternion, ...]
    bends: tuple[Joints, ...]
    twists: tuple[Joints, ...]

    def segment(self, s: float) -> tuple[int, float]:
        """(segment, fraction of its length) at length ``s`` along the curve."""
        i = min(max(bisect.bisect_right(self.knots, s) - 1, 0), len(self.knots) - 2)
        return i, (s - self.knots[i]) / (self.knots[i + 1] - self.knots[i])

    def at(self, s: float) -> tuple[Joints, Joints, Joints, Joints]:
        """The joints at length ``s`` and their first three derivatives by length."""
        i, b = self.segment(s)
        h, a = self.knots[i + 1] - self.knots[i], 1.0 - b
        y0, y1, m0, m1 = self.points[i], self.points[i + 1], self.bends[i], self.bends[i + 1]
        q = [a * y0[k] + b * y1[k] + ((a ** 3 - a) * m0[k] + (b ** 3 - b) * m1[k]) * h * h / 6
             for k in range(3)]
        d1 = [(y1[k] - y0[k]) / h + ((3 * b * b - 1) * m1[k] - (3 * a * a - 1) * m0[k]) * h / 6
              for k in range(3)]
        d2 = [a * m0[k] + b * m1[k] for k in range(3)]
        return _trio(q), _trio(d1), _trio(d2), self.twists[i]

    def twists_near(self, s: float) -> Sequence[Joints]:
        """The third derivatives of the segment at length ``s`` and of its neighbours."""
        i = self.segment(s)[0]
        return self.twists[max(i - 1, 0):i + 2]


def _trio(v: Sequence[float]) -> Joints:
    return v[0], v[1], v[2]


def _natural_bends(x: Sequence[float], y: Sequence[float]) -> list[float]:
    """The second derivatives at knots ``x`` of the natural cubic spline through ``y``
    (the tridiagonal system solved by elimination; zero at the ends)."""
    n = len(x) - 1
    bends, ratio, rhs = [0.0] * (n + 1), [0.0] * (n + 1), [0.0] * (n + 1)
    for i in range(1, n):
        h0, h1 = x[i] - x[i - 1], x[i + 1] - x[i]
        pivot = 2.0 * (h0 + h1) - h0 * ratio[i - 1]
        ratio[i] = h1 / pivot
        turn = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0)
        rhs[i] = (turn - h0 * rhs[i - 1]) / pivot
    for i in range(n - 1, 0, -1):
        bends[i] = rhs[i] - ratio[i] * bends[i + 1]
    return bends


@dataclass(frozen=True, slots=True)
class SmoothPathMove(PathMove):
    """A timed path whose joints' jerk is bounded: on the C2 ``curve`` through the samples,
    at the length its acceleration-limited timing (``times``, ``rates``) reaches, averaged
    over the last ``window`` seconds.

    The average (a box filter) turns each step of the timing's acceleration
    into a ramp ``window`` long, as it turns a trapezoid speed profile into an
    S-curve, the time-optimal one when the trapezoid reaches its speed and
    cruises at least a window; the move lasts ``window`` longer.
    ``along[i]`` is the timing's length at sample i and ``areas[i]`` that
    length's integral over time up to then.
    """

    window: float
    along: tuple[float, ...]
    areas: tuple[float, ...]
    curve: Curve

    @classmethod
    def over(cls, plan: PathMove, curve: Curve, window: float) -> SmoothPathMove:
        """``plan``'s timing, averaged over ``window`` seconds, on ``curve``."""
        along, areas = [0.0], [0.0]
        for i in range(len(plan.times) - 1):
            h, r0, r1 = plan.times[i + 1] - plan.times[i], plan.rates[i], plan.rates[i + 1]
            areas.append(areas[-1] + along[-1] * h + h * h * (2.0 * r0 + r1) / 6.0)
            along.append(along[-1] + 0.5 * (r0 + r1) * h)
        return cls(plan.mode, plan.times, plan.joints, plan.quats, plan.rates, plan.slopes,
                   window, tuple(along), tuple(areas), curve)

    @property
    def duration(self) -> float:
        """Seconds from start to standstill at the target: the timing's and the window."""
        return self.times[-1] + self.window

    def _timing(self, t: float) -> tuple[float, float, float, float]:
        """The timing's length integral, length, speed and acceleration at ``t``."""
        end = self.times[-1]
        if t <= 0.0:
            return 0.0, 0.0, 0.0, 0.0
        if t >= end:
            return self.areas[-1] + self.along[-1] * (t - end), self.along[-1], 0.0, 0.0
        i = bisect.bisect_right(self.times, t) - 1
        tau, r0 = t - self.times[i], self.rates[i]
        u = (self.rates[i + 1] - r0) / (self.times[i + 1] - self.times[i])
        return (self.areas[i] + (self.along[i] + (r0 / 2 + u * tau / 6) * tau) * tau,
                self.along[i] + (r0 + u * tau / 2) * tau, r0 + u * tau, u)

    def _progress(self, t: float) -> tuple[float, float, float, float]:
        """Length along the curve at ``t`` and its first three time derivatives."""
        now, before = self._timing(t), self._timing(t - self.window)
        s, sd, sdd, sddd = ((x - y) / self.window for x, y in zip(now, before, strict=True))
        return s, sd, sdd, sddd

    def state(self, t: float) -> JointState:
        """Position, velocity and acceleration at ``t`` (at rest at the ends)."""
        return self.motion(t)[0]

    def motion(self, t: float) -> tuple[JointState, Joints]:
        """The state at ``t``, and each joint's largest jerk there (rad/s³, unsigned) with
        the curve's third derivative of the segment there or either neighbour: the jerk
        steps where two segments meet, which checks either side would otherwise miss."""
        if t <= 0.0 or t >= self.duration:
            return JointState(self.joints[0] if t <= 0.0 else self.joints[-1]), ZERO
        s, sd, sdd, sddd = self._progress(t)
        q, d1, d2, _ = self.curve.at(s)
        state = JointState(q, _trio([d1[k] * sd for k in range(3)]),
                           _trio([d1[k] * sdd + d2[k] * sd * sd for k in range(3)]))
        cube = sd * sd * sd
        twists = self.curve.twists_near(s)
        jerk = [max(abs(d1[k] * sddd + 3.0 * d2[k] * sd * sdd + d3[k] * cube) for d3 in twists)
                for k in range(3)]
        return state, _trio(jerk)

    def orientation(self, t: float) -> Quaternion:
        """The camera orientation the path means at time ``t``."""
        if t >= self.duration:
            return self.quats[-1]
        i, f = self.curve.segment(self._progress(t)[0])
        return self.curve.quats[i].slerp(self.curve.quats[i + 1], f)

    def _probes(self) -> list[float]:
        """A uniform grid over the move (the window smooths what the samples' times show)."""
        return [self.duration * k / _PEAK_PROBES for k in range(_PEAK_PROBES + 1)]

    def arrival(self, i: int) -> float:
        """When the plan first reaches sample ``i``: within a window after its timing does."""
        lo, hi = self.times[i], min(self.times[i] + self.window, self.duration)
        for _ in range(_ARRIVAL_HALVINGS):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if self._progress(mid)[0] >= self.along[i] else (mid, hi)
        return hi

    def stretched(self, duration: float) -> SmoothPathMove:
        """The same path, uniformly slowed to last ``duration`` seconds."""
        k = duration / self.duration
        return replace(self, times=tuple(t * k for t in self.times),
                       rates=tuple(r / k for r in self.rates), window=self.window * k,
                       areas=tuple(a * k for a in self.areas))


@dataclass(frozen=True, slots=True)
class JoinedMove:
    """A path joined from a moving start: ``lead``, ruckig's jerk-limited move from the
    start's motion onto the path's state ``join`` seconds into it, then the path on."""

    lead: OnlineMove
    path: PathMove
    join: float

    @property
    def mode(self) -> str:
        """The path's mode."""
        return self.path.mode

    @property
    def duration(self) -> float:
        """Seconds from start to standstill at the target."""
        return self.lead.duration + self.path.duration - self.join

    @property
    def final(self) -> Joints:
        """The path's last goal: the target's exact solution."""
        return self.path.final

    @property
    def peak_rates(self) -> Joints:
        """The fastest each joint turns, on the lead or the path."""
        return _larger(self.lead.peak_rates, self.path.peak_rates)

    @property
    def peak_accels(self) -> Joints:
        """The largest acceleration of each joint, on the lead or the path."""
        return _larger(self.lead.peak_accels, self.path.peak_accels)

    def state(self, t: float) -> JointState:
        """Position, velocity and acceleration at ``t`` (at rest at the end)."""
        if t >= self.duration:
            return JointState(self.final)
        if t < self.lead.duration:
            return self.lead.state(t)
        return self.path.state(t - self.lead.duration + self.join)

    def sample(self, t: float) -> Joints:
        """The joint goals at ``t``."""
        return self.state(t).position

    def orientation(self, t: float) -> Quaternion:
        """The camera orientation: the lead's joints', then the path's."""
        if t < self.lead.duration:
            return self.lead.orientation(t)
        return self.path.orientation(t - self.lead.duration + self.join)


def _larger(a: Joints, b: Joints) -> Joints:
    return max(a[0], b[0]), max(a[1], b[1]), max(a[2], b[2])


def _unit(v: Sequence[float]) -> Joints:
    """``v`` scaled to length 1 (a path direction; zero stays zero)."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return (0.0, 0.0, 0.0) if n == 0.0 else (v[0] / n, v[1] / n, v[2] / n)


def _length(a: Joints, b: Joints) -> float:
    return math.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 + (b[2] - a[2]) ** 2)


def _joint_state(start: Sequence[float] | JointState) -> JointState:
    """``start`` as a joint state: joints alone are at rest."""
    return start if isinstance(start, JointState) else JointState(
        (float(start[0]), float(start[1]), float(start[2])))


def plan_move(model: GimbalModel, start: Sequence[float] | JointState, target: Quaternion, *,
              mode: str = "auto", speed: float | None = None, duration: float | None = None,
              hold_tolerance: float = 1e-9) -> Plan:
    """Plan a move from ``start`` (joints, or a joint state: moving or not) to ``target``.

    ``speed`` caps the camera's angular speed (rad/s); ``duration`` stretches
    the move to last that long (MotionError if the limits need longer).
    ``hold_tolerance`` is the orientation error (rad) allowed along an
    orientation path for holding an outer joint still next to the lock.  From
    a moving start, an orientation path of joints with a jerk limit is joined
    by a jerk-limited move on the way (``_joined``); without a jerk limit the
    move blends on the joint path instead.  Raises UnreachableError before
    anything moves when the target is out of reach, or (mode 'orientation')
    when the geodesic leaves the joint limits.
    """
    if mode not in PATHS:
        raise ValueError(f"path mode {mode!r}: expected one of {', '.join(PATHS)}")
    state = _joint_state(start)
    final = model.solve(target, state.position)  # out of reach: say so before any path
    window = jerk_window(model)
    still = state.at_rest and (not window or state.acceleration == ZERO)
    if mode == "orientation" and (still or window):
        samples, quats = orientation_path(model, state.position, target, hold_tolerance)
        plan = time_path(model, "orientation", samples, quats, speed=speed)
        plan = _stretched(plan, duration) if duration is not None else plan
        return plan if still else _joined(model, state, plan)
    return plan_joint_move(model, state, final, speed=speed, duration=duration)


def _joined(model: GimbalModel, start: JointState, path: PathMove) -> JoinedMove:
    """``path`` joined from the moving ``start`` on the path's own timing: at the first of
    ``_JOINS`` points along it that a move from ``start`` reaches in the time the path
    takes to get there (so the whole move takes the path's time), else where the move
    ends soonest (at worst the path's end: the joint path)."""
    best = JoinedMove(joint_move(model, start, path.final), path, path.duration)
    for k in range(1, _JOINS):
        join = path.duration * k / _JOINS
        try:
            lead = joint_move(model, start, path.state(join), duration=join)
        except MotionError:  # a state ruckig cannot end in (too fast for its acceleration)
            continue
        move = JoinedMove(lead, path, join)
        if lead.duration <= join * (1 + 1e-9):
            return move
        if move.duration < best.duration:
            best = move
    return best


def aimed_from(model: GimbalModel, target: Target, joints: Joints) -> Absolute:
    """``target`` as an orientation or joint angles from the joints at ``joints`` (a
    point to look at, a jog); on a head a look-at points the optical axis with no roll
    residual (``GimbalModel.pointed``)."""
    goal = aim(target, model.forward(joints))
    if isinstance(target, LookAt) and isinstance(goal, Quaternion):
        return model.pointed(goal, joints)
    return goal


def plan_to(model: GimbalModel, start: JointState, target: Absolute, *, mode: str,
            hold_tolerance: float, speed: float | None = None,
            duration: float | None = None) -> Plan:
    """A move from ``start`` to any target: joint angles on the joint path, an
    orientation (a quaternion, Euler angles in the mechanism's order) by ``mode``."""
    if isinstance(target, JointAngles):
        return plan_joint_move(model, start, model.goal_of(target.radians), speed=speed,
                               duration=duration)
    q = target.quaternion(model.sequence.text) if isinstance(target, Euler) else target
    return plan_move(model, start, q, mode=mode, speed=speed, duration=duration,
                     hold_tolerance=hold_tolerance)


def plan_joint_move(model: GimbalModel, start: Sequence[float] | JointState,
                    goal: Sequence[float], *, speed: float | None = None,
                    duration: float | None = None) -> Plan:
    """The time-optimal synchronised joint move to explicit joint goals (radians)."""
    state = _joint_state(start)
    goal_j = (float(goal[0]), float(goal[1]), float(goal[2]))
    model.check_limits(goal_j)
    plan = capped_joint_move(model, state, goal_j, speed=speed)
    if duration is None:
        return plan
    _check_duration(plan, duration)
    return capped_joint_move(model, state, goal_j, speed=speed, duration=duration)


def _check_duration(plan: Plan, duration: float) -> None:
    if not math.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration}")
    if duration < plan.duration * (1 - 1e-9):
        raise MotionError(f"cannot finish in {duration:g} s: the joint limits need at least "
                          f"{plan.duration:.2f} s")
    check_within_a_day(duration)


def _stretched(plan: PathMove, duration: float) -> PathMove:
    _check_duration(plan, duration)
    return plan.stretched(duration) if plan.duration > 0 else plan


def orientation_path(model: GimbalModel, start: Joints, target: Quaternion,
                     hold_tolerance: float) -> tuple[list[Joints], list[Quaternion]]:
    """Joint samples along the geodesic from forward(start) to ``target``.

    The path is walked in steps of about a degree of camera turn; a step whose
    joints move further than that is halved until they do not, each sample
    solved near the one before it, so next to the lock (where a small turn of
    the camera needs a large turn of the outer joints) the samples crowd in.
    """
    q0 = model.forward(start)
    nominal = 1.0 / max(2, math.ceil(q0.angle_to(target) / _STEP))
    along = _pointing_path(q0, target) if model.two_axis else partial(q0.slerp, target)

    def solve(f: float, near: Joints) -> Joints:
        # The hold allowance tapers to zero over the last quarter, so the path
        # meets the exact final solution without a step.
        try:
            return model.solve(along(f), near,
                               tolerance=hold_tolerance * min(1.0, 4.0 * (1.0 - f)))
        except UnreachableError as exc:
            raise UnreachableError(
                f"the orientation path leaves the joint limits ({exc.axis} would need "
                f"{exc.angle_deg:.1f}° {100 * f:.0f}% of the way); use path joint",
                axis=exc.axis, angle_deg=exc.angle_deg, limit_deg=exc.limit_deg) from None

    fractions = [0.0]
    joints = [start]
    h = nominal
    while fractions[-1] < 1.0:
        f = min(1.0, fractions[-1] + h)
        j = solve(f, joints[-1])
        step = max(abs(a - b) for a, b in zip(j, joints[-1], strict=True))
        if step > _MAX_JOINT_STEP and h > _MIN_SPLIT:
            h *= 0.5
            continue
        if step > _JUMP:
            raise UnreachableError(
                "the orientation path cannot be followed within the joint limits "
                f"(a joint would jump {math.degrees(step):.0f}° near "
                f"{100 * f:.0f}% of the way); use path joint")
        fractions.append(f)
        joints.append(j)
        h = min(nominal, 2.0 * h)
    return joints, [along(f) for f in fractions]


def _pointing_path(q0: Quaternion, target: Quaternion) -> Callable[[float], Quaternion]:
    """A head's orientation path from ``q0`` to ``target``: the optical axis along its
    great circle, the roll about it (which the head cannot give: its free joint) turned
    evenly beside.  The geodesic of the whole orientation would move the optical axis off
    that circle wherever the roll differs: to a target upright behind, round the side
    instead of over the top.  Where the two axes are opposite (no one circle), the
    geodesic."""
    u, v = q0.rotate(_OPTICAL), target.rotate(_OPTICAL)
    normal = cross(u, v)
    sine, cosine = math.sqrt(dot(normal, normal)), dot(u, v)
    if sine < 1e-9 and cosine < 0.0:
        return partial(q0.slerp, target)
    angle = math.atan2(sine, cosine)
    turn = Quaternion.identity() if sine < 1e-12 else Quaternion.from_axis_angle(normal, angle)
    twist = (turn * q0).conjugate() * target  # about the optical axis (in the camera frame)
    roll = math.remainder(2.0 * math.atan2(twist.x, twist.w), 2.0 * math.pi)  # short way
    if sine < 1e-12:
        return lambda f: q0 * Quaternion.from_axis_angle(_OPTICAL, f * roll)
    return lambda f: (Quaternion.from_axis_angle(normal, f * angle) * q0
                      * Quaternion.from_axis_angle(_OPTICAL, f * roll))


def time_path(model: GimbalModel, mode: str, joints: Sequence[Joints],
              quats: Sequence[Quaternion], *, speed: float | None = None,
              speeds: Sequence[float | None] | None = None,
              pauses: Sequence[float] | None = None) -> PathMove:
    """Time a joint path as fast as the joint limits allow (time-optimal parameterisation).

    The path speed ṡ (joint-space length per second) is bounded at each
    sample by every joint's speed limit, the camera's ``speed`` (or the
    segment's own cap in ``speeds``), and the acceleration its curvature
    needs at that speed; then a backward pass (so it can always stop in time)
    and a forward pass (it starts from rest) bound how fast ṡ² may change,
    by the joints' acceleration limits.  The timed curve is then checked
    between the samples, and the segments it takes over a limit slowed, until
    none is (at most ``_CHECKS`` rounds).  Repeated samples are dropped;
    ``pauses[i]`` > 0 stops at sample i and stays that long (a dwell).

    Where a joint has a jerk limit the plan is a SmoothPathMove: on the C2
    curve through the samples, that timing averaged over ``jerk_window``; the
    checks then cover the jerk too, and ease the timing where it goes over
    (``_eased``); should the rounds run out, the plan is slowed uniformly.
    """
    pts, qs, caps, waits = _distinct(joints, quats, speeds, pauses, speed)
    if len(pts) == 1:  # already there: at most a pause
        return _standstill(mode, pts[0], qs[0], waits[0])
    window = jerk_window(model, pts)
    pts, qs, caps, waits = _refined(pts, qs, caps, waits, _curve(pts, qs) if window else None)
    if window:  # the average over the window rests a dwell's whole time once it has passed
        waits = [w + window if w > 0 else 0.0 for w in waits]
    path = _Path.through(pts, qs, caps, waits)
    curve = _curve(pts, qs) if window else None
    amax = [(min(j.max_accel, j.max_jerk * window) if window else j.max_accel) * _ACCEL_SHARE
            for j in model.joints]
    top = _ceilings(path, [j.max_speed for j in model.joints], amax)
    if curve is not None:
        top = _twist_ceilings(curve, [j.max_jerk * _TWIST_SHARE for j in model.joints], top)
    limits = [(j.max_speed, j.max_accel, j.max_jerk) for j in model.joints]
    grip = [1.0] * path.segments
    for _ in range(_CHECKS):
        sq = _swept(path, amax, top, grip)
        plan, spans = _timed(mode, path, sq, curve, window)
        too_fast, too_hard = _overshoots(plan, spans, limits)
        if not too_fast and not too_hard:
            break
        if window:
            top, grip = _eased(path, window, _lowered(top, sq, too_fast), grip, sq, too_hard)
        else:
            top = _lowered(top, sq, {i: max(too_fast.get(i, 0.0), too_hard.get(i, 0.0))
                                     for i in too_fast.keys() | too_hard.keys()})
    else:
        if window:  # the rounds ran out: slowed uniformly by its worst overshoot (ṡ²'s ratio)
            worst = max((*too_fast.values(), *too_hard.values()))
            plan = plan.stretched(plan.duration * math.sqrt(worst) / _SLOWDOWN)
    return plan


def jerk_window(model: GimbalModel, points: Sequence[Joints] = ()) -> float:
    """The seconds a jerk-limited path's timing is averaged over (zero when no joint has a
    jerk limit): the longest any joint takes to ramp its acceleration from zero to what
    it can use, its limit a, or on a path through ``points`` too short to reach that,
    the peak of the time-optimal profile over the joint's range d on it: (d/2j)^⅓.

    The timing then accelerates a joint at most j times the window, so that the
    average ramps it within the jerk limit.
    """
    ramps = [j.max_accel / j.max_jerk for j in model.joints]
    if points:
        ramps = [min(r, ((max(p[k] for p in points) - min(p[k] for p in points))
                         / (2.0 * j.max_jerk)) ** (1 / 3))
                 for k, (r, j) in enumerate(zip(ramps, model.joints, strict=True))]
    return max(ramps, default=0.0)


def _standstill(mode: str, point: Joints, quat: Quaternion, wait: float) -> PathMove:
    """The plan of a path with nothing to move: the one sample, held ``wait`` s if > 0."""
    count = 2 if wait > 0 else 1
    return PathMove(mode, (0.0, wait)[:count], (point,) * count, (quat,) * count,
                    (0.0,) * count, ((0.0, 0.0, 0.0),) * count)


@dataclass(frozen=True, slots=True)
class _Path:
    """A path to time: its distinct samples, what is asked at each, and its shape.

    ``caps[i]`` is the camera's speed cap on segment i (None: no cap) and
    ``waits[i]`` the dwell at sample i; ``lengths[i]`` and ``dirs[i]`` are
    segment i's joint-space length and unit direction, ``tangents[i]`` and
    ``bends[i]`` the path's direction and curvature at sample i.
    """

    points: Sequence[Joints]
    quats: Sequence[Quaternion]
    caps: Sequence[float | None]
    waits: Sequence[float]
    lengths: Sequence[float]
    dirs: Sequence[tuple[float, ...]]
    tangents: Sequence[tuple[float, ...]]
    bends: Sequence[tuple[float, ...]]

    @classmethod
    def through(cls, points: Sequence[Joints], quats: Sequence[Quaternion],
                caps: Sequence[float | None], waits: Sequence[float]) -> _Path:
        """The path through ``points`` (at least two, none repeated), its shape measured."""
        n = len(points) - 1
        lengths = [_length(points[i], points[i + 1]) for i in range(n)]
        dirs = [tuple((points[i + 1][k] - points[i][k]) / lengths[i] for k in range(3))
                for i in range(n)]
        turns = [_turn_at(dirs, lengths, i) for i in range(n + 1)]
        return cls(points, quats, caps, waits, lengths, dirs, [t for t, _ in turns],
                   [b for _, b in turns])

    @property
    def segments(self) -> int:
        """How many segments the path has (one fewer than samples)."""
        return len(self.points) - 1


def _turn_at(dirs: Sequence[tuple[float, ...]], lengths: Sequence[float],
             i: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The path's tangent and curvature at sample ``i`` of a path of segments ``dirs``.

    The tangent is the mean of the directions either side, the curvature their
    change over the mean length of the two segments; at an end the path is
    straight (its end segment's direction, no curvature).
    """
    n = len(dirs)
    before, after = dirs[max(i - 1, 0)], dirs[min(i, n - 1)]
    inside = 0 < i < n
    span = 0.5 * (lengths[i - 1] + lengths[i]) if inside else 1.0
    tangent = tuple(0.5 * (a + b) for a, b in zip(before, after, strict=True))
    bend = tuple((b - a) / span if inside else 0.0 for a, b in zip(before, after, strict=True))
    return tangent, bend


def _ceilings(path: _Path, vmax: Sequence[float], amax: Sequence[float]) -> list[float]:
    """The largest ṡ² at each sample; zero where the path stops (its ends and its dwells)."""
    n = path.segments
    return [0.0 if i in (0, n) or path.waits[i] > 0 else _ceiling(path, i, vmax, amax)
            for i in range(n + 1)]


def _ceiling(path: _Path, i: int, vmax: Sequence[float], amax: Sequence[float]) -> float:
    """The largest ṡ² at inner sample ``i``: within every joint's speed limit, within its
    (planning share of the) acceleration limit on the curvature alone, and within the camera
    speed caps of the segments either side."""
    x = math.inf
    for k in range(3):
        if path.tangents[i][k]:
            r = vmax[k] / path.tangents[i][k]  # r * r: inf, not OverflowError, for a tiny tangent
            x = min(x, r * r)
        if path.bends[i][k]:
            x = min(x, amax[k] / abs(path.bends[i][k]))
    for seg in (i - 1, i):
        cap = path.caps[seg]
        if cap is not None:
            turn = path.quats[seg].angle_to(path.quats[seg + 1]) / path.lengths[seg]
            if turn > 0:
                x = min(x, (cap / turn) ** 2)
    return x


def _twist_ceilings(curve: Curve, jmax: Sequence[float], top: Sequence[float]) -> list[float]:
    """The ceilings ``top`` of a jerk-limited plan, lowered so that the curve's third
    derivative on the segments either side of each sample asks no joint for more than
    its share ``jmax`` of its jerk limit at speed ṡ: jerk = d³q/ds³·ṡ³ there, as the
    acceleration is curvature·ṡ² (where the path turns sharply, next to the lock)."""
    lowered = list(top)
    for i in range(1, len(curve.knots) - 1):
        for twist in curve.twists[i - 1:i + 1]:
            for k in range(3):
                if twist[k]:
                    lowered[i] = min(lowered[i], (jmax[k] / abs(twist[k])) ** (2 / 3))
    return lowered


def _swept(path: _Path, amax: Sequence[float], top: Sequence[float],
           grip: Sequence[float]) -> list[float]:
    """ṡ² at each sample: at most ``top``, able to slow down for what comes (the backward
    pass), from rest and accelerating within the joint limits (the forward pass), on
    each segment with at most its share ``grip[i]`` of the path acceleration they allow."""
    n = path.segments
    sq = list(top)
    for i in range(n - 1, -1, -1):
        room = _sq_room(path, amax, i, sq[i + 1], -1.0) * grip[i]
        sq[i] = min(sq[i], sq[i + 1] + room * path.lengths[i])
    sq[0] = 0.0
    for i in range(n):
        sq[i + 1] = min(sq[i + 1], sq[i] + _sq_room(path, amax, i, sq[i], 1.0) * grip[i]
                        * path.lengths[i])
    return sq


def _sq_room(path: _Path, amax: Sequence[float], seg: int, x: float, sign: float) -> float:
    """The largest change of ṡ² per unit length on segment ``seg`` at ṡ² = x (sign: +1
    speeding up, -1 slowing down): joint acceleration = direction·s̈ + curvature·ṡ²."""
    best = math.inf
    for k in range(3):
        t = path.dirs[seg][k]
        if t:
            c = 0.5 * (path.bends[seg][k] + path.bends[seg + 1][k])
            room = amax[k] - sign * math.copysign(1.0, t) * c * x
            best = min(best, max(room, 0.0) / abs(t))
    return 2.0 * best


def _curve(points: Sequence[Joints], quats: Sequence[Quaternion]) -> Curve:
    """The C2 curve through ``points`` (distinct), meaning ``quats`` there."""
    knots = [0.0]
    for a, b in itertools.pairwise(points):
        knots.append(knots[-1] + _length(a, b))
    columns = [_natural_bends(knots, [p[k] for p in points]) for k in range(3)]
    bends = tuple(zip(columns[0], columns[1], columns[2], strict=True))
    twists = tuple(_trio([(b[k] - a[k]) / (x1 - x0) for k in range(3)])
                   for a, b, x0, x1 in zip(bends, bends[1:], knots, knots[1:], strict=False))
    return Curve(tuple(knots), tuple(points), tuple(quats), bends, twists)


def _timed(mode: str, path: _Path, sq: Sequence[float], curve: Curve | None = None,
           window: float = 0.0) -> tuple[PathMove, list[tuple[float, float]]]:
    """The plan of ṡ² ``sq`` at the samples, and when its timing moves on each segment;
    with a ``curve``, on it and averaged over ``window`` (a SmoothPathMove).

    A dwell is a zero-length segment at its sample, before the move on.
    MotionError if the plan would take more than ``MAX_DURATION_S``.
    """
    rates = [math.sqrt(max(v, 0.0)) for v in sq]
    times, samples, speeds = [0.0], [0], [0.0]
    spans = []
    for i in range(path.segments + 1):
        if path.waits[i] > 0:
            times.append(times[-1] + path.waits[i])
            samples.append(i)
            speeds.append(0.0)
        if i < path.segments:
            times.append(times[-1] + 2.0 * path.lengths[i] / (rates[i] + rates[i + 1]))
            spans.append((times[-2], times[-1]))
            samples.append(i + 1)
            speeds.append(rates[i + 1])
    plan = PathMove(mode, tuple(times), tuple(path.points[i] for i in samples),
                    tuple(path.quats[i] for i in samples), tuple(speeds),
                    tuple(_unit(path.tangents[i]) for i in samples))
    if curve is not None:
        plan = SmoothPathMove.over(plan, curve, window)
    check_within_a_day(plan.duration)
    return plan, spans


def _overshoots(plan: PathMove, spans: Sequence[tuple[float, float]],
                limits: Sequence[tuple[float, float, float]],
                ) -> tuple[dict[int, float], dict[int, float]]:
    """The segments on which ``plan`` goes over a joint's speed limit, and those on which
    it goes over its acceleration or jerk limit, each with how far: the largest ratio of
    speed², acceleration or jerk^⅔ to its limit's (ṡ² scales them alike), checked at
    ``_checks``."""
    speed: dict[int, float] = {}
    motion: dict[int, float] = {}
    for t, segments in _checks(plan, spans):
        state, jerk = plan.motion(t) if isinstance(plan, SmoothPathMove) else (plan.state(t),
                                                                                ZERO)
        fast = max((state.velocity[k] / v) ** 2 for k, (v, _, _) in enumerate(limits))
        hard = max(max(abs(state.acceleration[k]) / a, (abs(jerk[k]) / j) ** (2 / 3))
                   for k, (_, a, j) in enumerate(limits))
        for over, found in ((fast, speed), (hard, motion)):
            if over > 1.0 + _OVER_TOLERANCE:
                for i in segments:
                    found[i] = max(found.get(i, 1.0), over)
    return speed, motion


def _checks(plan: PathMove,
            spans: Sequence[tuple[float, float]]) -> list[tuple[float, range]]:
    """When ``plan`` is checked, each time with the segments an overshoot then is put down to.

    A PathMove: at ``_CHECK_FRACTIONS`` of each segment's time ``spans[i]``, the segment
    itself.  A SmoothPathMove: just inside both ends of each piece of time between its
    timing's sample times and those a window later (on each piece the averaged timing has
    one jerk, where the joints' jerk peaks), and every ``_JERK_CHECK_STEP`` between; the
    segments its timing moved on over the window before (what the average is taken over).
    """
    if not isinstance(plan, SmoothPathMove):
        return [(t0 + f * (t1 - t0) * (1 - _END_SHORT), range(i, i + 1))
                for i, (t0, t1) in enumerate(spans) for f in _CHECK_FRACTIONS]
    ends = [t1 for _, t1 in spans]
    edges = sorted({*plan.times, *(t + plan.window for t in plan.times)})
    checks = []
    for a, b in itertools.pairwise(edges):
        count = max(1, math.ceil((b - a) / _JERK_CHECK_STEP))
        for m in range(count + 1):
            t = a + (b - a) * (_PIECE_INSIDE + (1 - 2 * _PIECE_INSIDE) * m / count)
            first = min(bisect.bisect_left(ends, t - plan.window), len(ends) - 1)
            checks.append((t, range(first, min(bisect.bisect_left(ends, t), len(ends) - 1) + 1)))
    return checks


def _lowered(top: Sequence[float], sq: Sequence[float], overs: dict[int, float]) -> list[float]:
    """The ceilings ``top`` lowered at both ends of each segment in ``overs``: below the
    ṡ² ``sq`` it was timed at by its overshoot and ``_SLOWDOWN``."""
    lowered = list(top)
    for i, over in overs.items():
        lowered[i] = min(lowered[i], sq[i] * _SLOWDOWN / over)
        lowered[i + 1] = min(lowered[i + 1], sq[i + 1] * _SLOWDOWN / over)
    return lowered


def _eased(path: _Path, window: float, top: Sequence[float], grip: Sequence[float],
           sq: Sequence[float], overs: dict[int, float]) -> tuple[list[float], list[float]]:
    """The ceilings ``top`` and acceleration shares ``grip`` of a jerk-limited plan, eased
    where it went over a limit.

    In each run of segments in ``overs``, the worst overshoot's window (the
    segments with the run's largest) is eased by what the speed ṡ² ``sq``
    does there.  At a peak or a dip the timing turns its acceleration round
    within a window, which the average ramps faster than the jerk allows:
    the extremum becomes a plateau a window long (cruising there, the average
    ramps its acceleration to zero and on, each ramp within the limit).  While
    it speeds up or slows down, the path's bends add to the jerk of the
    acceleration: the window's share of it is cut by the overshoot.  Cruising,
    the speed is cut by it.  All with ``_SLOWDOWN``.
    """
    lowered, eased = list(top), list(grip)
    for run in _runs(sorted(overs)):
        worst = max(overs[i] for i in run)
        first = min(i for i in run if overs[i] == worst)
        last = max(i for i in run if overs[i] == worst) + 1
        inner = sq[first + 1:last] or [0.0]
        moving = [x for x in sq[first:last + 1] if x > 0]
        if max(inner) > max(sq[first], sq[last]):
            lo, hi, level = _plateau(path, window, sq, inner.index(max(inner)) + first + 1, max)
            level *= _SLOWDOWN
            # The peak's flanks above the plateau too: no rise above it on the way in or out.
            while lo > 0 and level < sq[lo - 1] <= sq[lo]:
                lo -= 1
            while hi < len(sq) - 1 and level < sq[hi + 1] <= sq[hi]:
                hi += 1
        elif min(inner) < min(sq[first], sq[last]) and min(inner) > 0:
            lo, hi, level = _plateau(path, window, sq, inner.index(min(inner)) + first + 1, min)
            level *= _SLOWDOWN
        elif min(moving) < max(moving) * _SLOWDOWN:
            for i in range(first, last):
                # (worst is a ratio of ṡ²: jerk^⅔), at most halved a round
                eased[i] *= max(0.5, _SLOWDOWN / worst ** 1.5)
            continue
        else:
            lo, hi, level = first, last, min(moving) / worst * _SLOWDOWN
        for i in range(lo, hi + 1):
            lowered[i] = min(lowered[i], level)
    return lowered, eased


def _runs(indices: Sequence[int]) -> list[list[int]]:
    """``indices`` (sorted) in runs of consecutive ones."""
    runs: list[list[int]] = []
    for i in indices:
        if runs and runs[-1][-1] == i - 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return runs


def _plateau(path: _Path, window: float, sq: Sequence[float], at: int,
             pick: Callable[[float, float], float]) -> tuple[int, int, float]:
    """(first sample, last sample, ṡ²) of the plateau a window long around the speed's
    extremum at sample ``at``: grown a sample at a time on the side ``pick`` prefers
    (``max``: the faster, so a peak is cut as little as it must; ``min``: the slower), at
    the lowest ṡ² it spans but where the path stops (its ends, its dwells)."""
    lo = hi = at
    level = sq[at]
    n = path.segments
    while lo > 0 or hi < n:
        length = sum(path.lengths[lo:hi])
        if level > 0 and length >= window * math.sqrt(level):
            break
        left = sq[lo - 1] if lo > 0 else None
        right = sq[hi + 1] if hi < n else None
        if right is None or (left is not None and pick(left, right) == left):
            lo -= 1
        else:
            hi += 1
        level = min(level, *(x for x in (sq[lo], sq[hi]) if x > 0))
    return lo, hi, level


def _distinct(joints: Sequence[Joints], quats: Sequence[Quaternion],
              speeds: Sequence[float | None] | None, pauses: Sequence[float] | None,
              speed: float | None) -> tuple[list[Joints], list[Quaternion],
                                            list[float | None], list[float]]:
    """The samples without repeats (a repeat is no motion: its pause is kept)."""
    pts, qs, caps, waits = [joints[0]], [quats[0]], [], [pauses[0] if pauses else 0.0]
    for i in range(1, len(joints)):
        wait = pauses[i] if pauses else 0.0
        if _length(joints[i], pts[-1]) <= _SAME and len(pts) > 1:
            pts[-1], qs[-1] = joints[i], quats[i]  # (the last sample stays exact)
            waits[-1] += wait
            continue
        if _length(joints[i], pts[-1]) <= _SAME:
            waits[-1] += wait
            continue
        pts.append(joints[i])
        qs.append(quats[i])
        cap = speeds[i - 1] if speeds is not None else None
        caps.append(cap if speed is None or (cap is not None and cap < speed) else speed)
        waits.append(wait)
    return pts, qs, caps, waits


def _refined(pts: list[Joints], qs: list[Quaternion], caps: list[float | None],
             waits: list[float], curve: Curve | None = None,
             ) -> tuple[list[Joints], list[Quaternion], list[float | None], list[float]]:
    """Short paths split evenly into at least ``_MIN_SEGMENTS`` segments (nothing to time
    between two samples at rest): on straight lines between the samples, or on ``curve``
    (a jerk-limited plan's, whose third derivative the corners of lines would make large)."""
    n = len(pts) - 1
    if n == 0 or n >= _MIN_SEGMENTS:
        return pts, qs, caps, waits
    parts = math.ceil(_MIN_SEGMENTS / n)
    out_p, out_q, out_c, out_w = [pts[0]], [qs[0]], [], [waits[0]]
    for i in range(n):
        a, b = pts[i], pts[i + 1]
        for step in range(1, parts + 1):
            f = step / parts
            if curve is None or step == parts:
                out_p.append((a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f,
                              a[2] + (b[2] - a[2]) * f))
            else:
                knots = curve.knots
                out_p.append(curve.at(knots[i] + f * (knots[i + 1] - knots[i]))[0])
            out_q.append(qs[i].slerp(qs[i + 1], f))
            out_c.append(caps[i])
            out_w.append(waits[i + 1] if step == parts else 0.0)
    return out_p, out_q, out_c, out_w
