"""Gimbal-lock analysis of one mechanism: its lock, its reach, and the advice for a region.

``analyze`` puts together where the mechanism locks (``analysis.lock``), what its joint
limits leave out of reach over all attitudes, and, for a working region (``region``), how
it and every other axis order fare there (``ranking``), with the advice that follows.
A two-axis head's lock is its keyhole, over pointing directions (the roll left out), and
its ranking is of the four mountings that can point.  Everything is sampled on
deterministic grids.  Pure Python: no numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from gimbalctl.analysis.lock import (
    LockSet,
    attitude_quaternion,
    attitude_words,
    lock_set,
    order_text,
    sphere_near_lock,
)
from gimbalctl.analysis.ranking import (
    OrderScore,
    compare_orders,
    mechanism,
    rank_key,
    score_order,
)
from gimbalctl.config.rig import GimbalConfig
from gimbalctl.errors import UnreachableError
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.region import Region, grid


@dataclass(frozen=True, slots=True)
class Analysis:
    """The lock analysis of one mechanism, and of its working region when given.

    Over all attitudes: ``near_lock`` from ``sphere_near_lock``, and what the
    joint limits leave out of reach (``unreachable_fraction``, ``blocked_by``
    as (joint, share), and ``unreachable_tilts_deg``, the tilt intervals where
    some pan is out of reach with the camera level).  With a region:
    ``in_region`` scores the mechanism there and ``ranking`` every order under
    the same per-position limits, best first, with ``recommendation`` saying
    what to do.  ``two_axis``: a pan-tilt head, whose lock is its keyhole (the optical
    axis along the base joint's axis), and whose attitudes are pointing directions;
    ``joints`` and ``limits_deg`` are its two.
    """

    name: str
    sequence: str
    joints: tuple[str, ...]
    limits_deg: tuple[tuple[float, float], ...]
    lock: LockSet
    near_lock: tuple[tuple[float, float], ...]
    unreachable_fraction: float
    blocked_by: tuple[tuple[str, float], ...]
    unreachable_tilts_deg: tuple[tuple[float, float], ...]
    region: Region | None
    in_region: OrderScore | None
    ranking: tuple[OrderScore, ...]
    recommendation: str
    two_axis: bool = False



def analyze(mechanism: GimbalConfig | GimbalModel, region: Region | None = None,
            step_deg: float = 10.0, sphere_step_deg: float = 10.0) -> Analysis:
    """Analyse a mechanism (a config or a model): its lock, over all attitudes and in ``region``.

    ``step_deg`` spaces the region's grid, ``sphere_step_deg`` the grid of all
    attitudes on which reachability is sampled.
    """
    model = GimbalModel.from_config(mechanism) if isinstance(mechanism, GimbalConfig) \
        else mechanism
    name = mechanism.name if isinstance(mechanism, GimbalConfig) else ""
    seq, names, head = model.sequence.text, model.names, model.two_axis
    limits = tuple((math.degrees(j.min_rad), math.degrees(j.max_rad))
                   for j in model.joints[:model.driven])
    sphere = score_order(seq, Region.full(), limits, sphere_step_deg, names, head)
    reachable = sphere.reachable_fraction if sphere.reachable_fraction is not None else 1.0
    in_region: OrderScore | None = None
    ranking: tuple[OrderScore, ...] = ()
    recommendation = ""
    if region is not None:
        in_region = score_order(seq, region, limits, step_deg, names, head)
        ranking = tuple(compare_orders(region, limits, step_deg, head))
        recommendation = _recommend(in_region, ranking)
    return Analysis(name, seq, names, limits, lock_set(seq), sphere_near_lock(),
                    1.0 - reachable, sphere.blocked_by,
                    _unreachable_tilts(model, sphere_step_deg), region, in_region, ranking,
                    recommendation, head)


def _unreachable_tilts(model: GimbalModel, step_deg: float) -> tuple[tuple[float, float], ...]:
    """Tilt intervals (grid values) where some pan is out of reach at roll 0."""
    pans = [pan for pan, _ in grid(-180.0, 180.0, step_deg, periodic=True)]
    spans: list[tuple[float, float]] = []
    previous = False
    for tilt, _ in grid(-90.0, 90.0, step_deg, periodic=False):
        blocked = not all(_reachable(model, attitude_quaternion(pan, tilt, 0.0)) for pan in pans)
        if blocked and previous:
            spans[-1] = (spans[-1][0], tilt)
        elif blocked:
            spans.append((tilt, tilt))
        previous = blocked
    return tuple(spans)


def reachable_map(analysis: Analysis, pans_deg: Sequence[float], tilts_deg: Sequence[float],
                  roll_deg: float = 0.0) -> tuple[tuple[bool, ...], ...]:
    """Whether the mechanism's joint limits reach each attitude of a pan x tilt grid at
    ``roll_deg`` (a head's pointing directions: its roll is free); rows by tilt."""
    model = mechanism(order_text(analysis.sequence, analysis.two_axis).lower(),
                      analysis.limits_deg, analysis.joints)
    return tuple(tuple(_reachable(model, attitude_quaternion(pan, tilt, roll_deg))
                       for pan in pans_deg) for tilt in tilts_deg)


def _reachable(model: GimbalModel, target: Quaternion) -> bool:
    try:
        model.solve(target)
    except UnreachableError:
        return False
    return True


def _recommend(current: OrderScore, ranking: Sequence[OrderScore]) -> str:
    """The advice, in words: the best order, and what the configured one does (a head's:
    the best mounting, its keyhole)."""
    best, head = ranking[0], current.two_axis
    lock, orders = ("the keyhole", "mounting") if head else ("lock", "axis order")
    where = attitude_words(current.worst_attitude_deg, head)
    mechanism = f"{current.label} ({order_text(current.sequence, head)})"
    does = (f"reaches {lock} {where}" if current.reaches_lock else
            f"comes within {current.min_distance_deg:.0f}° of {lock} {where}")
    if best.sequence == current.sequence or rank_key(best)[:2] == rank_key(current)[:2]:
        return (f"keep your {mechanism}: no {orders} keeps the {lock.split()[-1]} farther "
                f"from this region; it {does} ({current.rates_words()})")
    advice = (f"recommended: {best.label} ({order_text(best.sequence, head)}) keeps "
              f"{'its keyhole' if head else 'the lock'} at {best.lock.attitude}, "
              f"{best.min_distance_deg:.0f}° outside your region "
              f"({best.rates_words()}); your {mechanism} {does}")
    if best.reachable_fraction is not None and best.reachable_fraction < 1.0:
        advice += (f"; with your joint limits in the same positions it reaches "
                   f"{best.reachable_fraction:.0%} of the region, so widen them")
    return advice
