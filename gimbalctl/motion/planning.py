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
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gimbalctl.config.rig import PATHS
from gimbalctl.errors import MotionError, UnreachableError
from gimbalctl.mechanism.kinematics import GimbalModel, Joints
from gimbalctl.motion.trajectory import JointState, Plan, capped_joint_move, check_within_a_day
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.targets import Absolute, Euler, JointAngles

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
        for i in range(len(self.times) - 1):
            for f in (0.0, 0.5):
                values = of(self.state(self.times[i] + f * (self.times[i + 1] - self.times[i])))
                for k in range(3):
                    peak[k] = max(peak[k], abs(values[k]))
        return peak[0], peak[1], peak[2]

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
        return PathMove(self.mode, tuple(t * k for t in self.times), self.joints, self.quats,
                        tuple(r / k for r in self.rates), self.slopes)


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
    orientation path for holding an outer joint still next to the lock.  An
    orientation path starts from rest: from a moving start the move blends on
    the joint path instead.  Raises UnreachableError before anything moves
    when the target is out of reach, or (mode 'orientation') when the geodesic
    leaves the joint limits.
    """
    if mode not in PATHS:
        raise ValueError(f"path mode {mode!r}: expected one of {', '.join(PATHS)}")
    state = _joint_state(start)
    final = model.solve(target, state.position)  # out of reach: say so before any path
    if mode == "orientation" and state.at_rest:
        samples, quats = orientation_path(model, state.position, target, hold_tolerance)
        plan = time_path(model, "orientation", samples, quats, speed=speed)
        return _stretched(plan, duration) if duration is not None else plan
    return plan_joint_move(model, state, final, speed=speed, duration=duration)


def plan_to(model: GimbalModel, start: JointState, target: Absolute, *, mode: str,
            hold_tolerance: float, speed: float | None = None,
            duration: float | None = None) -> Plan:
    """A move from ``start`` to any target: joint angles on the joint path, an
    orientation (a quaternion, Euler angles in the mechanism's order) by ``mode``."""
    if isinstance(target, JointAngles):
        return plan_joint_move(model, start, target.radians, speed=speed, duration=duration)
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

    def solve(f: float, near: Joints) -> Joints:
        # The hold allowance tapers to zero over the last quarter, so the path
        # meets the exact final solution without a step.
        try:
            return model.solve(q0.slerp(target, f), near,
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
    return joints, [q0.slerp(target, f) for f in fractions]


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
    """
    pts, qs, caps, waits = _refined(*_distinct(joints, quats, speeds, pauses, speed))
    if len(pts) == 1:  # already there: at most a pause
        return _standstill(mode, pts[0], qs[0], waits[0])
    path = _Path.through(pts, qs, caps, waits)
    amax = [j.max_accel * _ACCEL_SHARE for j in model.joints]
    top = _ceilings(path, [j.max_speed for j in model.joints], amax)
    limits = [(j.max_speed, j.max_accel) for j in model.joints]
    for _ in range(_CHECKS):
        sq = _swept(path, amax, top)
        plan, spans = _timed(mode, path, sq)
        overs = _overshoots(plan, spans, limits)
        if not overs:
            break
        top = _lowered(top, sq, overs)
    return plan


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


def _swept(path: _Path, amax: Sequence[float], top: Sequence[float]) -> list[float]:
    """ṡ² at each sample: at most ``top``, able to slow down for what comes (the backward
    pass), from rest and accelerating within the joint limits (the forward pass)."""
    n = path.segments
    sq = list(top)
    for i in range(n - 1, -1, -1):
        sq[i] = min(sq[i], sq[i + 1] + _sq_room(path, amax, i, sq[i + 1], -1.0) * path.lengths[i])
    sq[0] = 0.0
    for i in range(n):
        sq[i + 1] = min(sq[i + 1], sq[i] + _sq_room(path, amax, i, sq[i], 1.0) * path.lengths[i])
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


def _timed(mode: str, path: _Path,
           sq: Sequence[float]) -> tuple[PathMove, list[tuple[float, float]]]:
    """The plan of ṡ² ``sq`` at the samples, and when it moves on each segment.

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
    check_within_a_day(plan.duration)
    return plan, spans


def _overshoots(plan: PathMove, spans: Sequence[tuple[float, float]],
                limits: Sequence[tuple[float, float]]) -> dict[int, float]:
    """The segments on which ``plan`` goes over a joint limit, each with how far: the
    largest ratio of a joint's speed² or acceleration to its limit's, checked at
    ``_CHECK_FRACTIONS`` of the segment's time ``spans[i]``."""
    overs = {}
    for i, (t0, t1) in enumerate(spans):
        over = 1.0
        for f in _CHECK_FRACTIONS:
            state = plan.state(t0 + f * (t1 - t0) * (1 - _END_SHORT))
            for k, (v, a) in enumerate(limits):
                over = max(over, (state.velocity[k] / v) ** 2, abs(state.acceleration[k]) / a)
        if over > 1.0 + _OVER_TOLERANCE:
            overs[i] = over
    return overs


def _lowered(top: Sequence[float], sq: Sequence[float], overs: dict[int, float]) -> list[float]:
    """The ceilings ``top`` lowered at both ends of each segment in ``overs``: below the
    ṡ² ``sq`` it was timed at by its overshoot and ``_SLOWDOWN``."""
    lowered = list(top)
    for i, over in overs.items():
        lowered[i] = min(lowered[i], sq[i] * _SLOWDOWN / over)
        lowered[i + 1] = min(lowered[i + 1], sq[i + 1] * _SLOWDOWN / over)
    return lowered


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
             waits: list[float]) -> tuple[list[Joints], list[Quaternion],
                                          list[float | None], list[float]]:
    """Short paths split evenly into at least ``_MIN_SEGMENTS`` segments (nothing to time
    between two samples at rest)."""
    n = len(pts) - 1
    if n == 0 or n >= _MIN_SEGMENTS:
        return pts, qs, caps, waits
    parts = math.ceil(_MIN_SEGMENTS / n)
    out_p, out_q, out_c, out_w = [pts[0]], [qs[0]], [], [waits[0]]
    for i in range(n):
        a, b = pts[i], pts[i + 1]
        for step in range(1, parts + 1):
            f = step / parts
            out_p.append((a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f,
                          a[2] + (b[2] - a[2]) * f))
            out_q.append(qs[i].slerp(qs[i + 1], f))
            out_c.append(caps[i])
            out_w.append(waits[i + 1] if step == parts else 0.0)
    return out_p, out_q, out_c, out_w
