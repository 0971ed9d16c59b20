"""The motor model in closed form: any starting motion reaches its goal within the limits,
and the state at a time does not depend on how the time was cut into steps."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_sim.motor import AMBIENT_C, COOL_TAU_S, HEAT_C_PER_S, Drive, Motor
from firmware_sim.servo import SimServo

ACCEL_CAP = 50_000.0
FAR = 1e7  # seconds: long past any move here
speeds = st.floats(-3000, 3000)
positions = st.floats(-20_000, 20_000)


def drive(target: float | None, vmax: float = 1500.0, amax: float = 4000.0,
          velocity: float | None = None) -> Drive:
    return Drive(True, target, velocity, vmax, amax, ACCEL_CAP, 3000.0)


def moving(x: float, v: float) -> Motor:
    motor = Motor(x)
    motor.velocity = v
    return motor


@given(x=positions, v=speeds, target=positions, vmax=st.floats(10, 3000),
       amax=st.floats(10, 20_000))
def test_any_start_comes_to_rest_at_the_target(x: float, v: float, target: float, vmax: float,
                                               amax: float) -> None:
    motor = moving(x, v)
    motor.run(FAR, drive(target, vmax, amax), 1e9, frozenset())
    assert (motor.position, motor.velocity) == (target, 0.0)


@given(x=positions, v=speeds, target=positions, cuts=st.lists(st.floats(0.0, 3.0), max_size=8))
def test_the_state_does_not_depend_on_the_steps(x: float, v: float, target: float,
                                                cuts: list[float]) -> None:
    whole, stepped = moving(x, v), moving(x, v)
    total = sum(cuts)
    whole.run(total, drive(target), 1e9, frozenset())
    for cut in cuts:
        stepped.run(cut, drive(target), 1e9, frozenset())
    assert stepped.position == pytest.approx(whole.position, abs=1e-6)
    assert stepped.velocity == pytest.approx(whole.velocity, abs=1e-6)


@given(x=positions, v=speeds, target=positions, vmax=st.floats(10, 3000),
       amax=st.floats(10, 20_000), t=st.floats(0.0, 20.0))
def test_speed_and_acceleration_stay_within_the_profile(x: float, v: float, target: float,
                                                        vmax: float, amax: float,
                                                        t: float) -> None:
    motor = moving(x, v)
    before = motor.velocity
    motor.run(t, drive(target, vmax, amax), 1e9, frozenset())
    # Never faster than the start or vmax; never changes speed faster than amax.
    assert abs(motor.velocity) <= max(abs(before), vmax) * (1 + 1e-9) + 1e-9
    assert abs(motor.velocity - before) <= amax * t * (1 + 1e-9) + 1e-6


def test_velocity_mode_ramps_then_holds_the_goal_velocity() -> None:
    motor = Motor(0.0)
    motor.run(0.25, drive(None, amax=4000.0, velocity=2000.0), 1e9, frozenset())
    assert motor.velocity == 1000.0 and motor.position == 4000.0 * 0.25**2 / 2
    motor.run(10.0, drive(None, amax=4000.0, velocity=2000.0), 1e9, frozenset())
    assert motor.velocity == 2000.0


def test_a_month_of_idle_time_is_one_exact_step() -> None:
    motor = Motor(100.0)
    motor.temperature = 60.0
    month = 30 * 86400.0
    ran, event = motor.run(month, drive(100.0), 1e9, frozenset())
    assert (ran, event, motor.position, motor.clock_s) == (month, None, 100.0, month)
    assert motor.temperature == AMBIENT_C  # cooled for 8640 time constants


def test_overheating_fires_when_the_temperature_crosses_the_limit() -> None:
    motor = Motor(0.0)
    # Held against 80 % of stall torque: heats towards 25 + 0.5 * 0.64 * 300 = 121 °C.
    held = Drive(True, 0.0, None, 1000.0, 1000.0, ACCEL_CAP, 3000.0, external=0.8)
    steady = AMBIENT_C + HEAT_C_PER_S * 0.8**2 * COOL_TAU_S
    expected = -COOL_TAU_S * math.log((70.0 - steady) / (AMBIENT_C - steady))
    ran, event = motor.run(1e6, held, 70.0, frozenset())
    assert event == "overheating"
    assert abs(ran - expected) < 1e-6 and abs(motor.temperature - 70.0) < 1e-6


def test_a_servo_state_30_days_old_is_the_state_at_rest_it_reached() -> None:
    servo = SimServo("XM430-W350")
    servo.poke_item("Torque_Enable", 1)
    servo.poke_item("Goal_Position", 3000)
    servo.advance(30 * 86400.0)
    assert servo.read_item("Present_Position") == 3000 and servo.read_item("Moving") == 0
    assert servo.read_item("Realtime_Tick") == (30 * 86400 * 1000) % 32768
