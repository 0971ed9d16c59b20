"""The joint-limit rule, in one place: a joint may reach its limits, never pass them.

The bus guard, servo setup and calibrate (and the planner's check) all ask this module, so
they agree on what "within the limits" means, with one tolerance (the rounding noise of a
radian computation), and say it in one sentence when a joint is not.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from gimbalctl.errors import UnreachableError

if TYPE_CHECKING:
    from gimbalctl.config.rig import AxisConfig

LIMIT_SLACK_RAD = 1e-9  # rounding noise at a limit is not a violation


def within(angle: float, low: float, high: float) -> bool:
    """Whether ``angle`` lies in ``low..high`` (radians), rounding noise allowed."""
    return low - LIMIT_SLACK_RAD <= angle <= high + LIMIT_SLACK_RAD


def clamp(angle: float, low: float, high: float) -> float:
    """``angle`` brought into ``low..high``."""
    return min(max(angle, low), high)


def limit_error(name: str, angle: float, low: float, high: float,
                context: str = "") -> UnreachableError:
    """The error for joint ``name`` at ``angle`` (radians) outside ``low..high``;
    ``context`` leads the message (``"Goal_Position 1365: "``)."""
    deg = math.degrees(angle)
    limit = math.degrees(low if angle < low else high)
    shown = next((f"{deg:.{d}f}" for d in (1, 3) if f"{deg:.{d}f}" != f"{limit:.{d}f}"),
                 f"{deg:.6f}")
    return UnreachableError(f"{context}{name} {shown}° is beyond its limit of {limit:.1f}°",
                            axis=name, angle_deg=deg, limit_deg=limit)


def check(name: str, angle: float, low: float, high: float, context: str = "") -> None:
    """UnreachableError (see ``limit_error``) unless ``angle`` is ``within`` the limits."""
    if not within(angle, low, high):
        raise limit_error(name, angle, low, high, context)


def axis_limits(axis: AxisConfig) -> tuple[float, float]:
    """An axis's joint limits in radians."""
    return math.radians(axis.min_deg), math.radians(axis.max_deg)


def tick_range(axis: AxisConfig) -> tuple[int, int]:
    """The whole servo ticks whose joint angles lie within the axis's limits."""
    low, high = axis_limits(axis)
    ends = sorted(axis.ticks(math.degrees(a)) for a in (low - LIMIT_SLACK_RAD,
                                                         high + LIMIT_SLACK_RAD))
    return math.ceil(ends[0]), math.floor(ends[1])
