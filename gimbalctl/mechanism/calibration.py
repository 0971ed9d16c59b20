"""Calibration: a joint's zero and limits from where the user marks them.

``gimbalctl calibrate`` jogs each joint (``nudged``, kept within the joint limits by the one
limit rule) over its servo's whole single-turn range (``full_range``) and turns the marked
angles into an axis with its new zero and limits (``calibrated``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

from gimbalctl.config.rig import AxisConfig
from gimbalctl.mechanism import limits
from gimbalctl.mechanism.kinematics import Joint


def full_range(axis: AxisConfig) -> AxisConfig:
    """The axis with its limits opened to the servo's whole single-turn range."""
    model = axis.servo.servo_model
    ends = sorted((axis.angle_deg(model.tick_min), axis.angle_deg(model.tick_max)))
    return replace(axis, min_deg=ends[0], max_deg=ends[1])


def calibrated(axis: AxisConfig, zero_deg: float, low_deg: float, high_deg: float,
               ) -> AxisConfig:
    """The axis with its zero moved to ``zero_deg`` and limits at the marked angles
    (within one servo turn, if the axis was single-turn)."""
    zero_ticks = round(axis.ticks(zero_deg))
    moved = replace(axis, zero_ticks=zero_ticks)
    low, high = sorted(moved.angle_deg(axis.ticks(d)) for d in (low_deg, high_deg))
    if not axis.needs_multi_turn:
        # Keep a single-turn joint inside what its servo reaches in one turn.
        turn = full_range(moved)
        low, high = max(low, turn.min_deg), min(high, turn.max_deg)
    return replace(moved, min_deg=round(low, 2), max_deg=round(high, 2))


def nudged(joints: Sequence[float], joint: Joint, index: int,
           step_deg: float) -> tuple[float, ...]:
    """The joint angles ``joints`` (radians in, degrees out: as many as given, so a
    pan-tilt head's two driven ones give a joint target of two) with joint ``index``
    moved by ``step_deg``, held within its limits."""
    goal = [math.degrees(v) for v in joints]
    low, high = math.degrees(joint.min_rad), math.degrees(joint.max_rad)
    goal[index] = limits.clamp(goal[index] + step_deg, low, high)
    return tuple(goal)
