"""Online trajectories and braking as pure functions: no bus, no clock."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalctl import GimbalModel, Joint
from gimbalctl.motion.braking import braking_rate, short_of, stopping_distance, within_limits
from gimbalctl.motion.trajectory import JointState, braking, joint_move, rest_to_rest_time, track

R = math.radians
SPEED, ACCEL = R(180), R(720)


def rig(jerk: float = math.inf) -> GimbalModel:
    return GimbalModel([Joint("pan", "z", -math.pi, math.pi, SPEED, ACCEL, jerk),
                        Joint("tilt", "y", -R(120), R(120), SPEED, ACCEL, jerk),
                        Joint("roll", "x", -R(90), R(90), SPEED, ACCEL, jerk)])


speeds = st.floats(-SPEED, SPEED)
accels = st.floats(-ACCEL, ACCEL)


@settings(max_examples=60)
@given(v=st.tuples(speeds, speeds, speeds), a=st.tuples(accels, accels, accels))
def test_braking_stops_every_joint_within_v2_over_2a(v: tuple[float, float, float],
                                                     a: tuple[float, float, float]) -> None:
    start = JointState((0.0, 0.0, 0.0), v, a)
    stop = braking(rig(), start)
    for k in range(3):
        # From velocity v and acceleration a, braking at ACCEL: no further than the
        # distance of the v reached while the acceleration is taken off (infinite jerk).
        assert abs(stop.final[k]) <= stopping_distance(v[k], ACCEL) + 1e-9
        assert stop.final[k] * v[k] >= -1e-12  # never backwards
    assert stop.state(stop.duration).velocity == (0.0, 0.0, 0.0)


def test_the_braking_rate_stops_within_the_distance_a_cycle_at_a_time() -> None:
    dt = 0.01
    for distance in (R(0.5), R(5), R(40)):
        v, p = braking_rate(distance, ACCEL, dt), 0.0
        while v > 0:
            p += v * dt
            v -= ACCEL * dt
        assert p <= distance + ACCEL * dt * dt / 8 + 1e-12  # (the last step's rounding)
    assert braking_rate(0.0, ACCEL, dt) == 0.0 and braking_rate(-1.0, ACCEL, dt) == 0.0


def test_goals_are_kept_inside_limits_and_short_of_a_target() -> None:
    model = rig()
    state = JointState((R(181), R(119.9), 0.0), (SPEED, SPEED, 0.0))
    kept = within_limits(state, model.joints, 0.01)
    assert kept.position[0] == pytest.approx(math.pi) and kept.velocity[0] == 0.0
    assert kept.velocity[1] <= braking_rate(R(0.1), ACCEL, 0.01) + 1e-12
    past = short_of(JointState((R(50), R(-5), 0.0), (1.0, -1.0, 0.0)), (0.0, 0.0, 0.0),
                    (R(40), R(-10), 0.0))
    assert past.position == (R(40), R(-5), 0.0) and past.velocity == (0.0, -1.0, 0.0)


@settings(max_examples=40)
@given(d=st.floats(-2 * math.pi, 2 * math.pi), jerk=st.sampled_from([math.inf, R(7200)]))
def test_a_joint_move_takes_the_time_optimal_bound(d: float, jerk: float) -> None:
    model = rig(jerk)
    move = joint_move(model, JointState((0.0, 0.0, 0.0)), (d, 0.0, 0.0))
    assert move.duration == pytest.approx(rest_to_rest_time(d, model.joints[0]), abs=1e-9)
    assert move.final == pytest.approx((d, 0.0, 0.0), abs=1e-12)


def test_the_trapezoid_bound_in_closed_form() -> None:
    joint = rig().joints[0]
    assert rest_to_rest_time(R(90), joint) == pytest.approx(0.75)  # 0.5 + 0.25
    assert rest_to_rest_time(R(20), joint) == pytest.approx(2 * math.sqrt(R(20) / ACCEL))


def test_tracking_intercepts_a_moving_target_and_rides_along() -> None:
    """From rest behind a target moving at 90°/s: never faster than the limits, then on it
    at its speed (the target's own motion is planned for, not chased)."""
    model = rig()
    state, dt = JointState((0.0, 0.0, 0.0)), 0.01
    v = R(90)
    for k in range(1, 201):
        t = k * dt
        new = track(model, state, (R(10) + v * t, 0.0, 0.0), (v, 0.0, 0.0), dt)
        assert abs(new.velocity[0]) <= SPEED * (1 + 1e-9)
        assert abs(new.velocity[0] - state.velocity[0]) <= ACCEL * dt * (1 + 1e-6)
        state = new
    assert state.position[0] == pytest.approx(R(10) + v * 2.0 + v * dt, abs=1e-6)
    assert state.velocity[0] == pytest.approx(v, abs=1e-9)


def test_a_step_ruckig_cannot_plan_is_still_a_bounded_step_onto_the_target() -> None:
    from gimbalctl.motion.trajectory import _step_towards

    model = rig()
    state = JointState((0.0, 0.0, 0.0), (SPEED, 0.0, 0.0))
    for _ in range(300):
        state = _step_towards(model, state, (R(30), 0.0, 0.0), (0.0, 0.0, 0.0), 0.01)
        assert abs(state.velocity[0]) <= SPEED and abs(state.acceleration[0]) <= ACCEL + 1e-9
    assert state.position[0] == pytest.approx(R(30), abs=R(0.5))
