"""Motion planning: paths in quaternion or joint space, timed to the joint limits.

A move is planned as a path of joint samples and then timed.

- An *orientation* path follows the geodesic (slerp) from the current
  orientation to the target; every sample is solved near the previous one, so
  the joints never flip, and samples are added where the joints move fast
  (next to gimbal lock a small turn of the camera needs a large turn of the
  outer joints).
- A *joint* path moves all joints together in a straight line from the
  current joints to the target's solution (as PTZ heads do): often faster
  near the lock, but the camera does not turn about a fixed axis.
- *auto* plans both and keeps the faster.

Timing gives each segment of the path the shortest duration that keeps every
joint within its speed limit, the camera within the requested speed, and every
change of joint velocity within the acceleration limits (a forward and a
backward pass, as in time-optimal path parameterisation).  So where a path
passes close to the singularity and the joint rates grow, the motion slows
there instead of the joints jumping.  The last sample of every path is the
target's exact solution.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

from gimbalctl import spline
from gimbalctl.errors import MotionError, UnreachableError
from gimbalctl.kinematics import GimbalModel, Joints
from gimbalctl.quaternion import Quaternion
from gimbalctl.trajectory import JointState

PATH_MODES = ("auto", "orientation", "joint")

_STEP = math.radians(1.0)  # a path sample every degree of camera turn, refined below
_MAX_JOINT_STEP = math.radians(1.0)  # refine until no joint steps further between samples
_MIN_SPLIT = 1e-7  # fraction of the path below which a segment is not split again
_JUMP = math.radians(20.0)  # a step this large after refining is a discontinuity
_MIN_DT = 1e-4  # s: no segment shorter than this (a standstill still takes time)
_LONGEST = 86400.0  # s: a move longer than a day is an input mistake


@dataclass(frozen=True, slots=True)
class Trajectory:
    """A timed joint path: ``joints[i]`` at ``times[i]``, a cubic spline in between.

    ``accels[i]`` holds segment i's joint accelerations at its start and end
    (the spline's second derivatives, rad/s²); ``quats[i]`` is the camera
    orientation the path means at sample i (for telemetry: the orientation
    error of what the servos do).
    """

    mode: str
    times: tuple[float, ...]
    joints: tuple[Joints, ...]
    quats: tuple[Quaternion, ...]
    accels: tuple[tuple[Joints, Joints], ...]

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
        """The fastest each joint turns along the path, rad/s."""
        peak = [0.0, 0.0, 0.0]
        for i, (start, end) in enumerate(self.accels):
            h = self.times[i + 1] - self.times[i]
            a, b = self.joints[i], self.joints[i + 1]
            for j in range(3):
                peak[j] = max(peak[j], spline.peak_speed(a[j], b[j], start[j], end[j], h))
        return peak[0], peak[1], peak[2]

    @property
    def peak_accels(self) -> Joints:
        """The largest acceleration of each joint along the path, rad/s² (at a sample)."""
        peak = [0.0, 0.0, 0.0]
        for start, end in self.accels:
            for j in range(3):
                peak[j] = max(peak[j], abs(start[j]), abs(end[j]))
        return peak[0], peak[1], peak[2]

    def sample(self, t: float) -> Joints:
        """The joint goals at time ``t`` (clamped to the ends)."""
        i, f = self._locate(t)
        if i == len(self.accels) or f == 0.0:
            return self.joints[i]  # a sample exactly, not its rounding
        h = self.times[i + 1] - self.times[i]
        (a1, a2, a3), (b1, b2, b3) = self.accels[i]
        p, q = self.joints[i], self.joints[i + 1]
        tau = f * h
        return (spline.position(p[0], q[0], a1, b1, h, tau),
                spline.position(p[1], q[1], a2, b2, h, tau),
                spline.position(p[2], q[2], a3, b3, h, tau))

    def state(self, t: float) -> JointState:
        """Position, velocity and acceleration at ``t`` (at rest at the ends)."""
        i, f = self._locate(t)
        if i == len(self.accels) or (f == 0.0 and t <= 0.0):
            return JointState(self.joints[i])
        h = self.times[i + 1] - self.times[i]
        tau = f * h
        p, q = self.joints[i], self.joints[i + 1]
        start, end = self.accels[i]
        pos = self.sample(t)
        vel = tuple(spline.velocity(p[k], q[k], start[k], end[k], h, tau) for k in range(3))
        acc = tuple(start[k] + (end[k] - start[k]) * f for k in range(3))
        return JointState(pos, (vel[0], vel[1], vel[2]), (acc[0], acc[1], acc[2]))

    def orientation(self, t: float) -> Quaternion:
        """The camera orientation the path means at time ``t``."""
        i, f = self._locate(t)
        if i == len(self.accels):
            return self.quats[-1]
        # How far along the segment the joints are (the spline is not linear in time).
        p, q = self.joints[i], self.joints[i + 1]
        j = max(range(3), key=lambda k: abs(q[k] - p[k]))
        if q[j] != p[j]:
            f = min(1.0, max(0.0, (self.sample(t)[j] - p[j]) / (q[j] - p[j])))
        return self.quats[i].slerp(self.quats[i + 1], f)

    def _locate(self, t: float) -> tuple[int, float]:
        """The segment at time ``t`` and how far along it in time (past the end: the end)."""
        times = self.times
        if t <= 0.0:
            return 0, 0.0
        if t >= times[-1]:
            return len(times) - 1, 0.0
        i = bisect.bisect_right(times, t) - 1
        return i, (t - times[i]) / (times[i + 1] - times[i])


def plan_move(model: GimbalModel, start: Sequence[float], target: Quaternion, *,
              mode: str = "auto", speed: float | None = None, duration: float | None = None,
              hold_tolerance: float = 1e-9) -> Trajectory:
    """Plan a move from joints ``start`` to orientation ``target``.

    ``speed`` caps the camera's angular speed (rad/s); ``duration`` stretches
    the move to last that long (MotionError if the limits need longer).
    ``hold_tolerance`` is the orientation error (rad) allowed along an
    orientation path for holding an outer joint still next to the lock.
    Raises UnreachableError before anything moves when the target is out of
    reach, or (mode 'orientation') when the geodesic leaves the joint limits.
    """
    if mode not in PATH_MODES:
        raise ValueError(f"path mode {mode!r}: expected one of {', '.join(PATH_MODES)}")
    start_j = (float(start[0]), float(start[1]), float(start[2]))
    final = model.solve(target, start_j)  # out of reach: say so before any path is tried
    plans: list[Trajectory] = []
    if mode in ("orientation", "auto"):
        try:
            samples, quats = orientation_path(model, start_j, target, hold_tolerance)
            plans.append(time_path(model, "orientation", samples, quats, speed))
        except UnreachableError:
            if mode == "orientation":
                raise
    if mode in ("joint", "auto"):
        samples = joint_path(start_j, final)
        quats = [model.forward(j) for j in samples]
        plans.append(time_path(model, "joint", samples, quats, speed))
    best = min(plans, key=lambda p: p.duration)
    if duration is not None:
        best = stretch(best, duration)
    return best


def plan_joint_move(model: GimbalModel, start: Sequence[float], goal: Sequence[float], *,
                    speed: float | None = None, duration: float | None = None) -> Trajectory:
    """A synchronised joint move to explicit joint goals (radians)."""
    start_j = (float(start[0]), float(start[1]), float(start[2]))
    goal_j = (float(goal[0]), float(goal[1]), float(goal[2]))
    model.check_limits(goal_j)
    samples = joint_path(start_j, goal_j)
    plan = time_path(model, "joint", samples, [model.forward(j) for j in samples], speed)
    return stretch(plan, duration) if duration is not None else plan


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


def joint_path(start: Joints, goal: Joints, segments: int = 64) -> list[Joints]:
    """Evenly spaced samples of the straight line in joint space."""
    (a1, a2, a3), (b1, b2, b3) = start, goal
    return [(a1 + (b1 - a1) * f, a2 + (b2 - a2) * f, a3 + (b3 - a3) * f)
            for f in (i / segments for i in range(segments + 1))]


def time_path(model: GimbalModel, mode: str, joints: Sequence[Joints],
              quats: Sequence[Quaternion], speed: float | None,
              min_dts: Sequence[float] | None = None) -> Trajectory:
    """Time a joint path to the model's speed and acceleration limits.

    Each segment moves its joints at constant velocity; a segment's duration
    is raised until every joint is within its speed, the camera within
    ``speed``, and each velocity change at a sample (including the start and
    the stop at rest) within the acceleration limit over the time around it.
    ``min_dts`` gives each segment a shortest duration (keyframe timing).
    """
    vmax = [j.max_speed for j in model.joints]
    amax = [j.max_accel for j in model.joints]
    n = len(joints) - 1
    deltas = [tuple(joints[i + 1][j] - joints[i][j] for j in range(3)) for i in range(n)]
    dts = []
    for i in range(n):
        dt = max(abs(deltas[i][j]) / vmax[j] for j in range(3))
        if speed is not None:
            dt = max(dt, quats[i].angle_to(quats[i + 1]) / speed)
        dts.append(max(dt, _MIN_DT, min_dts[i] if min_dts else 0.0))

    def required(delta: float, v_prev: float, dt_prev: float, a: float) -> float:
        # Smallest dt with |delta/dt - v_prev| <= a (dt_prev + dt) / 2 (see module doc).
        if delta == 0.0:
            c = 0.5 * a * dt_prev - abs(v_prev)
            return 0.0 if c >= 0 else 2.0 * -c / a  # enough time to stop from v_prev
        same = v_prev * delta > 0
        c = 0.5 * a * dt_prev + (abs(v_prev) if same else -abs(v_prev))
        return (-c + math.sqrt(c * c + 2.0 * a * abs(delta))) / a

    for _ in range(100):
        changed = False
        for order in (range(n), range(n - 1, -1, -1)):
            forward = order.step == 1
            for i in order:
                k = i - 1 if forward else i + 1
                prev_dt = dts[k] if 0 <= k < n else 0.0
                need = dts[i]
                for j in range(3):
                    v_prev = deltas[k][j] / dts[k] if 0 <= k < n else 0.0
                    need = max(need, required(deltas[i][j], v_prev, prev_dt, amax[j]))
                if need > dts[i] * (1 + 1e-12):
                    dts[i] = need
                    changed = True
        if not changed:
            break
    times = [0.0]
    for dt in dts:
        times.append(times[-1] + dt)
    plan = Trajectory(mode, tuple(times), tuple(joints), tuple(quats),
                      _spline_accels(times, joints, deltas))
    # The spline may overshoot the per-segment bounds a little: slow it uniformly
    # (speeds scale with 1/k, accelerations with 1/k²) until every joint is within.
    slower = 1.0
    for j, (v, a) in enumerate(zip(plan.peak_rates, plan.peak_accels, strict=True)):
        slower = max(slower, v / vmax[j], math.sqrt(a / amax[j]))
    return _checked(_scaled(plan, slower) if slower > 1.0 + 1e-12 else plan)


def _checked(plan: Trajectory) -> Trajectory:
    """``plan`` if it ends within a day; MotionError (a speed or duration too extreme)."""
    if not plan.duration <= _LONGEST:
        raise MotionError(f"the move would take {plan.duration:.3g} s: more than a day "
                          "(is --speed or --duration what you meant?)")
    return plan


def _spline_accels(times: Sequence[float], joints: Sequence[Joints],
                   deltas: Sequence[tuple[float, ...]]) -> tuple[tuple[Joints, Joints], ...]:
    """Each segment's spline accelerations at its ends.

    The path is cut at standstills (segments where no joint moves, as in a
    dwell): each moving stretch gets its own spline, at rest at both ends.
    """
    n = len(deltas)
    accels: list[tuple[Joints, Joints]] = [((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))] * n
    i = 0
    while i < n:
        if not any(deltas[i]):
            i += 1
            continue
        end = i
        while end < n and any(deltas[end]):
            end += 1
        span = times[i:end + 1]
        per_joint = [spline.rest_accelerations(span, [p[j] for p in joints[i:end + 1]])
                     for j in range(3)]
        for k in range(end - i):
            accels[i + k] = ((per_joint[0][k], per_joint[1][k], per_joint[2][k]),
                             (per_joint[0][k + 1], per_joint[1][k + 1], per_joint[2][k + 1]))
        i = end
    return tuple(accels)


def _scaled(plan: Trajectory, k: float) -> Trajectory:
    """The same path taking ``k`` times as long."""
    slow = 1.0 / (k * k)

    def scale(a: Joints) -> Joints:
        return a[0] * slow, a[1] * slow, a[2] * slow

    return Trajectory(plan.mode, tuple(t * k for t in plan.times), plan.joints, plan.quats,
                      tuple((scale(start), scale(end)) for start, end in plan.accels))


def stretch(plan: Trajectory, duration: float) -> Trajectory:
    """The same path, uniformly slowed to last ``duration`` seconds."""
    if not math.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration}")
    if duration < plan.duration * (1 - 1e-9):
        raise MotionError(f"cannot finish in {duration:g} s: the joint limits need at least "
                          f"{plan.duration:.2f} s")
    return _checked(_scaled(plan, duration / plan.duration)) if plan.duration > 0 else plan

