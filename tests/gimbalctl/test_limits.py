"""The one joint-limit rule: the predicate, its tolerance, its error, and its users agree."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gimbalctl.config.rig import AxisConfig
from gimbalctl.errors import UnreachableError
from gimbalctl.mechanism import limits

from .bus_rigs import RIGS, rig_config, sim_url

angles = st.floats(-10.0, 10.0, allow_nan=False)


@given(angles, angles, st.floats(0.0, 1.0))
def test_within_accepts_the_range_and_rounding_noise_only(a: float, b: float,
                                                          t: float) -> None:
    low, high = min(a, b), max(a, b)
    assert limits.within(low + t * (high - low), low, high)
    assert limits.within(high + 0.5e-9, low, high) and limits.within(low - 0.5e-9, low, high)
    assert not limits.within(high + 1e-8, low, high)
    assert not limits.within(low - 1e-8, low, high)
    assert limits.within(limits.clamp(a * 3.0, low, high), low, high)


def test_the_error_names_the_joint_the_angle_and_the_limit() -> None:
    error = limits.limit_error("tilt", math.radians(40.0), math.radians(-30.0),
                               math.radians(30.0))
    assert isinstance(error, UnreachableError)
    assert str(error) == "tilt 40.0° is beyond its limit of 30.0°"
    assert (error.axis, error.angle_deg, error.limit_deg) == pytest.approx(("tilt", 40.0, 30.0))
    near = limits.limit_error("pan", math.radians(-60.029), math.radians(-60.0), 0.0,
                              context="Goal_Position 1365: ")
    # Shown with the digits that tell the angle from the limit.
    assert str(near) == "Goal_Position 1365: pan -60.029° is beyond its limit of -60.0°"
    with pytest.raises(UnreachableError, match="roll"):
        limits.check("roll", 1.6, -1.5, 1.5)
    limits.check("roll", 1.5 + 1e-10, -1.5, 1.5)


@pytest.mark.parametrize("protocol", list(RIGS))
def test_tick_range_is_the_ticks_the_bus_guard_accepts(protocol: str) -> None:
    config = rig_config(protocol, sim_url(protocol), limits=(-60.0, 90.0))
    for axis in config.axes:  # directions +1 and -1
        low, high = limits.tick_range(axis)
        for ticks, inside in ((low, True), (high, True), (low - 1, False), (high + 1, False)):
            assert limits.within(_angle(axis, ticks), *limits.axis_limits(axis)) is inside


def _angle(axis: AxisConfig, ticks: int) -> float:
    return math.radians(axis.angle_deg(ticks))
