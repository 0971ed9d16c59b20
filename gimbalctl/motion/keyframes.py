"""Keyframe moves for camera rigs: a smooth spline through orientations.

The curve through the keyframes is Shoemake's squad (spherical quadrangle
interpolation), which, unlike a chain of slerps, does not stop turning or
kink at each keyframe: the camera's angular velocity is continuous through
them.  Each keyframe says when to arrive (``time`` after the previous one, or
the camera ``speed`` to get there) and how long to ``dwell``.  The curve is
sampled, solved near the previous joints like any orientation path, and timed
to the joint limits with the keyframe timing as the fastest allowed; a dwell
is a pause at its keyframe.  Where the joints have a jerk limit, the timing
is jerk-limited as any orientation path's is (``planning.time_path``), and a
dwell is still a rest of its whole time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gimbalctl.mechanism.kinematics import GimbalModel, Joints
from gimbalctl.motion.planning import PathMove, time_path
from gimbalctl.motion.trajectory import Plan
from gimbalctl.orientation.quaternion import Quaternion

_STEP = math.radians(1.0)  # a sample per degree of camera turn (at least 8 a segment)


@dataclass(frozen=True, slots=True)
class Keyframe:
    """One orientation of a keyframe move.

    ``time``: seconds from the previous keyframe to this one; or ``speed``:
    the camera's angular speed (rad/s) on the way here; neither: half the
    slowest joint's speed.  ``dwell``: seconds to stay here.
    """

    orientation: Quaternion
    time: float | None = None
    speed: float | None = None
    dwell: float = 0.0

    def __post_init__(self) -> None:
        for name in ("time", "speed"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"keyframe {name} must be a positive number, got {value}")
        if not (math.isfinite(self.dwell) and self.dwell >= 0):
            raise ValueError(f"keyframe dwell must be zero or more seconds, got {self.dwell}")


def _log(q: Quaternion) -> tuple[float, float, float]:
    """The rotation vector / 2 of a unit quaternion (its logarithm's vector part)."""
    s = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z)
    if s < 1e-15:
        return 0.0, 0.0, 0.0
    k = math.atan2(s, q.w) / s
    return q.x * k, q.y * k, q.z * k


def _exp(v: tuple[float, float, float]) -> Quaternion:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n < 1e-15:
        return Quaternion.identity()
    k = math.sin(n) / n
    return Quaternion(math.cos(n), v[0] * k, v[1] * k, v[2] * k)


def squad_controls(quats: Sequence[Quaternion]) -> list[Quaternion]:
    """The inner control points s_i = q_i exp(-(log(q_i⁻¹q_i+1) + log(q_i⁻¹q_i-1)) / 4)."""
    controls = []
    for i, q in enumerate(quats):
        if i == 0 or i == len(quats) - 1:
            controls.append(q)
            continue
        inv = q.conjugate()
        a = _log(inv * quats[i + 1])
        b = _log(inv * quats[i - 1])
        controls.append(q * _exp((-(a[0] + b[0]) / 4, -(a[1] + b[1]) / 4, -(a[2] + b[2]) / 4)))
    return controls


def squad(q0: Quaternion, q1: Quaternion, s0: Quaternion, s1: Quaternion,
          h: float) -> Quaternion:
    """The squad curve between q0 and q1 (controls s0, s1) at fraction h."""
    return q0.slerp(q1, h).slerp(s0.slerp(s1, h), 2.0 * h * (1.0 - h))


def default_speed(model: GimbalModel) -> float:
    """The camera's pace (rad/s) to a keyframe that gives neither time nor speed: half the
    slowest joint's speed, gentle enough for a camera and well inside every limit."""
    return 0.5 * min(j.max_speed for j in model.joints)


def arrivals(plan: PathMove, keyframes: Sequence[Keyframe]) -> tuple[float, ...]:
    """When (seconds into ``plan``, a pass of plan_keyframes) the camera is at each keyframe."""
    times: list[float] = []
    i = 0
    for k in keyframes:
        q = k.orientation.normalized()
        while i < len(plan.quats) - 1 and plan.quats[i].angle_to(q) > 1e-9:
            i += 1
        times.append(plan.arrival(i))
    return tuple(times)


def heading_for(times: Sequence[float], t: float) -> int:
    """The keyframe the camera heads for ``t`` seconds into a pass whose arrivals (as
    ``arrivals`` gives them) are ``times``."""
    return next((i for i, arrival in enumerate(times) if arrival >= t), len(times) - 1)


def plan_keyframes(model: GimbalModel, start: Joints, keyframes: Sequence[Keyframe],
                   hold_tolerance: float) -> PathMove:
    """Plan one pass through ``keyframes`` from joints ``start`` (at the first one)."""
    quats = [keyframes[0].orientation.normalized()]
    for k in keyframes[1:]:
        q = k.orientation.normalized()
        quats.append(-q if q.dot(quats[-1]) < 0 else q)  # keep one hemisphere
    controls = squad_controls(quats)
    pace = default_speed(model)
    joints = [start]
    samples = [quats[0]]
    caps: list[float | None] = []  # the camera's speed on each segment: the keyframe timing
    pauses = [keyframes[0].dwell]
    for i in range(len(quats) - 1):
        frame = keyframes[i + 1]
        angle = quats[i].angle_to(quats[i + 1])
        seconds = frame.time or angle / (frame.speed or pace)
        n = max(8, math.ceil(angle / _STEP))
        for step in range(1, n + 1):
            h = step / n
            q = quats[i + 1] if step == n else squad(quats[i], quats[i + 1], controls[i],
                                                     controls[i + 1], h)
            # The keyframes themselves are met exactly; the curve between may hold.
            joints.append(model.solve(q, joints[-1]) if step == n else
                          model.solve(q, joints[-1], tolerance=hold_tolerance))
            caps.append(samples[-1].angle_to(q) * n / seconds)
            samples.append(q)
            pauses.append(frame.dwell if step == n else 0.0)
    return time_path(model, "keyframes", joints, samples, speeds=caps, pauses=pauses)


PlayProgress = Callable[[int, int, float], None]
"""(pass, keyframe index, fraction of the pass) of a keyframe run, every cycle: pass 0 is
the approach, keyframe the index of the one the camera heads for."""


@dataclass(frozen=True, slots=True)
class Leg:
    """One move of a keyframe run: the approach to the first keyframe (``through`` false),
    or a pass through them all.  ``pass_number``: 0 for the approach that begins the run,
    n for pass n and the approach back to the start before it."""

    pass_number: int
    through: bool


def legs(keyframes: Sequence[Keyframe], loops: int) -> list[Leg]:
    """The moves of a run of ``loops`` passes, in order (no approach back to the start of
    a single keyframe: the camera is there)."""
    if not keyframes:
        raise ValueError("no keyframes to play")
    if loops < 1:
        raise ValueError(f"a keyframe run is at least 1 pass, not {loops}")
    order = [Leg(0, False)]
    for n in range(1, loops + 1):
        if n > 1 and len(keyframes) > 1:
            order.append(Leg(n, False))
        order.append(Leg(n, True))
    return order


def approach_pace(model: GimbalModel, first: Keyframe) -> tuple[float | None, float | None]:
    """(duration, speed) of the move to ``first`` that begins a run (and each pass after
    the first): the keyframe's own time or speed, else the keyframes' default pace."""
    if first.time:
        return first.time, None
    return None, first.speed or default_speed(model)


def leg_progress(leg: Leg, plan: Plan, keyframes: Sequence[Keyframe],
                 progress: PlayProgress | None) -> Callable[[float], None] | None:
    """The per-cycle progress of ``leg`` carried out by ``plan``, as ``progress`` hears it."""
    if progress is None:
        return None
    if not leg.through or not isinstance(plan, PathMove):
        return lambda fraction: progress(leg.pass_number, 0, fraction)
    times = arrivals(plan, keyframes)
    return lambda fraction: progress(leg.pass_number,
                                     heading_for(times, fraction * plan.duration), fraction)
