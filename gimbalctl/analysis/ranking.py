"""The ranking of axis orders: how each of the twelve fares over a working region.

Every mechanically sensible axis order is scored over the same region grid (weighted by
the attitude measure, cos tilt, so that fractions are fractions of all orientations) and,
with joint limits, by what they leave out of reach; the best keeps the lock farthest away.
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
    rate_amplification,
)
from gimbalctl.errors import UnreachableError
from gimbalctl.mechanism.kinematics import GimbalModel, Joint
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.region import Attitude, Region

ORDERS = tuple(a + b + c for a in "XYZ" for b in "XYZ" for c in "XYZ" if a != b and b != c)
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

    @property
    def reaches_lock(self) -> bool:
        """True when the attitudes come within a degree of the lock."""
        return self.min_distance_deg < _REACHES_LOCK_DEG

    def rates_words(self) -> str:
        """The worst rate amplification in words."""
        sign = "≥" if self.amplification_capped else ""
        return f"joint rates up to {sign}{self.worst_amplification:.1f}× the camera's"



_Sample = tuple[Attitude, float, tuple[float, float, float, float]]


def _prepare(region: Region, step_deg: float) -> list[_Sample]:
    """Region samples with their quaternions, computed once for every order."""
    return [(a, w, ATTITUDE.to_quaternion(*(math.radians(v) for v in a)))
            for a, w in region.samples(step_deg)]


def _model(sequence: str, limits: Limits, names: Sequence[str]) -> GimbalModel:
    if len(limits) != 3:
        raise ValueError(f"limits are given for 3 joint positions, got {len(limits)}")
    return GimbalModel([Joint(name, axis, math.radians(lo), math.radians(hi))
                        for name, axis, (lo, hi) in zip(names, sequence.lower(), limits,
                                                        strict=True)])


def _score(sequence: str, samples: Sequence[_Sample], limits: Limits | None,
           names: Sequence[str] | None = None) -> OrderScore:
    """Distance to lock, amplification and reachability of one order over ``samples``."""
    seq = intrinsic(sequence)
    joint_names = names if names is not None else [
        f"joint {n + 1} ({axis})" for n, axis in enumerate(sequence.lower())]
    model = _model(sequence, limits, joint_names) if limits is not None else None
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
        seq.text, order_label(seq.text, names), lock_set(seq.text), math.degrees(best), worst,
        worst_amp, worst_amp == AMPLIFICATION_CAP, mean,
        tuple(zip(AMPLIFICATION_LEVELS, near, strict=True)), reachable,
        tuple(sorted(blocked.items(), key=lambda item: -item[1])))


def rank_key(score: OrderScore) -> tuple[float, float, float]:
    """Best first: farthest from lock, then most reachable, then lowest mean amplification.

    The worst amplification follows from the minimum distance.  Among orders that tie
    on distance, one that leaves less of the region out of reach is the better rig
    whatever its joint rates; the mean amplification separates the rest.
    """
    reach = score.reachable_fraction if score.reachable_fraction is not None else 1.0
    return -round(score.min_distance_deg, 2), -round(reach, 4), round(score.mean_amplification, 4)


def score_order(sequence: str, region: Region, limits: Limits | None = None,
                step_deg: float = 10.0, names: Sequence[str] | None = None) -> OrderScore:
    """One intrinsic axis order over ``region``; ``limits`` as for compare_orders.

    ``names`` name the joints base to camera (in the label and ``blocked_by``).
    """
    return _score(sequence, _prepare(region, step_deg), limits, names)


def compare_orders(region: Region, limits: Limits | None = None,
                   step_deg: float = 10.0) -> list[OrderScore]:
    """Every mechanically sensible axis order (the 12 of ``ORDERS``) over ``region``, best first.

    ``limits`` are (min, max) degrees per joint position, base to camera, applied
    to every order alike.
    """
    samples = _prepare(region, step_deg)
    return sorted((_score(order, samples, limits) for order in ORDERS), key=rank_key)
