"""The jog frames: in the operator's, each turn adds to its own attitude angle alone."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gimbalctl.orientation.frames import horizontal_axis, turned
from gimbalctl.orientation.quaternion import Quaternion

pans = st.floats(-180, 180)
tilts = st.floats(-80, 80)
rolls = st.floats(-170, 170)
steps = st.floats(-9, 9)


def attitude(pan: float, tilt: float, roll: float) -> Quaternion:
    return Quaternion.from_euler("ZYX", (pan, tilt, roll), degrees=True)


@given(pans, tilts, rolls, steps, st.sampled_from(["pan", "tilt", "roll"]))
def test_an_operator_turn_changes_its_own_attitude_angle_only(
        pan: float, tilt: float, roll: float, step: float, axis: str) -> None:
    start = attitude(pan, tilt, roll)
    expected = {"pan": (pan + step, tilt, roll), "tilt": (pan, tilt + step, roll),
                "roll": (pan, tilt, roll + step)}[axis]
    got = turned(start, math.radians(step), axis)
    assert got.angle_to(attitude(*expected)) < 1e-9


@given(pans, tilts, rolls)
def test_the_horizontal_axis_is_level_and_square_to_the_optical_axis(
        pan: float, tilt: float, roll: float) -> None:
    q = attitude(pan, tilt, roll)
    h = horizontal_axis(q)
    ahead = q.rotate((1.0, 0.0, 0.0))
    assert h[2] == 0.0 and math.isclose(math.hypot(*h), 1.0)
    assert abs(sum(a * b for a, b in zip(h, ahead, strict=True))) < 1e-9
    level_left = q.rotate((0.0, 1.0, 0.0)) if abs(roll) < 1e-12 else None
    if level_left is not None:
        assert all(math.isclose(a, b, abs_tol=1e-9) for a, b in zip(h, level_left, strict=True))


def test_the_camera_frame_pan_of_a_tilted_camera_rolls_the_horizon() -> None:
    start = attitude(30, -20, 0)
    _, _, roll = turned(start, math.radians(15), "pan", "camera").as_euler("ZYX", degrees=True)
    assert roll == pytest.approx(-5.38, abs=0.01)
    _, _, roll = turned(start, math.radians(15), "pan").as_euler("ZYX", degrees=True)
    assert roll == pytest.approx(0.0, abs=1e-9)
    base = turned(start, math.radians(15), (0.0, 0.0, 1.0), "base")
    assert base.angle_to(attitude(45, -20, 0)) < 1e-9


def test_the_operator_frame_takes_named_turns_only() -> None:
    with pytest.raises(ValueError, match="operator's frame turns pan, tilt or roll"):
        turned(Quaternion(1, 0, 0, 0), 0.1, (1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="unknown frame"):
        turned(Quaternion(1, 0, 0, 0), 0.1, "pan", "world")
