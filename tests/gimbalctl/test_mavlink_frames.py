"""MAVLink's frames against gimbalctl's: the conversions at the edge, with scipy as oracle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gimbalctl import default_config
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.serve import frames

from .strategies import angles, scipy_xyzw, unit_quaternions

C = np.diag([1.0, -1.0, -1.0])  # FRD <-> FLU
R = math.radians


def test_the_reference_example() -> None:
    # Yaw +20° then pitch -30° (intrinsic Z-Y-X) in FRD, and the same camera in FLU.
    q = frames.pitch_yaw(R(-30), R(20))
    assert q.as_wxyz() == pytest.approx((0.9513, 0.0449, -0.2549, 0.1677), abs=1e-4)
    base = frames.to_base(q, earth=False, heading=0.0)
    assert base.as_wxyz() == pytest.approx((0.9513, 0.0449, 0.2549, -0.1677), abs=1e-4)
    assert base.rotate((1.0, 0.0, 0.0)) == pytest.approx((0.814, -0.296, -0.500), abs=1e-3)
    # The README's table: pitch -30° is tilt +30°, yaw +20° is pan -20°.
    pan, tilt, roll = base.as_euler("ZYX", degrees=True)
    assert (pan, tilt, roll) == pytest.approx((-20.0, 30.0, 0.0), abs=1e-9)


@given(unit_quaternions())
def test_relabelling_is_the_half_turn_about_x(q: Quaternion) -> None:
    got = Rotation.from_quat(scipy_xyzw(frames.relabel(q))).as_matrix()
    want = C @ Rotation.from_quat(scipy_xyzw(q)).as_matrix() @ C
    assert got == pytest.approx(want, abs=1e-9)
    assert frames.relabel(frames.relabel(q)) == q


@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3))
def test_rates_turn_the_same_way_in_both_frames(x: float, y: float, z: float) -> None:
    # A small turn at the FRD rate, relabelled, is the small turn at the converted rate.
    assume(math.hypot(x, y, z) > 1e-3)
    dt = 1e-3
    frd = Quaternion.from_axis_angle((x, y, z), dt * math.hypot(x, y, z))
    flu = frames.rates_to_base(x, y, z)
    expected = Quaternion.from_axis_angle(flu, dt * math.hypot(*flu))
    assert frames.relabel(frd).angle_to(expected) < 1e-9


@given(unit_quaternions(), angles)
def test_earth_frame_takes_the_heading_off(q: Quaternion, heading: float) -> None:
    # The vehicle heading `heading` east of north: earth = heading-yaw * vehicle-frame.
    earth = Quaternion.from_euler("ZYX", (heading, 0.0, 0.0)) * q
    vehicle = frames.to_base(q, earth=False, heading=heading)
    assert frames.to_base(earth, earth=True, heading=heading).angle_to(vehicle) < 1e-9


@pytest.mark.parametrize(("flags", "earth"), [
    (0, False), (frames.YAW_LOCK, True), (frames.YAW_IN_EARTH_FRAME, True),
    (frames.YAW_IN_VEHICLE_FRAME, False), (frames.YAW_LOCK | frames.YAW_IN_VEHICLE_FRAME, False),
    (frames.ROLL_LOCK | frames.PITCH_LOCK, False)])
def test_which_frame_a_setpoint_yaws_in(flags: int, earth: bool) -> None:
    assert frames.yaw_in_earth_frame(flags) is earth


@pytest.mark.parametrize("values", [[math.nan] * 4, [0.0] * 4, [1.0, math.nan, 0.0, 0.0],
                                    [1.0, 0.0, 0.0], [math.inf, 0, 0, 0]])
def test_quaternions_that_mean_nothing(values: list[float]) -> None:
    assert frames.setpoint(values) is None


def test_a_setpoint_is_normalised() -> None:
    q = frames.setpoint([2.0, 0.0, 0.0, 0.0])
    assert q is not None and q.as_wxyz() == (1.0, 0.0, 0.0, 0.0)


@given(st.floats(-1.5, 1.5), angles)
def test_pitch_and_yaw_read_back(pitch: float, yaw: float) -> None:
    assert frames.pitch_yaw_of(frames.pitch_yaw(pitch, yaw)) == pytest.approx((pitch, yaw),
                                                                              abs=1e-9)


def test_limits_mirror_pitch_and_yaw() -> None:
    lim = frames.limits(default_config().axes)
    assert (lim["yaw_min"], lim["yaw_max"]) == pytest.approx((-math.pi, math.pi))
    assert (lim["pitch_min"], lim["pitch_max"]) == pytest.approx((R(-120), R(120)))
    from dataclasses import replace
    axes = default_config().axes
    tilted = (axes[0], replace(axes[1], min_deg=-30.0, max_deg=90.0), axes[2])
    lim = frames.limits(tilted)
    # Tilt up to 90° down is MAVLink pitch down to -90°; tilt -30° (up) is pitch +30°.
    assert (lim["pitch_min"], lim["pitch_max"]) == pytest.approx((R(-90), R(30)))
    # A pan-tilt head cannot roll: its roll range is none (0), not unknown.
    head = frames.limits(axes[:2])
    assert (head["roll_min"], head["roll_max"]) == (0.0, 0.0)
    assert head["pitch_min"] == pytest.approx(R(-120))
    # Three joints with none about x (ZYZ): no roll joint, so its range is unknown (NaN).
    assert math.isnan(frames.limits((*axes[:2], replace(axes[2], axis="z")))["roll_min"])


@given(st.floats(-1000, 1000), st.floats(-1000, 1000), st.floats(-100, 100), angles)
def test_roi_direction_in_the_base_frame(north: float, east: float, up: float,
                                         heading: float) -> None:
    lat0, lon0, alt0 = 47.0, 8.0, 400.0
    lat = lat0 + math.degrees(north / frames.EARTH_RADIUS_M)
    lon = lon0 + math.degrees(east / (frames.EARTH_RADIUS_M * math.cos(R(lat0))))
    got = frames.roi_direction((lat0, lon0, alt0), (lat, lon, alt0 + up), heading)
    # Oracle: NED, turned into the vehicle's heading (FRD), relabelled as FLU.
    frd = Rotation.from_euler("z", heading).inv().apply([north, east, -up])
    assert got == pytest.approx(C @ frd, abs=1e-6)
