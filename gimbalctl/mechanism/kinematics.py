"""The mechanism: forward kinematics and the gimbal-lock-aware joint solver.

Three joints stacked base to camera, each a right-hand rotation about its own
(moving) axis, so the camera's orientation is ``R(a1) R(a2) R(a3)``: the axis
letters, uppercased, are the intrinsic Euler sequence of the mechanism.  A
two-axis head is the same with its third joint free, about the optical axis
(see ``GimbalModel``).

``solve`` turns a target orientation into joint angles.  Every orientation has
two exact solutions per sequence (plus 2π copies where a joint turns further);
the solver keeps the ones inside the joint limits and picks the one nearest the
current joints, weighted by joint speed (the fastest move).  At and next to the
singularity only the sum or difference of the outer angles is defined, a whole
family of solutions: there the solver also considers holding one outer joint
still, or sharing the coupled turn between both in proportion to their speeds,
whenever that leaves the orientation within ``tolerance``, inside the band
of ``HOLD_BAND`` (5°) from the lock.  So a path straight
through the lock moves the joints smoothly, and the orientation stays exact.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

from gimbalctl.errors import UnreachableError
from gimbalctl.mechanism import limits
from gimbalctl.orientation.euler import OPTICAL_AXIS, EulerSequence, pointing_problem
from gimbalctl.orientation.quaternion import AXES, Quaternion, cross, dot

if TYPE_CHECKING:
    from gimbalctl.config.rig import GimbalConfig

Joints = tuple[float, float, float]

_PI = math.pi
_NEG_PI = -math.pi
_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi
_NEGLIGIBLE = 1e-7  # rad: a stretch of solutions narrower than this is not worth a look
_DISTINCT = 1e-9  # rad from the lock: the two branches' middle joints more than rounding apart
_LIMIT_SLACK = limits.LIMIT_SLACK_RAD  # the joint-limit rule's tolerance, inlined in the solver
HOLD_BAND = math.radians(5.0)  # rad from the lock inside which an outer joint may be held
FREE_ROLL = "roll_residual"
"""The name of a two-axis head's free joint: the roll about the optical axis it cannot give."""
_FREE_RANGE = 1000.0  # rad either way: the free joint has no stop (a few hundred turns)
_FREE_FACTOR = 20.0  # times the head's fastest joint: the free joint never sets the pace
_OPTICAL = (1.0, 0.0, 0.0)  # the camera looks along its x axis


class Joint(NamedTuple):
    """One axis of the mechanism, in radians."""

    name: str
    axis: str
    min_rad: float
    max_rad: float
    max_speed: float = math.pi  # rad/s
    max_accel: float = 4.0 * math.pi  # rad/s²
    max_jerk: float = math.inf  # rad/s³; infinite: acceleration-limited


def _wrap(angle: float) -> float:
    """Wrap to [-pi, pi)."""
    return (angle + math.pi) % _TWO_PI - math.pi


def _nearest_copy(angle: float, current: float, lo: float, hi: float) -> float | None:
    """The 2π copy of ``angle`` inside [lo, hi] nearest ``current``, or None."""
    c = angle + _TWO_PI * round((current - angle) / _TWO_PI)
    if lo - _LIMIT_SLACK <= c <= hi + _LIMIT_SLACK:
        return min(max(c, lo), hi)
    best: float | None = None
    for alt in (c - _TWO_PI, c + _TWO_PI):
        if lo - _LIMIT_SLACK <= alt <= hi + _LIMIT_SLACK and (
                best is None or abs(alt - current) < abs(best - current)):
            best = min(max(alt, lo), hi)
    return best


def _limit_excess(angle: float, lo: float, hi: float) -> tuple[float, float, float]:
    """(how far outside, the copy nearest the range, the limit it passes) for a report."""
    best = (math.inf, angle, lo)
    for k in (-2, -1, 0, 1, 2):
        c = _wrap(angle) + k * _TWO_PI
        if c < lo:
            cand = (lo - c, c, lo)
        elif c > hi:
            cand = (c - hi, c, hi)
        else:
            cand = (0.0, c, c)
        if cand[0] < best[0]:
            best = cand
    return best


def free_roll(joints: Sequence[Joint]) -> Joint:
    """The free third joint of a two-axis head: about the optical axis, with no stop, and
    so fast (in the solver's weighing and the planner's limits) that only the head's own
    joints set a move's time.  Its angle is the roll the head cannot give."""
    speed = _FREE_FACTOR * max(j.max_speed for j in joints)
    accel = _FREE_FACTOR * max(j.max_accel for j in joints)
    jerk = _FREE_FACTOR * max(j.max_jerk for j in joints)
    return Joint(FREE_ROLL, OPTICAL_AXIS, -_FREE_RANGE, _FREE_RANGE, speed, accel, jerk)


class GimbalModel:
    """Forward kinematics and the joint solver of a three-axis gimbal or a two-axis head.

    A two-axis head (pan-tilt) points the camera's optical axis (x) and cannot set the
    roll about it.  It is modelled as the three-axis mechanism it would be with a free
    third joint about x (``free_roll``): every orientation then has its exact solutions,
    the head's two joints point the optical axis exactly, and the free joint's angle is
    the roll residual.  So the solver, planner and tracker treat the head's keyhole (tilt
    at ±90° for pan-tilt) as the lock it is, with the same rules.  Joint tuples are three
    long on every rig; on a head ``driven`` is 2 and the third is the free joint.
    """

    def __init__(self, joints: Sequence[Joint]) -> None:
        if len(joints) == 2:
            if problem := pointing_problem(joints[0].axis, joints[1].axis):
                raise ValueError(f"a two-axis head cannot point with these joints: {problem}")
        elif len(joints) != 3:
            raise ValueError(f"a gimbal has three joints (two for a pan-tilt head), "
                             f"got {len(joints)}")
        self.driven = len(joints)
        for j in joints:
            if not (math.isfinite(j.min_rad) and math.isfinite(j.max_rad)) or j.min_rad > j.max_rad:
                raise ValueError(
                    f"joint {j.name!r}: limits {j.min_rad}..{j.max_rad} are not a range")
            for what, value in (("max_speed", j.max_speed), ("max_accel", j.max_accel)):
                if not (math.isfinite(value) and value > 0):
                    raise ValueError(f"joint {j.name!r}: {what} must be positive and finite")
            if not j.max_jerk > 0:
                raise ValueError(f"joint {j.name!r}: max_jerk must be positive (or infinite)")
        third = joints[2] if self.driven == 3 else free_roll(joints)
        self.joints: tuple[Joint, Joint, Joint] = (joints[0], joints[1], third)
        self.sequence = EulerSequence.parse("".join(j.axis for j in self.joints).upper())
        self._limits = tuple((j.min_rad, j.max_rad) for j in self.joints)
        self._bounds = tuple(x for pair in self._limits for x in pair)
        self._slack_bounds = tuple(x for lo, hi in self._limits
                                   for x in (lo - _LIMIT_SLACK, hi + _LIMIT_SLACK))
        self._inv_speed = tuple(1.0 / j.max_speed for j in self.joints)
        # Per joint the seconds per radian; for the outer ones also a half turn's seconds.
        w1, w2, w3 = self._inv_speed
        self._time_factors = (w1, w2, w3, _PI * w1, _PI * w3)
        # How far each joint turns in the shortest half turn's time.
        shortest_half_turn = _PI * min(w1, w2, w3)
        self._half_turn_reach = (shortest_half_turn / w1, shortest_half_turn / w2,
                                 shortest_half_turn / w3)
        self._angles = self.sequence.angles_of
        self._proper = self.sequence.proper
        # The second branch's middle joint is this minus the first's.
        self._mirror = 0.0 if self._proper else _PI
        # Middle angles at least HOLD_BAND from the lock, where no hold solution is sought.
        low_lock, high_lock = sorted(self.sequence.lock_middle)
        self._clear_of_lock = (low_lock + HOLD_BAND, high_lock - HOLD_BAND)

    @classmethod
    def from_config(cls, config: GimbalConfig) -> GimbalModel:
        """The model of a loaded config's ``[[axes]]``, base to camera."""
        return cls([
            Joint(a.name, a.axis, math.radians(a.min_deg), math.radians(a.max_deg),
                  math.radians(a.max_speed_dps), math.radians(a.max_accel_dps2),
                  math.inf if a.max_jerk_dps3 is None else math.radians(a.max_jerk_dps3))
            for a in config.axes
        ])

    def __reduce__(self) -> tuple[type[GimbalModel], tuple[tuple[Joint, ...]]]:
        """Pickled as its joints (what it works out from them is worked out again)."""
        return (GimbalModel, (self.joints[:self.driven],))

    @property
    def names(self) -> tuple[str, ...]:
        """The driven joints' names, base to camera (two on a pan-tilt head)."""
        return tuple(j.name for j in self.joints[:self.driven])

    @property
    def two_axis(self) -> bool:
        """Whether this is a two-axis head, whose third joint is the free roll."""
        return self.driven == 2

    def forward(self, joints: Sequence[float]) -> Quaternion:
        """The orientation for joint angles (radians, base to camera).

        On a two-axis head, two values give the camera's own orientation; a third is
        the free roll about the optical axis (what ``solve`` returns: the target's).
        """
        a1, a2, a3 = _check_joints(joints, self.driven)
        return Quaternion(*self.sequence.to_quaternion(a1, a2, a3))

    def camera(self, joints: Sequence[float]) -> Quaternion:
        """The camera's orientation at these joints: on a two-axis head the free roll
        is left out (the head cannot give it)."""
        return self.forward(joints[:self.driven])

    def roll_residual(self, joints: Sequence[float]) -> float:
        """The roll about the optical axis, in radians within ±π, that the target at
        these joints has and the camera lacks (the free joint's angle; 0 on three axes)."""
        return _wrap(joints[2]) if self.driven == 2 else 0.0

    def pointing(self, joints: Sequence[float]) -> tuple[float, float, float]:
        """The optical axis (camera x) in the base frame, a unit vector."""
        return self.camera(joints).rotate(_OPTICAL)

    def miss(self, joints: Sequence[float], target: Quaternion) -> float:
        """Radians the camera at ``joints`` is off ``target``: on three axes the angle
        between the orientations, on a head between the optical axes (the roll it cannot
        give is no miss)."""
        if self.driven == 3:
            return self.forward(joints).angle_to(target)
        u, v = self.pointing(joints), target.rotate(_OPTICAL)
        # atan2 of |u × v| and u · v: accurate for small angles, where acos is not.
        return math.atan2(math.sqrt(max(dot(c := cross(u, v), c), 0.0)), dot(u, v))

    def pointed(self, target: Quaternion, current: Sequence[float] | None) -> Quaternion:
        """On a two-axis head, the orientation it reaches pointing the optical axis as
        ``target`` does, on the branch nearest ``current``: a look-at asks for a direction
        only, so it leaves no roll residual.  ``target`` itself on three axes, or where
        no branch lies inside the limits (the move or the tracker then says so)."""
        if not self.two_axis:
            return target
        try:
            a1, a2, _ = self.solve(target, current)
        except UnreachableError:
            return target
        return self.forward((a1, a2))

    def goal_of(self, angles: Sequence[float]) -> Joints:
        """The joint goals of a joint target: one angle per driven joint (a head's free
        roll then 0: it has no roll to give), or none for every joint at zero.  ValueError
        for another count; UnreachableError, naming the joint, outside the limits."""
        if not angles:
            return (0.0, 0.0, 0.0)
        if len(angles) != self.driven:
            what = "a pan-tilt head" if self.two_axis else "a pan-tilt-roll gimbal"
            raise ValueError(f"{what} takes {self.driven} joint angles "
                             f"({', '.join(self.names)}), got {len(angles)}")
        goal = _check_joints(angles, self.driven)
        self.check_limits(goal)
        return goal

    def lock_distance(self, joints: Sequence[float]) -> float:
        """Radians between the middle joint and the nearest singular position."""
        return self.sequence.lock_distance(joints[1])

    def within_limits(self, joints: Sequence[float]) -> bool:
        """True when every joint lies inside its limits."""
        return all(lo - _LIMIT_SLACK <= a <= hi + _LIMIT_SLACK
                   for a, (lo, hi) in zip(joints, self._limits, strict=True))

    def check_limits(self, joints: Sequence[float]) -> None:
        """Raise UnreachableError naming the first joint outside its limits."""
        for angle, joint in zip(joints, self.joints, strict=True):
            limits.check(joint.name, angle, joint.min_rad, joint.max_rad)

    def solve(self, target: Quaternion, current: Sequence[float] | None = None,
              tolerance: float = 1e-9) -> Joints:
        """Joint angles that put the camera at ``target``, nearest ``current``.

        ``tolerance`` (radians) is the orientation error allowed when holding
        an outer joint still near the singularity; the default keeps the result
        exact.  Raises UnreachableError, naming the axis, the angle it would
        need and its limit, when no solution lies inside the limits.

        On a two-axis head the optical axis is met exactly and the third value is the
        free roll about it (``roll_residual``); ``current`` may give the two joints alone.
        """
        # (A current angle that is not finite fails every limit check on the way,
        # so the general search is where it is refused.)
        try:
            c1, c2, c3 = (0.0, 0.0, 0.0) if current is None else current
        except ValueError:  # a head's two joints: its free roll taken as none
            c1, c2, c3 = _check_joints(current or (), self.driven)
        # The conversion is scale-invariant: no need to normalise first.
        a1, a2, a3 = self._angles(target.w, target.x, target.y, target.z)
        clear_low, clear_high = self._clear_of_lock
        if clear_low <= a2 <= clear_high or self._branches_alone(a2, tolerance):
            # The common case, written out, as it is the hot path of every control loop:
            # the two exact branches are the only candidates (no solution holding a joint
            # is sought), each joint at its 2π copy nearest the current one, compared on
            # their times before anything else is built.  It answers as _nearest would
            # for the same two candidates; wherever it cannot tell cheaply (the faster
            # branch not inside the limits), that decides.
            pi = _PI
            j1, j2, j3 = a1, a2, a3  # the first branch, and its turns:
            d1, d2, d3 = a1 - c1, a2 - c2, a3 - c3
            # Wrapped to [-π, π) with a modulo only when not already there (the rare case),
            # and the joint then at that copy.
            if not _NEG_PI <= d1 < pi:
                d1 = (d1 + pi) % _TWO_PI - pi
                j1 = c1 + d1
            if not _NEG_PI <= d2 < pi:
                d2 = (d2 + pi) % _TWO_PI - pi
                j2 = c2 + d2
            if not _NEG_PI <= d3 < pi:
                d3 = (d3 + pi) % _TWO_PI - pi
                j3 = c3 + d3
            # Times: turn / speed.  The second branch turns each outer joint π - |d| the
            # short way, so its time there is the joint's half-turn time less the first's.
            w1, w2, w3, half1, half3 = self._time_factors
            t1 = (d1 if d1 >= 0.0 else -d1) * w1
            t2 = (d2 if d2 >= 0.0 else -d2) * w2
            t3 = (d3 if d3 >= 0.0 else -d3) * w3
            t_max = t1 if t1 > t2 else t2
            if t3 > t_max:
                t_max = t3
            # The second branch can be faster only if neither outer joint is slower there.
            if (u1 := half1 - t1) <= t_max and (u3 := half3 - t3) <= t_max:
                f2 = self._mirror - a2 - c2
                if not _NEG_PI <= f2 < pi:
                    f2 = (f2 + pi) % _TWO_PI - pi
                u2 = (f2 if f2 >= 0.0 else -f2) * w2
                u_max = u1 if u1 > u2 else u2
                if u3 > u_max:
                    u_max = u3
                if u_max < t_max or (u_max == t_max and
                                     u1 * u1 + u2 * u2 + u3 * u3 < t1 * t1 + t2 * t2 + t3 * t3):
                    d1 = d1 - pi if d1 >= 0.0 else d1 + pi
                    d3 = d3 - pi if d3 >= 0.0 else d3 + pi
                    j1, j2, j3 = c1 + d1, c2 + f2, c3 + d3
            # Inside the limits exactly: the faster branch is the answer.  (limits.within
            # also allows rounding slack; a joint in that slack goes the careful way,
            # which clamps it.)
            lo1, hi1, lo2, hi2, lo3, hi3 = self._bounds
            if lo1 <= j1 <= hi1 and lo2 <= j2 <= hi2 and lo3 <= j3 <= hi3:
                return j1, j2, j3
            if (other := self._other_branch_if_fastest(j1, j2, j3, c1, c2, c3)) is not None:
                return other
        return self._solve_among_all(a1, a2, a3, c1, c2, c3, tolerance)

    def held(self, target: Quaternion, current: Sequence[float]) -> Joints | None:
        """The joints nearest ``target`` with the first joint held at ``current``'s: the
        middle joint turns the camera's last axis as near the target's as it can go, the
        third joint takes up the twist about it.  None when they are outside the limits.

        Next to the lock this leaves the camera off the target by about the lock
        distance, with no swing of the outer joints, and the middle joint goes on
        smoothly through the lock as the target passes it (the exact branches turn
        back at the closest approach, then jump to the other side)."""
        c1, c2, c3 = current
        e1, e2, e3 = (AXES[i] for i in self.sequence.axes)
        rest = Quaternion.from_axis_angle(e1, -c1) * target
        u = rest.rotate(e3)
        side = cross(e2, e3)
        middle = math.atan2(dot(u, side), dot(u, e3))
        twist = Quaternion.from_axis_angle(e2, -middle) * rest
        third = 2.0 * math.atan2(dot((twist.x, twist.y, twist.z), e3), twist.w)
        (lo2, hi2), (lo3, hi3) = self._limits[1], self._limits[2]
        j2 = _nearest_copy(middle, c2, lo2, hi2)
        j3 = _nearest_copy(third, c3, lo3, hi3)
        return None if j2 is None or j3 is None else (c1, j2, j3)

    def across(self, plane: Sequence[float], current: float) -> float | None:
        """The first joint's angle, nearest ``current``, at which the middle joint turns
        the camera's last axis in the plane whose normal is ``plane`` (base frame), as
        near as it can (None: that plane is square to the first joint's axis).

        A target passing the lock along a great circle is then followed through it
        with the first joint still, off only by how far the circle misses the lock."""
        e1, e2, _ = (AXES[i] for i in self.sequence.axes)
        along = dot(plane, e1)
        n = tuple(p - along * a for p, a in zip(plane, e1, strict=True))
        if dot(n, n) < 1e-12:
            return None
        # The first joint turns e2 about e1: the angle from e2 to n, or to -n.
        angle = math.atan2(dot(cross(e2, n), e1), dot(e2, n))
        lo, hi = self._limits[0]
        best = None
        for candidate in (angle, angle + _PI):
            copy = _nearest_copy(candidate, current, lo, hi)
            if copy is not None and (best is None or abs(copy - current) < abs(best - current)):
                best = copy
        return best

    def _other_branch_if_fastest(self, j1: float, j2: float, j3: float, c1: float,
                                 c2: float, c3: float) -> Joints | None:
        """The other exact branch of (j1, j2, j3), each joint at its 2π copy nearest
        (c1, c2, c3), when (j1, j2, j3) is outside the limits and that branch the fastest
        candidate left; else None, for the general search to decide.

        Any other candidate turns some joint at least half a turn (the nearest copy of a
        joint within ±π is outside, so the next one is π or more away): the other branch
        is the answer when it lies inside the limits and takes less than the shortest
        half turn.  (The common case of a rig whose roll or tilt limits rule a branch out.)
        A (j1, j2, j3) within the rounding slack of the limits is a candidate too (clamped
        to them): there the general search decides.
        """
        lo1, hi1, lo2, hi2, lo3, hi3 = self._slack_bounds
        if lo1 <= j1 <= hi1 and lo2 <= j2 <= hi2 and lo3 <= j3 <= hi3:
            return None
        pi = _PI
        d1, d3 = j1 - c1, j3 - c3
        e1 = d1 - pi if d1 >= 0.0 else d1 + pi
        e3 = d3 - pi if d3 >= 0.0 else d3 + pi
        e2 = self._mirror - j2 - c2
        if not _NEG_PI <= e2 < pi:
            e2 = (e2 + pi) % _TWO_PI - pi
        # Each turn within the shortest half turn's time: |e| < π·min(1/v) · v.
        reach1, reach2, reach3 = self._half_turn_reach
        if not (-reach1 < e1 < reach1 and -reach2 < e2 < reach2 and -reach3 < e3 < reach3):
            return None
        k1, k2, k3 = c1 + e1, c2 + e2, c3 + e3
        lo1, hi1, lo2, hi2, lo3, hi3 = self._bounds
        if lo1 <= k1 <= hi1 and lo2 <= k2 <= hi2 and lo3 <= k3 <= hi3:
            return k1, k2, k3
        return None

    def _solve_among_all(self, a1: float, a2: float, a3: float, c1: float, c2: float,
                         c3: float, tolerance: float) -> Joints:
        """The nearest of every candidate: both branches at any 2π copy inside the
        limits and, next to the lock, the family of solutions there."""
        if not math.isfinite(c1 + c2 + c3):
            raise ValueError(f"current joint angles must be finite, got {(c1, c2, c3)}")
        pi = _PI
        b2 = -a2 if self._proper else pi - a2
        candidates: tuple[Joints, ...] = ((a1, a2, a3), (a1 + pi, b2, a3 + pi))
        if self._seeks_holds(a2, tolerance):
            delta = self._lock_delta(a2)
            for b1, m2, b3 in candidates[:2]:  # the family next to each branch
                candidates += self._on_the_lock(b1, m2, b3, c1, c3, delta, tolerance)
        best = self._nearest(candidates, c1, c2, c3)
        if best is None:
            raise self._unreachable(candidates[:2])
        return best

    def _branches_alone(self, a2: float, tolerance: float) -> bool:
        """Whether, next to the lock, the two exact branches are still the only candidates
        (no hold is sought) and apart by more than rounding (their middle joints are 2δ
        apart), so that solve's common case decides as the general search would."""
        delta = self._lock_delta(a2)
        return delta > _DISTINCT and tolerance <= _NEGLIGIBLE * delta

    def _seeks_holds(self, a2: float, tolerance: float) -> bool:
        """Whether solutions holding an outer joint are candidates for the middle angle
        ``a2``: only inside the band next to the lock (elsewhere the exact solutions are
        as smooth, and holding would leave the camera off target), and only while their
        usable stretch, about tolerance/δ wide, is more than rounding, so a solution
        leaving it does not step."""
        clear_low, clear_high = self._clear_of_lock
        return not clear_low <= a2 <= clear_high and tolerance > _NEGLIGIBLE * self._lock_delta(a2)

    def _lock_delta(self, a2: float) -> float:
        """The middle angle's distance to the nearer lock (for a2 as angles_of gives it)."""
        if self._proper:
            return a2 if a2 < _HALF_PI else _PI - a2
        return _HALF_PI - abs(a2)

    def _nearest(self, candidates: Sequence[Joints], c1: float, c2: float,
                 c3: float) -> Joints | None:
        """The candidate within the limits that is the fastest move from (c1, c2, c3)."""
        (lo1, hi1), (lo2, hi2), (lo3, hi3) = self._limits
        w1, w2, w3 = self._inv_speed
        pi, two_pi = math.pi, _TWO_PI
        best: Joints | None = None
        best_max = best_sum = math.inf
        for b1, b2, b3 in candidates:
            # The 2π copy nearest the current joint; off to the slow path only
            # when that copy is outside the limits.
            j1 = c1 + ((b1 - c1 + pi) % two_pi - pi)
            if not lo1 <= j1 <= hi1:
                alt = _nearest_copy(b1, c1, lo1, hi1)
                if alt is None:
                    continue
                j1 = alt
            j2 = c2 + ((b2 - c2 + pi) % two_pi - pi)
            if not lo2 <= j2 <= hi2:
                alt = _nearest_copy(b2, c2, lo2, hi2)
                if alt is None:
                    continue
                j2 = alt
            j3 = c3 + ((b3 - c3 + pi) % two_pi - pi)
            if not lo3 <= j3 <= hi3:
                alt = _nearest_copy(b3, c3, lo3, hi3)
                if alt is None:
                    continue
                j3 = alt
            t1, t2, t3 = abs(j1 - c1) * w1, abs(j2 - c2) * w2, abs(j3 - c3) * w3
            t_max = t1 if t1 > t2 else t2
            if t3 > t_max:
                t_max = t3
            t_sum = t1 * t1 + t2 * t2 + t3 * t3
            if t_max < best_max or (t_max == best_max and t_sum < best_sum):
                best, best_max, best_sum = (j1, j2, j3), t_max, t_sum
        return best

    def _on_the_lock(self, a1: float, a2: float, a3: float, c1: float, c3: float,
                     delta: float, tolerance: float) -> tuple[Joints, ...]:
        """Near-lock solutions that move the outer joints as little as possible.

        At the lock only a1 + s*a3 is defined, a whole family of solutions.
        Next to it, the family point a distance Δ (in a1) from the exact
        solution costs an orientation error of 4 asin(|sin(Δ/2)| sin(δ/2)), δ the
        distance to the lock, so the family is usable within a Δ that keeps
        that error inside ``tolerance``.  From that stretch take: a1 held at its
        current angle, a3 held, the coupled change shared between them in
        proportion to their speeds (the fastest move; on a head the free roll takes it
        all, the pan held) each way round, and each
        outer joint at either limit (where the limits cut the family).
        """
        seq = self.sequence
        toward_first = math.cos(a2) > 0 if seq.proper else math.sin(a2) > 0
        s = seq.coupling[0] if toward_first else seq.coupling[1]
        coupled = a1 + s * a3
        v1, v3 = self.joints[0].max_speed, self.joints[2].max_speed
        share = v1 / (v1 + v3) if self.driven == 3 else 0.0  # a head's free roll takes all
        change = _wrap(coupled - (c1 + s * c3))
        other_way = change - math.copysign(_TWO_PI, change)
        # (A hair inside the allowance, so rounding cannot carry a point past it.)
        ratio = math.sin(0.25 * tolerance * (1 - 1e-6)) / max(math.sin(0.5 * delta), 1e-300)
        reach = math.pi if ratio >= 1.0 else 2.0 * math.asin(ratio)
        (lo1, hi1), _, (lo3, hi3) = self._limits
        found: list[Joints] = []
        for b1 in (c1, coupled - s * c3, c1 + share * change, c1 + share * other_way,
                   lo1, hi1, coupled - s * lo3, coupled - s * hi3):
            if abs(_wrap(b1 - a1)) > reach:
                # Outside the usable stretch: its end nearer b1 (going round either way).
                up, down = a1 + reach, a1 - reach
                b1 = up if abs(_wrap(b1 - up)) <= abs(_wrap(b1 - down)) else down
            found.append((b1, a2, s * (coupled - b1)))
        return tuple(found)

    def _unreachable(self, branches: Sequence[Joints]) -> UnreachableError:
        """The error for the branch that misses the limits by the least."""
        worst_by_branch = []
        for branch in branches:
            worst = max(
                ((*_limit_excess(angle, *bounds), joint.name)
                 for angle, bounds, joint in zip(branch, self._limits, self.joints, strict=True)),
                key=lambda item: item[0])
            worst_by_branch.append(worst)
        _, angle, limit, name = min(worst_by_branch, key=lambda item: item[0])
        return UnreachableError(
            f"target out of reach: {name} would need {math.degrees(angle):.1f}°, "
            f"beyond its limit of {math.degrees(limit):.1f}°",
            axis=name, angle_deg=math.degrees(angle), limit_deg=math.degrees(limit))


def _check_joints(joints: Sequence[float], driven: int = 3) -> Joints:
    """Three finite joint angles; a head's two driven ones with the free roll at 0."""
    if len(joints) == 2 and driven == 2:
        joints = (*joints, 0.0)
    if len(joints) != 3:
        expected = "3" if driven == 3 else "2 (or 3 with the free roll)"
        raise ValueError(f"expected {expected} joint angles, got {len(joints)}")
    a1, a2, a3 = joints
    if not (math.isfinite(a1) and math.isfinite(a2) and math.isfinite(a3)):
        raise ValueError(f"joint angles must be finite, got {tuple(joints)}")
    return float(a1), float(a2), float(a3)
