"""The ranking of axis orders: how each of the twelve fares over a working region.

Every mechanically sensible axis order is scored over the same region grid (weighted by
the attitude measure, cos tilt, so that fractions are fractions of all orientations) and,
with joint limits, by what they leave out of reach; the best keeps the lock farthest away.
A two-axis head's mountings (``HEAD_ORDERS``, the pairs that can point the optical axis)
are scored over the region's pointing directions alone, the roll left out: the head cannot
give it, and its keyhole depends on where it points alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from gimbalctl.analysis.lock import (
    AMPLIFICATION_CAP,
    AMPLIFICATION_LEVELS,
    ATTITUDE,
    LockSet,
    intrinsic,
    lock_set,
    order_label,
    order_text,
    rate_amplification,
)
from gimbalctl.errors import UnreachableError
from gimbalctl.mechanism.kinematics import GimbalModel, Joint
from gimbalctl.orientation.euler import OPTICAL_AXIS, pointing_problem
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.region import Attitude, Region

ORDERS = tuple(a + b + c for a in "XYZ" for b in "XYZ" for c in "XYZ" if a != b and b != c)
HEAD_ORDERS = tuple(a + b + OPTICAL_AXIS.upper() for a in "XYZ" for b in "XYZ"
                    if pointing_problem(a.lower(), b.lower()) is None)
"""A two-axis head's mountings, each with the free roll about the optical axis last."""
_REACHES_LOCK_DEG = 1.0  # a region minimum below this counts as reaching the lock

Limits = Sequence[tuple[float, float]]  # (min, max) degrees per joint position, base to camera


@dataclass(frozen=True, slots=True)
class OrderScore:
    """How one axis order fares over a set of camera attitudes.

    ``fraction_near_lock`` holds (amplification level, share of the attitudes
    beyond it); ``reachable_fraction`` and ``blocked_by`` (joint name, share
    that joint's limit blocks) are None and empty when no limits were given.
    """

    sequence: str
    label: str
    lock: LockSet
    min_distance_deg: float
    worst_attitude_deg: Attitude
    worst_amplification: float
    amplification_capped: bool
    mean_amplification: float
    fraction_near_lock: tuple[tuple[float, float], ...]
    reachable_fraction: float | None
    blocked_by: tuple[tuple[str, float], ...]
    two_axis: bool = False  # a head's mounting: the sequence's first two axes

    @property
    def reaches_lock(self) -> bool:
        """True when the attitudes come within a degree of the lock."""
        return self.min_distance_deg < _REACHES_LOCK_DEG

    def rates_words(self) -> str:
        """The worst rate amplification in words."""
        sign = "≥" if self.amplification_capped else ""
        return f"joint rates up to {sign}{self.worst_amplification:.1f}× the camera's"



_Sample = tuple[Attitude, float, tuple[float, float, float, float]]


def _prepare(region: Region, step_deg: float, two_axis: bool = False) -> list[_Sample]:
    """Region samples with their quaternions, computed once for every order (a head's:
    the pointing directions, at roll 0)."""
    if two_axis:
        region = Region(region.pan, region.tilt, (0.0, 0.0))
    return [(a, w, ATTITUDE.to_quaternion(*(math.radians(v) for v in a)))
            for a, w in region.samples(step_deg)]


def mechanism(axes: str, limits: Limits, names: Sequence[str]) -> GimbalModel:
    """The mechanism of the joint ``axes`` (letters, base to camera) with these limits."""
    if len(limits) != len(axes):
        raise ValueError(f"limits are given for {len(axes)} joint positions, "
                         f"got {len(limits)}")
    return GimbalModel([Joint(name, axis, math.radians(lo), math.radians(hi))
                        for name, axis, (lo, hi) in zip(names, axes, limits, strict=True)])


def _score(sequence: str, samples: Sequence[_Sample], limits: Limits | None,
           names: Sequence[str] | None = None, two_axis: bool = False) -> OrderScore:
    """Distance to lock, amplification and reachability of one order over ``samples``."""
    seq = intrinsic(sequence)
    axes = order_text(sequence, two_axis).lower()
    joint_names = names if names is not None else [
        f"joint {n + 1} ({axis})" for n, axis in enumerate(axes)]
    model = mechanism(axes, limits, joint_names) if limits is not None else None
    to_angles, lock_distance = seq.to_angles, seq.lock_distance
    best = math.inf
    worst: Attitude = samples[0][0]
    mean = 0.0
    near = [0.0] * len(AMPLIFICATION_LEVELS)
    blocked: dict[str, float] = {}
    for attitude, weight, q in samples:
        distance = lock_distance(to_angles(*q)[1])
        if distance < best:
            best, worst = distance, attitude
        amp = rate_amplification(distance)
        mean += weight * amp
        for n, level in enumerate(AMPLIFICATION_LEVELS):
            if amp > level:
                near[n] += weight
        if model is not None:
            try:
                model.solve(Quaternion(*q))
            except UnreachableError as exc:
                blocked[exc.axis] = blocked.get(exc.axis, 0.0) + weight
    worst_amp = rate_amplification(best)
    reachable = None if model is None else max(0.0, 1.0 - sum(blocked.values()))
    return OrderScore(
        seq.text, order_label(seq.text, names, two_axis), lock_set(seq.text),
        math.degrees(best), worst, worst_amp, worst_amp == AMPLIFICATION_CAP, mean,
        tuple(zip(AMPLIFICATION_LEVELS, near, strict=True)), reachable,
        tuple(sorted(blocked.items(), key=lambda item: -item[1])), two_axis)


def rank_key(score: OrderScore) -> tuple[float, float, float]:
    """Best first: farthest from lock, then most reachable, then lowest mean amplification.

    The worst amplification follows from the minimum distance.  Among orders that tie
    on distance, one that leaves less of the region out of reach is the better rig
    whatever its joint rates; the mean amplification separates the rest.
    """
    reach = score.reachable_fraction if score.reachable_fraction is not None else 1.0
    return -round(score.min_distance_deg, 2), -round(reach, 4), round(score.mean_amplification, 4)


def score_order(sequence: str, region: Region, limits: Limits | None = None,
                step_deg: float = 10.0, names: Sequence[str] | None = None,
                two_axis: bool = False) -> OrderScore:
    """One intrinsic axis order over ``region``; ``limits`` and ``two_axis`` as for
    compare_orders.

    ``names`` name the joints base to camera (in the label and ``blocked_by``).
    """
    return _score(sequence, _prepare(region, step_deg, two_axis), limits, names, two_axis)


def compare_orders(region: Region, limits: Limits | None = None,
                   step_deg: float = 10.0, two_axis: bool = False) -> list[OrderScore]:
    """Every mechanically sensible axis order (the 12 of ``ORDERS``; a two-axis head's 4
    mountings of ``HEAD_ORDERS``) over ``region``, best first.

    ``limits`` are (min, max) degrees per joint position, base to camera (a head's two),
    applied to every order alike.
    """
    samples = _prepare(region, step_deg, two_axis)
    return sorted((_score(order, samples, limits, two_axis=two_axis)
                   for order in (HEAD_ORDERS if two_axis else ORDERS)), key=rank_key)
