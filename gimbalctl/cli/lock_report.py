"""The gimbal-lock analysis in words: the lines ``gimbalctl analyze`` prints."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gimbalctl.analysis.lock import LockSet
    from gimbalctl.analysis.ranking import OrderScore
    from gimbalctl.analysis.report import Analysis


def lock_lines(lock: LockSet, middle_name: str = "its middle joint") -> list[str]:
    """Where one axis order locks; ``middle_name`` names the middle joint."""
    from gimbalctl.analysis.lock import angle_values

    return [f"{lock.sequence}: locks with {middle_name} ({lock.middle_axis}) at "
            f"{angle_values(lock.lock_deg)}: {lock.text} ({lock.attitude})"]


def score_lines(score: OrderScore) -> list[str]:
    """How one axis order fares over a region."""
    from gimbalctl.analysis.lock import attitude_words

    lines = [f"{score.label} ({score.sequence}): nearest the lock "
             f"{score.min_distance_deg:.1f}° {attitude_words(score.worst_attitude_deg)}; "
             f"{score.rates_words()} (mean {score.mean_amplification:.2f}×)"]
    if score.reachable_fraction is not None:
        blocked = ", ".join(f"{name} {share:.1%}" for name, share in score.blocked_by)
        lines.append(f"  reachable within the limits: {score.reachable_fraction:.1%}"
                     + (f" (blocked by {blocked})" if blocked else ""))
    return lines


def report_lines(analysis: Analysis) -> list[str]:
    """The whole analysis: the lock, the reach, and the region's ranking and advice."""
    from gimbalctl.analysis.lock import order_label
    from gimbalctl.orientation.region import deg_text

    label = order_label(analysis.sequence, analysis.joints)
    lines = [f"{analysis.name + ': ' if analysis.name else ''}{label} ({analysis.sequence})",
             *lock_lines(analysis.lock, f"its middle joint {analysis.joints[1]}")]
    near = ", ".join(f"{share:.1%} beyond {level:g}×" for level, share in analysis.near_lock)
    lines.append(f"joint-rate amplification over all attitudes (the same for every axis "
                 f"order): {near}")
    blocked = ", ".join(f"{name} {share:.1%}" for name, share in analysis.blocked_by)
    lines.append(f"unreachable within the joint limits: {analysis.unreachable_fraction:.1%} "
                 "of all attitudes" + (f" (limit of {blocked})" if blocked else ""))
    if analysis.unreachable_tilts_deg:
        spans = ", ".join(f"{deg_text(lo)}..{deg_text(hi)}"
                          for lo, hi in analysis.unreachable_tilts_deg)
        lines.append(f"  with the camera level, out of reach at some pan for tilt {spans}")
    if analysis.region is not None and analysis.in_region is not None:
        lines += _region_lines(analysis)
    return lines


def _region_lines(analysis: Analysis) -> list[str]:
    """The working region's part: its score, every order's rank, the advice."""
    assert analysis.region is not None and analysis.in_region is not None
    lines = [f"working region: {analysis.region.describe()}",
             *("  " + line for line in score_lines(analysis.in_region)),
             "axis orders for this region, best first:"]
    for rank, score in enumerate(analysis.ranking, 1):
        # the mechanism's own order by its joints' names, as above; the others by role
        mine = score.sequence == analysis.sequence
        label, order = ((analysis.in_region.label, f"{score.sequence}, yours") if mine
                        else (score.label, score.sequence))
        lines.append(f"  {rank:2d}. {label} ({order}): "
                     f"{score.min_distance_deg:.1f}° from lock, {score.rates_words()}"
                     + ("" if score.reachable_fraction is None
                        else f", {score.reachable_fraction:.0%} reachable"))
    lines.append(analysis.recommendation)
    return lines
