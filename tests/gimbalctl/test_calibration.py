"""Calibration's arithmetic: a marked zero and limits become the axis's config."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gimbalctl import GimbalModel
from gimbalctl.config.rig import default_config, load_config
from gimbalctl.mechanism.calibration import calibrated, full_range, nudged


def test_full_range_is_the_servos_single_turn() -> None:
    pan = default_config().axes[0]  # an XM430-W350: 4096 ticks a turn
    wide = full_range(pan)
    assert (wide.min_deg, wide.max_deg) == pytest.approx(
        sorted((pan.angle_deg(0), pan.angle_deg(4095))))
    assert wide.max_deg - wide.min_deg == pytest.approx(4095 * 360 / 4096)


def test_calibrated_moves_the_zero_and_keeps_a_single_turn_joint_in_its_turn() -> None:
    tilt = default_config().axes[1]
    assert not tilt.needs_multi_turn
    moved = calibrated(tilt, 10.0, -200.0, 100.0)
    assert moved.zero_ticks == round(tilt.ticks(10.0))
    turn = full_range(moved)
    assert moved.min_deg == pytest.approx(turn.min_deg, abs=0.01)
    # 100° marked, 10° of it the zero (moved to a whole tick, 0.088°).
    assert moved.max_deg == pytest.approx(90.0, abs=360 / 4096)


@given(st.integers(0, 2), st.floats(-400.0, 400.0), st.floats(-1.0, 1.0))
def test_nudged_moves_one_joint_and_never_past_its_limits(index: int, step: float,
                                                          start: float) -> None:
    model = GimbalModel.from_config(default_config())
    joints = [start * j.max_rad for j in model.joints]
    goal = nudged(joints, model.joints[index], index, step)
    joint = model.joints[index]
    assert math.degrees(joint.min_rad) <= goal[index] <= math.degrees(joint.max_rad)
    expected = min(max(math.degrees(joints[index]) + step, math.degrees(joint.min_rad)),
                   math.degrees(joint.max_rad))
    assert goal[index] == pytest.approx(expected)
    for n in range(3):
        if n != index:
            assert goal[n] == pytest.approx(math.degrees(joints[n]))


def test_nudged_on_a_head_gives_its_two_joints() -> None:
    """A pan-tilt head's joint target has two values: its free roll is no joint to mark."""
    model = GimbalModel.from_config(load_config(
        Path(__file__).resolve().parents[2] / "configs" / "pan-tilt-sts3215.toml"))
    goal = nudged((0.2, -0.1), model.joints[1], 1, -200.0)
    assert goal == pytest.approx((math.degrees(0.2), -90.0))  # tilt held at its -90° limit
    assert model.goal_of([math.radians(v) for v in goal])[:2] == pytest.approx((0.2, -math.pi / 2))
