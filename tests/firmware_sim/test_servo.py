"""SimServo physics and firmware state: profiles, modes, offsets, load, heat, faults."""

from __future__ import annotations

import json
import math

import pytest

from firmware_sim import servo as servo_module
from firmware_sim.models import MODELS, Fault, model_by_name
from firmware_sim.servo import SimServo

STEP = 0.001
X_VELOCITY_UNIT = 0.229 / 60 * 4096  # ticks/s per unit (e-Manual "Profile Velocity")
X_ACCEL_UNIT = 214.577 / 3600 * 4096  # ticks/s² per unit (e-Manual "Profile Acceleration")


def trapezoid_time(distance: float, v: float, a: float) -> float:
    """Duration of a rest-to-rest trapezoidal (or triangular) move."""
    if distance >= v * v / a:
        return distance / v + v / a
    return 2 * math.sqrt(distance / a)


def trapezoid_position(t: float, distance: float, v: float, a: float) -> float:
    """Distance covered after ``t`` seconds of that move."""
    v = min(v, math.sqrt(distance * a))  # peak speed of a triangular move
    total = trapezoid_time(distance, v, a)
    if t >= total:
        return distance
    if t < v / a:
        return a * t * t / 2
    if t > total - v / a:
        return distance - a * (total - t) ** 2 / 2
    return v * v / (2 * a) + v * (t - v / a)


def check_move(servo: SimServo, distance: int, v: float, a: float) -> int:
    """Move ``distance`` ticks up from where the servo stands and compare every millisecond
    of it with the trapezoid of peak speed ``v`` and acceleration ``a``; returns the peak
    |Present Velocity| register value."""
    velocity = "Present_Velocity" if servo.model.has("Present_Velocity") else "Present_Speed"
    start = servo.read_item("Present_Position")
    servo.poke_item("Goal_Position", start + distance)
    total = trapezoid_time(distance, min(v, math.sqrt(distance * a)), a)
    peak, worst = 0, 0.0
    for step in range(1, round((total + 0.1) / STEP)):
        servo.advance(STEP)
        expected = start + trapezoid_position(step * STEP, distance, v, a)
        worst = max(worst, abs(servo.read_item("Present_Position") - expected))
        peak = max(peak, abs(servo.read_item(velocity)))
    # Within quantisation (half a tick) plus one physics step of travel at the peak speed.
    assert worst <= 0.5 + v * STEP, f"trajectory off the trapezoid by {worst:.1f} ticks"
    assert servo.read_item("Present_Position") == start + distance
    assert servo.read_item("Moving") == 0
    return peak


def run_move(servo: SimServo, goal: int, timeout: float = 10.0) -> int:
    """Write the goal and step until the servo has arrived; the peak |velocity|."""
    velocity = "Present_Velocity" if servo.model.has("Present_Velocity") else "Present_Speed"
    servo.poke_item("Goal_Position", goal)
    t, peak = 0.0, 0
    while t < timeout:
        servo.advance(STEP)
        t += STEP
        peak = max(peak, abs(servo.read_item(velocity)))
        if servo.read_item("Present_Position") == goal and not servo.read_item("Moving"):
            return peak
    raise AssertionError(f"no arrival at {goal} within {timeout} s")


def torque_on(model: str = "XM430-W350", **items: int) -> SimServo:
    servo = SimServo(model)
    for name, value in items.items():
        servo.poke_item(name, value)
    servo.poke_item("Torque_Enable", 1)
    return servo


@pytest.mark.parametrize(("pv", "pa", "distance"), [(50, 20, 1000), (50, 20, 60), (120, 5, 1500)])
def test_velocity_profile_takes_the_trapezoid_time(pv: int, pa: int, distance: int) -> None:
    servo = torque_on(Profile_Velocity=pv, Profile_Acceleration=pa)
    peak = check_move(servo, distance, pv * X_VELOCITY_UNIT, pa * X_ACCEL_UNIT)
    assert peak <= pv


def test_time_based_profile_arrives_at_the_profile_time() -> None:
    servo = torque_on(Drive_Mode=4, Profile_Velocity=1000, Profile_Acceleration=250)  # ms
    v = 1000 / 0.75  # 1000 ticks in 1 s with 0.25 s ramps
    peak = check_move(servo, 1000, v, v / 0.25)
    assert peak == round(v / X_VELOCITY_UNIT)


def test_unlimited_profile_is_bounded_by_the_datasheet_speed() -> None:
    servo = torque_on()  # Profile Velocity 0 = unlimited
    peak = run_move(servo, 2048 + 3000)
    assert peak == round(46.0 / 0.229)  # XM430-W350: 46 rpm no-load at 12 V


def test_velocity_limit_register_bounds_the_speed() -> None:
    servo = torque_on(Velocity_Limit=100)
    peak = run_move(servo, 2048 + 3000)
    assert peak == 100


def test_velocity_mode_follows_goal_velocity() -> None:
    servo = torque_on(Operating_Mode=1)
    servo.poke_item("Goal_Velocity", -100)
    servo.advance(1.0)
    start = servo.read_item("Present_Position")
    servo.advance(1.0)
    assert servo.read_item("Present_Velocity") == -100
    assert servo.read_item("Present_Position") - start == pytest.approx(-100 * X_VELOCITY_UNIT,
                                                                         abs=1)


def test_extended_mode_goes_past_one_turn_and_reboot_wraps() -> None:
    servo = torque_on(Operating_Mode=4)
    run_move(servo, 2048 + 3 * 4096)
    assert servo.read_item("Present_Position") == 2048 + 3 * 4096
    servo.reboot()
    assert servo.read_item("Present_Position") == 2048
    assert servo.read_item("Operating_Mode") == 4  # EEPROM kept
    assert servo.read_item("Torque_Enable") == 0  # RAM back to defaults


def test_homing_offset_and_reverse_shift_present_position() -> None:
    servo = SimServo("XM430-W350")
    servo.poke_item("Homing_Offset", 100)
    assert servo.read_item("Present_Position") == 2048 + 100
    servo.poke_item("Drive_Mode", 1)
    assert servo.read_item("Present_Position") == 4095 - 2048 + 100
    servo.poke_item("Torque_Enable", 1)
    run_move(servo, 1000)
    servo.poke_item("Drive_Mode", 0)
    assert servo.read_item("Present_Position") == 4095 - (1000 - 100) + 100


def test_large_offset_is_ignored_in_single_turn_mode() -> None:
    servo = SimServo("XM430-W350")
    servo.poke_item("Homing_Offset", 2000)
    assert servo.read_item("Present_Position") == 2048
    servo.poke_item("Operating_Mode", 4)
    assert servo.read_item("Present_Position") == 4048


def test_load_follows_acceleration_and_external_torque() -> None:
    servo = torque_on(Profile_Velocity=100, Profile_Acceleration=10)
    servo.poke_item("Goal_Position", 2048 + 2000)
    servo.advance(0.1)  # accelerating
    accelerating = servo.read_item("Present_Current")
    servo.advance(1.0)  # cruising
    cruising = servo.read_item("Present_Current")
    accel_fraction = 10 * X_ACCEL_UNIT / (46.0 / 60 * 4096 / servo_module.ACCEL_TIME_S)
    assert accelerating == round(accel_fraction * 2.3 / 0.00269)
    assert cruising == 0
    holding = torque_on()
    holding.external_torque = 2.05  # half the 4.1 N·m stall torque
    holding.advance(0.5)
    assert holding.read_item("Present_Current") == round(-0.5 * 2.3 / 0.00269)
    assert holding.read_item("Present_Position") == 2048


def test_torque_off_horn_moves_only_under_enough_external_torque() -> None:
    servo = SimServo("XM430-W350")
    servo.external_torque = 0.5 * servo_module.BACKDRIVE_FRICTION * 4.1
    servo.advance(1.0)
    assert servo.read_item("Present_Position") == 2048
    servo.external_torque = -0.5
    servo.advance(1.0)
    expected = (0.5 / 4.1 - servo_module.BACKDRIVE_FRICTION) * 46.0 / 60 * 4096
    assert servo.read_item("Present_Position") == round(2048 - expected)


def test_persistent_overload_raises_the_error_and_drops_torque() -> None:
    servo = torque_on()
    servo.external_torque = 5.0  # beyond the stall torque
    servo.advance(servo_module.OVERLOAD_TIME_S - 0.1)
    assert servo.read_item("Hardware_Error_Status") == 0
    servo.advance(0.2)
    assert servo.read_item("Hardware_Error_Status") == 0x20
    assert servo.read_item("Torque_Enable") == 0


def test_temperature_rises_under_load_and_cools() -> None:
    servo = torque_on()
    servo.external_torque = 0.8 * 4.1
    servo.advance(120.0)
    steady = 25 + servo_module.HEAT_C_PER_S * 0.8**2 * servo_module.COOL_TAU_S
    expected = steady + (25 - steady) * math.exp(-120.0 / servo_module.COOL_TAU_S)
    assert servo.read_item("Present_Temperature") == pytest.approx(expected, abs=1)
    servo.external_torque = 0.0
    servo.advance(600.0)
    cooled = 25 + (expected - 25) * math.exp(-600.0 / servo_module.COOL_TAU_S)
    assert servo.read_item("Present_Temperature") == pytest.approx(cooled, abs=1)


def test_overheating_raises_the_error() -> None:
    servo = torque_on(Temperature_Limit=30)
    servo.external_torque = 0.9 * 4.1
    servo.advance(30.0)
    assert servo.read_item("Hardware_Error_Status") == 0x04
    assert servo.read_item("Torque_Enable") == 0


@pytest.mark.parametrize(("model", "volts", "torque_after"), [
    ("XM430-W350", 8.0, 1),  # voltage bit not in the default Shutdown 52: torque stays
    ("XL330-M288", 8.0, 0),  # XL330's default Shutdown 53 includes it
])
def test_input_voltage_outside_limits_raises_the_voltage_error(model: str, volts: float,
                                                               torque_after: int) -> None:
    servo = torque_on(model)
    servo.input_voltage = volts
    servo.advance(0.01)
    assert servo.read_item("Present_Input_Voltage") == round(volts * 10)
    assert servo.read_item("Hardware_Error_Status") == 0x01
    assert servo.read_item("Torque_Enable") == torque_after


def test_ax12a_moving_speed_and_units() -> None:
    servo = torque_on("AX-12A", Moving_Speed=300, Present_Position=100)  # 300 x 0.111 rpm
    ticks_per_rev = 1024 * 360 / 300
    v = 300 * 0.111 / 60 * ticks_per_rev
    a = 59.0 / 60 * ticks_per_rev / servo_module.ACCEL_TIME_S  # AX: no acceleration setting
    assert check_move(servo, 800, v, a) == 300


@pytest.mark.parametrize(("items", "v", "a"), [
    ({"Goal_Speed": 1000, "Acceleration": 10}, 1000, 1000),  # step/s, 100 step/s² per unit
    ({"Goal_Time": 500}, 2000, 50 / 60 * 4096 / servo_module.ACCEL_TIME_S),  # 1000 steps/0.5 s
])
def test_feetech_speed_acceleration_and_goal_time(items: dict[str, int], v: float,
                                                  a: float) -> None:
    check_move(torque_on("STS3215", **items), 1000, v, a)


def test_feetech_status_register_and_unloading_condition() -> None:
    servo = torque_on("STS3215")
    servo.raise_hardware_error("voltage")  # bit 0 is not in Unloading Condition 44
    assert (servo.read_item("Status"), servo.read_item("Torque_Enable")) == (0x01, 1)
    servo.raise_hardware_error("overload")
    assert (servo.read_item("Status"), servo.read_item("Torque_Enable")) == (0x21, 0)


def test_unknown_hardware_error_kind_names_the_known_ones() -> None:
    with pytest.raises(ValueError, match="overload"):
        SimServo("AX-12A").raise_hardware_error("encoder")


def test_model_lookup_and_baud_errors_name_the_alternatives() -> None:
    with pytest.raises(ValueError, match="XM430-W350"):
        model_by_name("XM999")
    with pytest.raises(ValueError, match="57600"):
        SimServo("XM430-W350", 1, 12345)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_factory_defaults(name: str) -> None:
    servo = SimServo(name)
    spec = MODELS[name]
    assert servo.servo_id == 1
    assert servo.read_item("Model_Number") == spec.model_number
    assert servo.return_delay_s == pytest.approx(500e-6)
    factory_baud = {"dynamixel2": 57_600, "dynamixel1": 1_000_000}.get(spec.protocol, 1_000_000)
    assert servo.baudrate == factory_baud


def test_reboot_keeps_eeprom_and_resets_ram() -> None:
    servo = SimServo("XL430-W250", 4, 1_000_000)
    servo.poke_item("LED", 1)
    servo.poke_item("Return_Delay_Time", 0)
    servo.reboot()
    assert (servo.servo_id, servo.baudrate, servo.return_delay_s) == (4, 1_000_000, 0.0)
    assert servo.read_item("LED") == 0


def test_state_is_json_and_round_trips_mid_move() -> None:
    servo = torque_on(Profile_Velocity=80, Profile_Acceleration=20)
    servo.poke_item("Goal_Position", 3500)
    servo.advance(0.3)
    copy = SimServo.from_state(json.loads(json.dumps(servo.to_state())))
    servo.advance(0.4)
    copy.advance(0.4)
    assert copy.to_state() == servo.to_state()
    assert copy.read_item("Present_Position") == servo.read_item("Present_Position")


def test_an_hour_of_steady_spinning_integrates_exactly() -> None:
    servo = torque_on(Operating_Mode=1)
    servo.poke_item("Goal_Velocity", 50)
    servo.advance(1.0)  # up to speed
    start = servo.read_item("Present_Position")
    servo.advance(3600.0)
    assert servo.read_item("Present_Position") - start == round(50 * X_VELOCITY_UNIT * 3600)
    assert servo.read_item("Present_Temperature") == 25  # no load at constant speed


def test_unsimulated_mode_holds_still_with_torque_on() -> None:
    servo = torque_on(Operating_Mode=16)  # PWM mode: no position or velocity control
    servo.poke_item("Goal_Position", 3000)
    servo.advance(3600.0)
    assert (servo.read_item("Present_Position"), servo.read_item("Moving")) == (2048, 0)


def test_overload_outside_the_shutdown_mask_keeps_torque_while_back_driven() -> None:
    servo = torque_on(Shutdown=0)
    servo.external_torque = 2 * 4.1  # twice the stall torque
    servo.advance(30.0)  # long enough to latch the overload, too short to overheat
    assert (servo.read_item("Hardware_Error_Status"), servo.read_item("Torque_Enable")) == (
        0x20, 1)
    expected_speed = (2.0 - 1.0) * 46.0 / 0.229  # along the speed line, in velocity units
    assert servo.read_item("Present_Velocity") == round(expected_speed)


def test_state_of_a_larger_table_is_refused() -> None:
    state = SimServo("XL330-M288").to_state()
    state["memory"] = str(state["memory"]) + "00"
    with pytest.raises(ValueError, match="control table"):
        SimServo.from_state(state)


def test_state_saved_before_the_table_grew_loads_with_defaults_for_the_new_items() -> None:
    servo = SimServo("STS3215", 7)
    state = servo.to_state()
    state["memory"] = str(state["memory"])[: 2 * 71]  # the table as it ended at 70
    loaded = SimServo.from_state(state)
    assert loaded.servo_id == 7
    assert loaded.read_item("Maximum_Acceleration") == 254  # default of a new item


def test_moving_status_and_trajectory_registers_follow_the_profile() -> None:
    servo = torque_on(Profile_Velocity=60, Profile_Acceleration=20)
    assert servo.read_item("Moving_Status") == 0x01  # holding its goal: in position
    servo.poke_item("Goal_Position", 2600)
    servo.advance(0.3)
    assert servo.read_item("Moving_Status") == 0x02  # profile ongoing
    assert servo.read_item("Position_Trajectory") == servo.read_item("Present_Position")
    assert servo.read_item("Velocity_Trajectory") == servo.read_item("Present_Velocity") > 0
    servo.advance(2.0)
    assert servo.read_item("Moving_Status") == 0x01


def test_indirect_data_reads_and_writes_the_addresses_it_names() -> None:
    servo = SimServo("XM430-W350")
    present, torque = 132, 64  # e-Manual X series addresses
    for n, address in enumerate([present, present + 1, present + 2, present + 3, torque]):
        assert servo.write(168 + 2 * n, address.to_bytes(2, "little")) is Fault.OK
    servo.poke_item("Present_Position", 3000)
    assert servo.read(224, 5) == (Fault.OK, (3000).to_bytes(4, "little") + b"\x00")
    assert servo.write(228, b"\x01") is Fault.OK  # Indirect Data 5: Torque Enable
    assert servo.read_item("Torque_Enable") == 1
    assert servo.write(224, bytes(4)) is Fault.ACCESS  # Present Position is read-only
    assert servo.write(224, bytes(1)) is Fault.DATA_LENGTH  # a part of an item
    bank_2 = servo.model.item("Indirect_Address_29")
    assert (bank_2.address, bank_2.default) == (578, 634)  # its own data byte by default


@pytest.mark.parametrize("name", sorted(MODELS))
def test_a_new_servo_rests_at_the_middle_of_its_position_range(name: str) -> None:
    """As from the factory: 2048 of 0-4095, 512 of an AX-12A's or SCS's 0-1023."""
    servo = SimServo(name)
    limits = [i for i in servo.model.items.values()
              if i.name in ("CW_Angle_Limit", "CCW_Angle_Limit", "Min_Position_Limit",
                            "Max_Position_Limit")]
    low, high = sorted(i.default for i in limits)
    assert servo.read_item("Present_Position") == (low + high + 1) // 2
    assert servo.read_item("Present_Position") in (512, 2048)
