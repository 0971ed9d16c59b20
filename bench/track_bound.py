"""A proven lower bound on the worst orientation error any controller can keep, for any rig.

Let T be the target and C the camera, within e of it (the rotation C⁻¹T turns by at most e).
A rotation by at most e moves every unit vector by at most e, so:

- the camera's last-joint axis C·l is within e of the target's T·l.  Its angle ψ from the
  first axis f depends on the middle joint alone (the first joint turns about f), piecewise
  with unit slope, so the middle joint lies within e of one of the target's two exact middle
  angles b2 (a2, or mirror - a2: π - a2 Tait-Bryan, -a2 proper Euler);
- at lock distance r > e, T·l is r from the nearer of ±f and C·l lies in the cap of radius
  e about it, which spans at most asin(sin e / sin r) = w of azimuth about f.  The azimuth of
  C·l is the first joint plus a constant, plus π on the other branch (the half of middle
  angles the middle joint is in), so the first joint lies within w of that branch's b1;
- the same holds for C⁻¹·f against T⁻¹·f, whose azimuth about l is minus the last joint plus
  a constant: the last joint lies within w of the same branch's b3.

So, at each counted sample, the joints lie in the union over the branches of (b1 ± w,
b2 ± e, b3 ± w), 2π copies included, where a branch counts only if all three meet their
joints' limits (inside r <= e the outer joints are free).  Each joint also moves at most
its speed limit times dt between samples, from its start.  If for some joint no motion
stays inside its corridors at every counted sample, no controller keeps the worst error
below e.  The corridors grow with e, so bisection finds the bound; it returns the largest
e proved infeasible.  Acceleration limits are not used (they would raise the bound: the
argument with them is not made here).

On a two-axis head the error counted is the pointing error (the angle between the optical
axes; the roll about it is free).  The last-joint axis is the optical axis there, so the
first two arguments hold as they stand, and the third, about the roll, is not made: the
bound constrains the head's two joints alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from gimbalctl import Quaternion
from gimbalctl.mechanism.kinematics import GimbalModel, Joints

Interval = tuple[float, float]
TURNS = (-2, -1, 0, 1, 2)
BISECTIONS = 40


def _branches(model: GimbalModel, q: Quaternion) -> tuple[float, list[Joints]]:
    """The lock distance of ``q`` and its two exact branches."""
    seq = model.sequence
    a1, a2, a3 = seq.angles_of(q.w, q.x, q.y, q.z)
    mirror = 0.0 if seq.proper else math.pi
    return seq.lock_distance(a2), [(a1, a2, a3), (a1 + math.pi, mirror - a2, a3 + math.pi)]


def _copies(centre: float, half: float, limits: Interval) -> list[Interval]:
    """The 2π copies of centre ± half, cut to ``limits`` (those that meet them)."""
    lo, hi = limits
    out = []
    for k in TURNS:
        c = centre + 2 * math.pi * k
        a, b = max(c - half, lo), min(c + half, hi)
        if a <= b:
            out.append((a, b))
    return out


def corridors(model: GimbalModel, r: float, branches: Sequence[Joints],
              e: float) -> list[list[Interval]]:
    """Per driven joint, where it may be at one sample for an error of at most ``e``."""
    limits = [(j.min_rad, j.max_rad) for j in model.joints[:model.driven]]
    if r <= e:
        free = [[limit] for limit in limits]  # the outer joints anywhere, not the middle
        free[1] = [iv for b in branches for iv in _copies(b[1], e, limits[1])]
        return free
    w = math.asin(min(1.0, math.sin(e) / math.sin(r)))
    halves = (w, e, w)
    out: list[list[Interval]] = [[] for _ in limits]
    for b in branches:
        per_joint = [_copies(b[j], halves[j], limits[j]) for j in range(len(limits))]
        if all(per_joint):
            for j, found in enumerate(per_joint):
                out[j].extend(found)
    return out


def _merged(intervals: list[Interval]) -> list[Interval]:
    """The union of ``intervals`` as disjoint sorted intervals."""
    out: list[Interval] = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def _reachable(start: float, step: float, limits: Interval,
               rows: Sequence[list[Interval] | None]) -> bool:
    """True when a joint moving at most ``step`` per sample from ``start`` can stay in each
    row's intervals (None: a sample not counted)."""
    reach = [(start, start)]
    for row in rows:
        reach = _merged([(max(a - step, limits[0]), min(b + step, limits[1])) for a, b in reach])
        if row is not None:
            reach = [(max(a, c), min(b, d)) for a, b in reach for c, d in row
                     if max(a, c) <= min(b, d)]
            if not reach:
                return False
    return True


def lower_bound(model: GimbalModel, targets: Sequence[Quaternion], first: int,
                start: Joints, dt: float) -> float:
    """The bound (degrees) on the worst error over samples ``first`` onwards of any motion
    from ``start`` (sample 0) within the rig's limits."""
    samples = [_branches(model, q) for q in targets]

    def feasible(e: float) -> bool:
        rows = [corridors(model, r, b, e) if k >= first else None
                for k, (r, b) in enumerate(samples)]
        return all(_reachable(start[j], joint.max_speed * dt, (joint.min_rad, joint.max_rad),
                              [None if row is None else row[j] for row in rows[1:]])
                   for j, joint in enumerate(model.joints[:model.driven]))

    lo, hi = 0.0, math.pi
    if feasible(lo):
        return 0.0
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return math.degrees(lo)
