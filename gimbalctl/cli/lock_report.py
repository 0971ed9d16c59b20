"""The gimbal-lock analysis in words: the lines ``gimbalctl analyze`` prints."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gimbalctl.analysis.lock import LockSet
    from gimbalctl.analysis.ranking import OrderScore
    from gimbalctl.analysis.report import Analysis


def lock_lines(lock: LockSet, middle_name: str = "its middle joint",
               keyhole_of: str | None = None) -> list[str]:
    """Where one axis order locks; ``middle_name`` names the middle joint.  With
    ``keyhole_of`` (a two-axis head's base joint) the lock is the head's keyhole, where
    that joint is undefined."""
    from gimbalctl.analysis.lock import angle_values

    where = f"{middle_name} ({lock.middle_axis}) at {angle_values(lock.lock_deg)}"
    if keyhole_of is not None:
        return [f"{lock.sequence[:2]}: keyhole with {where}: {lock.text} ({lock.attitude}); "
                f"{keyhole_of} is undefined there"]
    return [f"{lock.sequence}: locks with {where}: {lock.text} ({lock.attitude})"]


def score_lines(score: OrderScore) -> list[str]:
    """How one axis order fares over a region."""
    from gimbalctl.analysis.lock import attitude_words, order_text

    head = score.two_axis
    lines = [f"{score.label} ({order_text(score.sequence, head)}): nearest the "
             f"{'keyhole' if head else 'lock'} {score.min_distance_deg:.1f}° "
             f"{attitude_words(score.worst_attitude_deg, head)}; "
             f"{score.rates_words()} (mean {score.mean_amplification:.2f}×)"]
    if score.reachable_fraction is not None:
        blocked = ", ".join(f"{name} {share:.1%}" for name, share in score.blocked_by)
        lines.append(f"  reachable within the limits: {score.reachable_fraction:.1%}"
                     + (f" (blocked by {blocked})" if blocked else ""))
    return lines


def report_lines(analysis: Analysis) -> list[str]:
    """The whole analysis: the lock, the reach, and the region's ranking and advice."""
    from gimbalctl.analysis.lock import order_label, order_text
    from gimbalctl.orientation.region import deg_text

    head = analysis.two_axis
    label = order_label(analysis.sequence, analysis.joints)
    lines = [f"{analysis.name + ': ' if analysis.name else ''}{label} "
             f"({order_text(analysis.sequence, head)}){', a two-axis head' if head else ''}",
             *lock_lines(analysis.lock, f"its middle joint {analysis.joints[1]}",
                         analysis.joints[0] if head else None)]
    near = ", ".join(f"{share:.1%} beyond {level:g}×" for level, share in analysis.near_lock)
    every, orders = (("pointing directions", "mounting") if head
                     else ("attitudes", "axis order"))
    lines.append(f"joint-rate amplification over all {every} (the same for every "
                 f"{orders}): {near}")
    blocked = ", ".join(f"{name} {share:.1%}" for name, share in analysis.blocked_by)
    lines.append(f"unreachable within the joint limits: {analysis.unreachable_fraction:.1%} "
                 f"of all {every}" + (f" (limit of {blocked})" if blocked else ""))
    if analysis.unreachable_tilts_deg:
        spans = ", ".join(f"{deg_text(lo)}..{deg_text(hi)}"
                          for lo, hi in analysis.unreachable_tilts_deg)
        lines.append(f"  {'' if head else 'with the camera level, '}out of reach at some pan "
                     f"for tilt {spans}")
    if analysis.region is not None and analysis.in_region is not None:
        lines += _region_lines(analysis)
    return lines


def _region_lines(analysis: Analysis) -> list[str]:
    """The working region's part: its score, every order's rank, the advice."""
    from gimbalctl.analysis.lock import order_text

    assert analysis.region is not None and analysis.in_region is not None
    head, region = analysis.two_axis, analysis.region
    where = f"working region: {region.describe()}"
    if head:
        where += (" (its pointing directions: a two-axis head has no roll to give"
                  + (", so the roll range is left out)" if region.roll != (0.0, 0.0) else ")"))
    lines = [where, *("  " + line for line in score_lines(analysis.in_region)),
             f"{'mountings' if head else 'axis orders'} for this region, best first:"]
    for rank, score in enumerate(analysis.ranking, 1):
        # the mechanism's own order by its joints' names, as above; the others by role
        mine = score.sequence == analysis.sequence
        text = order_text(score.sequence, head)
        label, order = ((analysis.in_region.label, f"{text}, yours") if mine
                        else (score.label, text))
        lines.append(f"  {rank:2d}. {label} ({order}): "
                     f"{score.min_distance_deg:.1f}° from {'keyhole' if head else 'lock'}, "
                     f"{score.rates_words()}"
                     + ("" if score.reachable_fraction is None
                        else f", {score.reachable_fraction:.0%} reachable"))
    lines.append(analysis.recommendation)
    return lines
