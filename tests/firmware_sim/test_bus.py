"""SimBus through raw instruction bytes: e-Manual golden replies and the firmware's rules."""

from __future__ import annotations

import random

import dynamixel_sdk as dxl_sdk
import pytest
import scservo_sdk as scs_sdk
from hypothesis import given
from hypothesis import strategies as st

from firmware_sim.bus import Reply, SimBus
from firmware_sim.protocols import dynamixel1, dynamixel2
from firmware_sim.servo import SimServo
from tests.firmware_sim.test_codecs import sent_by

H = bytes.fromhex
MBPS = 1_000_000


def xm(servo_id: int = 1, model: str = "XM430-W350") -> SimServo:
    return SimServo(model, servo_id, MBPS)


def frames(bus: SimBus, wire: bytes) -> list[bytes]:
    return [reply.frame for reply in bus.feed(wire)]


def inst(servo_id: int, instruction: int, params: str | bytes = b"") -> bytes:
    return dynamixel2.instruction_packet(servo_id, instruction,
                                         H(params) if isinstance(params, str) else params)


def write(servo_id: int, address: int, value: int, size: int) -> bytes:
    data = value.to_bytes(size, "little", signed=value < 0)
    return inst(servo_id, dynamixel2.WRITE, address.to_bytes(2, "little") + data)


def error_of(frame: bytes) -> int:
    return frame[8]


def sdk_status(servo_id: int, error: int, params: bytes) -> bytes:
    """A Protocol 2.0 status packet whose CRC comes from the SDK (params need no stuffing)."""
    body = bytes([0xFF, 0xFF, 0xFD, 0x00, servo_id]) + (len(params) + 4).to_bytes(2, "little")
    body += bytes([0x55, error]) + params
    crc: int = dxl_sdk.Protocol2PacketHandler().updateCRC(0, list(body), len(body))
    return body + crc.to_bytes(2, "little")


# ---- golden replies (e-Manual "Protocol 2.0" examples) -------------------------------

def test_ping_status_is_model_number_and_firmware() -> None:
    bus = SimBus([xm()])
    replies = bus.feed(H("FF FF FD 00 01 03 00 01 19 4E"))
    assert replies == [Reply(1, sdk_status(1, 0, bytes([0xFC, 0x03, 52])), 500e-6)]


def test_read_status_matches_the_emanual() -> None:
    servo = xm()
    servo.poke_item("Present_Position", 166)
    assert frames(SimBus([servo]), H("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")) == [
        H("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")]


def test_write_status_matches_the_emanual_and_writes() -> None:
    servo = xm()
    assert frames(SimBus([servo]), H("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")) == [
        H("FF FF FD 00 01 04 00 55 00 A1 0C")]
    assert servo.read_item("Goal_Position") == 512


def test_sync_read_replies_per_id_in_order() -> None:
    one, two = xm(1), xm(2)
    one.poke_item("Present_Position", 166)
    two.poke_item("Present_Position", 2079)
    bus = SimBus([two, one])
    assert frames(bus, H("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA")) == [
        H("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0"),
        H("FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE")]


def test_fast_sync_read_is_one_combined_packet() -> None:
    servos = [xm(i, "XL330-M288") for i in (3, 7, 4)]
    for servo, position in zip(servos, (166, 2079, 1023), strict=True):
        servo.poke_item("Present_Position", position)
    replies = SimBus(servos).feed(H("FF FF FD 00 FE 0A 00 8A 84 00 04 00 03 07 04 20 F2"))
    assert [(r.servo_id, r.frame) for r in replies] == [(0xFE, H(
        "FF FF FD 00 FE 19 00 55 00 03 A6 00 00 00 84 08 00 07 1F 08 00 00 16 CA"
        " 00 04 FF 03 00 00 D1 9E"))]


def test_bulk_read_matches_the_emanual() -> None:
    one, two = xm(1), xm(2)
    one.input_voltage = 11.9
    two.poke_item("Present_Temperature", 36)
    assert frames(SimBus([one, two]),
                  H("FF FF FD 00 FE 0D 00 92 01 90 00 02 00 02 92 00 01 00 1A 05")) == [
        H("FF FF FD 00 01 06 00 55 00 77 00 C3 69"), H("FF FF FD 00 02 05 00 55 00 24 8B A9")]


def test_fast_bulk_read_matches_the_emanual() -> None:
    three, seven, four = (xm(i, "XL330-M288") for i in (3, 7, 4))
    three.poke_item("Present_Position", 166)
    seven.poke_item("Present_PWM", 421)
    four.poke_item("Present_Temperature", 31)
    # The e-Manual prints this instruction with the Fast Sync Read example's CRC; the
    # params are its, the CRC is computed.
    wire = inst(0xFE, dynamixel2.FAST_BULK_READ, "03 84 00 04 00 07 7C 00 02 00 04 92 00 01 00")
    assert frames(SimBus([three, seven, four]), wire) == [H(
        "FF FF FD 00 FE 14 00 55 00 03 A6 00 00 00 67 A4 00 07 A5 01 24 74 00 04 1F D9 C1")]


def test_broadcast_ping_answers_in_id_order() -> None:
    bus = SimBus([xm(3), xm(1, "XL430-W250"), xm(2, "XL330-M288")])
    replies = bus.feed(H("FF FF FD 00 FE 03 00 01 31 42"))
    assert [r.frame for r in replies] == [
        sdk_status(1, 0, (1060).to_bytes(2, "little") + b"\x34"),
        sdk_status(2, 0, (1200).to_bytes(2, "little") + b"\x34"),
        sdk_status(3, 0, (1020).to_bytes(2, "little") + b"\x34")]


def test_unstuffed_sdk_write_is_accepted() -> None:
    servo = xm()
    wire = sent_by(dxl_sdk.Protocol2PacketHandler().writeTxOnly, 1, 100, 4,
                   [0xFF, 0xFF, 0xFD, 0x00])
    assert H("FF FF FD 00") in wire[7:]  # Goal PWM -1, Goal Current 253, not stuffed
    assert frames(SimBus([servo]), wire) == [H("FF FF FD 00 01 04 00 55 00 A1 0C")]
    assert (servo.read_item("Goal_PWM"), servo.read_item("Goal_Current")) == (-1, 253)


# ---- Protocol 2.0 firmware rules -------------------------------------------------------

def test_eeprom_write_with_torque_on_is_an_access_error() -> None:
    servo = xm()
    bus = SimBus([servo])
    bus.feed(write(1, 64, 1, 1))
    [reply] = frames(bus, write(1, 11, 4, 1))
    assert error_of(reply) == 0x07
    assert servo.read_item("Operating_Mode") == 3


@pytest.mark.parametrize(("wire", "error"), [
    (inst(1, dynamixel2.READ, "94 02 04 00"), 0x07),  # 660..663 runs past the table
    (write(1, 132, 0, 4), 0x07),  # Present Position is read-only
    (write(1, 14, 0, 1), 0x07),  # no item at 14
    (write(1, 116, 100, 2), 0x05),  # half of Goal Position
    (write(1, 64, 2, 1), 0x04),  # Torque Enable is 0..1
    (write(1, 11, 2, 1), 0x04),  # Operating Mode 2 does not exist
    (inst(1, 0x7F), 0x02),  # no such instruction
    (inst(1, dynamixel2.ACTION), 0x02),  # Action with nothing registered
    (inst(1, dynamixel2.FACTORY_RESET, "05"), 0x04),  # no such reset option
    (write(1, 104, 400, 4), 0x06),  # Goal Velocity above Velocity Limit 350
    (write(1, 0xFFFE, 0, 1), 0x07),  # far past the table
])
def test_refused_instructions_report_their_error_number(wire: bytes, error: int) -> None:
    [reply] = frames(SimBus([xm()]), wire)
    assert (error_of(reply), reply[5]) == (error, 4)  # error, no params


def test_values_a_model_lacks_are_out_of_range() -> None:
    xl430 = xm(2, "XL430-W250")
    bus = SimBus([xm(1, "XL330-M288"), xl430])
    assert error_of(frames(bus, write(2, 11, 0, 1))[0]) == 0x04  # XL430: no current mode
    assert error_of(frames(bus, write(1, 11, 0, 1))[0]) == 0
    assert error_of(frames(bus, write(1, 8, 7, 1))[0]) == 0x04  # 4.5 Mbps: X430 only
    assert error_of(frames(bus, write(2, 8, 7, 1))[0]) == 0
    assert xl430.baudrate == 4_500_000


def test_goal_outside_position_limits_is_a_data_limit_error() -> None:
    servo = xm()
    bus = SimBus([servo])
    bus.feed(write(1, 48, 3000, 4))  # Max Position Limit
    [reply] = frames(bus, write(1, 116, 3500, 4))
    assert error_of(reply) == 0x06
    assert servo.read_item("Goal_Position") == 2048
    bus.feed(write(1, 38, 500, 2))  # Current Limit
    assert error_of(frames(bus, write(1, 102, 600, 2))[0]) == 0x06
    assert error_of(frames(bus, write(1, 102, -500, 2))[0]) == 0
    bus.feed(write(1, 11, 4, 1))  # extended position mode ignores the limits
    assert error_of(frames(bus, write(1, 116, 9000, 4))[0]) == 0
    assert servo.read_item("Goal_Position") == 9000


def test_crc_error_is_answered_only_to_unicast() -> None:
    servo = xm()
    bus = SimBus([servo])
    bad = bytearray(write(1, 116, 100, 4))
    bad[-2] ^= 0xFF
    assert [error_of(f) for f in frames(bus, bytes(bad))] == [0x03]
    bad_broadcast = bytearray(write(0xFE, 116, 100, 4))
    bad_broadcast[-1] ^= 0xFF
    assert frames(bus, bytes(bad_broadcast)) == []
    assert bus.servo(1) is servo and servo.read_item("Goal_Position") == 2048


def test_id_change_answers_from_the_old_id_then_only_the_new() -> None:
    bus = SimBus([xm()])
    assert frames(bus, write(1, 7, 5, 1)) == [H("FF FF FD 00 01 04 00 55 00 A1 0C")]
    assert frames(bus, inst(1, dynamixel2.PING)) == []
    assert [r.servo_id for r in bus.feed(inst(5, dynamixel2.PING))] == [5]


def test_baud_change_takes_effect_after_the_reply() -> None:
    bus = SimBus([xm()])
    assert len(frames(bus, write(1, 8, 1, 1))) == 1  # index 1 = 57600
    assert frames(bus, inst(1, dynamixel2.PING)) == []
    bus.baudrate = 57_600
    assert len(frames(bus, inst(1, dynamixel2.PING))) == 1


def test_status_return_level_gates_unicast_replies() -> None:
    bus = SimBus([xm()])
    bus.feed(write(1, 68, 1, 1))
    read = inst(1, dynamixel2.READ, "84 00 04 00")
    assert (len(frames(bus, inst(1, dynamixel2.PING))), len(frames(bus, read)),
            len(frames(bus, write(1, 116, 10, 4)))) == (1, 1, 0)
    bus.feed(write(1, 68, 0, 1))
    assert (len(frames(bus, inst(1, dynamixel2.PING))), len(frames(bus, read))) == (1, 0)


def test_broadcast_and_group_writes_are_never_answered_but_applied() -> None:
    one, two = xm(1), xm(2)
    for servo in (one, two):
        servo.poke_item("Max_Voltage_Limit", 120)
        servo.poke_item("Temperature_Limit", 70)
    bus = SimBus([one, two])
    assert frames(bus, write(0xFE, 65, 1, 1)) == []
    assert frames(bus, H("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00"
                         " 82 87")) == []
    assert frames(bus, H("FF FF FD 00 FE 10 00 93 01 20 00 02 00 A0 00 02 1F 00 01 00 50"
                         " B7 68")) == []
    assert [s.read_item("LED") for s in (one, two)] == [1, 1]
    assert [s.read_item("Goal_Position") for s in (one, two)] == [150, 170]
    assert (one.read_item("Max_Voltage_Limit"), two.read_item("Temperature_Limit")) == (160, 80)


def test_reg_write_waits_for_action() -> None:
    servo = xm()
    bus = SimBus([servo])
    assert [error_of(f) for f in frames(bus, H(
        "FF FF FD 00 01 09 00 04 68 00 C8 00 00 00 AE 8E"))] == [0]
    assert (servo.read_item("Goal_Velocity"), servo.read_item("Registered_Instruction")) == (0, 1)
    assert frames(bus, inst(0xFE, dynamixel2.ACTION)) == []
    assert (servo.read_item("Goal_Velocity"), servo.read_item("Registered_Instruction")) == (200, 0)


def _configured(servo_id: int = 7) -> tuple[SimServo, SimBus]:
    servo = xm(servo_id)  # ID 7 at 1 Mbps: both differ from the factory defaults
    servo.poke_item("Return_Delay_Time", 0)
    return servo, SimBus([servo])


@pytest.mark.parametrize(("option", "expected"), [
    (0x02, (7, MBPS, 250)), (0x01, (7, 57_600, 250)), (0xFF, (1, 57_600, 250))])
def test_factory_reset_modes(option: int, expected: tuple[int, int, int]) -> None:
    servo, bus = _configured()
    assert [r.servo_id for r in bus.feed(inst(7, dynamixel2.FACTORY_RESET, bytes([option])))] == [7]
    assert (servo.servo_id, servo.baudrate, servo.read_item("Return_Delay_Time")) == expected


def test_broadcast_factory_reset_all_is_refused() -> None:
    servo, bus = _configured()
    assert frames(bus, inst(0xFE, dynamixel2.FACTORY_RESET, "FF")) == []
    assert (servo.servo_id, servo.baudrate, servo.read_item("Return_Delay_Time")) == (7, MBPS, 0)
    bus.feed(inst(0xFE, dynamixel2.FACTORY_RESET, "02"))
    assert (servo.servo_id, servo.read_item("Return_Delay_Time")) == (7, 250)


def test_shutdown_sets_alert_drops_torque_until_reboot() -> None:
    servo = xm()
    bus = SimBus([servo])
    bus.feed(write(1, 64, 1, 1))
    servo.raise_hardware_error("overload")
    assert (servo.read_item("Torque_Enable"), servo.read_item("Hardware_Error_Status")) == (0, 0x20)
    assert error_of(frames(bus, inst(1, dynamixel2.PING))[0]) == 0x80
    assert error_of(frames(bus, write(1, 64, 1, 1))[0]) == 0x81  # Result Fail + Alert
    assert servo.read_item("Torque_Enable") == 0
    assert [error_of(f) for f in frames(bus, H("FF FF FD 00 01 03 00 08 2F 4E"))] == [0x80]
    assert error_of(frames(bus, write(1, 64, 1, 1))[0]) == 0
    assert (servo.read_item("Torque_Enable"), servo.read_item("Hardware_Error_Status")) == (1, 0)


def test_error_outside_the_shutdown_mask_keeps_torque() -> None:
    servo = xm()
    bus = SimBus([servo])
    bus.feed(write(1, 64, 1, 1))
    servo.raise_hardware_error("voltage")  # bit 0 is not in the default Shutdown 52
    assert servo.read_item("Torque_Enable") == 1
    assert error_of(frames(bus, inst(1, dynamixel2.PING))[0]) == 0x80


def test_clear_brings_multi_turn_back_within_one_turn() -> None:
    servo = xm()
    bus = SimBus([servo])
    bus.feed(write(1, 11, 4, 1) + write(1, 64, 1, 1) + write(1, 116, 5000, 4))
    bus.advance(0.1)
    assert error_of(frames(bus, inst(1, dynamixel2.CLEAR, "01 44 58 4C 22"))[0]) == 0x01  # moving
    bus.advance(3.0)
    assert servo.read_item("Present_Position") == 5000
    assert error_of(frames(bus, inst(1, dynamixel2.CLEAR, "01 44 58 4C 22"))[0]) == 0
    assert servo.read_item("Present_Position") == 5000 - 4096


@pytest.mark.parametrize("instruction", [dynamixel2.SYNC_READ, dynamixel2.FAST_SYNC_READ])
def test_missing_servo_breaks_the_read_chain(instruction: int) -> None:
    servos = [xm(1), xm(2), xm(3)]
    bus = SimBus(servos)
    full = frames(bus, inst(0xFE, instruction, "84 00 04 00 01 02 03"))
    servos[1].powered = False
    broken = frames(bus, inst(0xFE, instruction, "84 00 04 00 01 02 03"))
    if instruction == dynamixel2.SYNC_READ:
        assert broken == full[:1]
    else:  # ID 1 sent its part; the packet stops where ID 2's part should start
        assert broken == [full[0][: 8 + 8]]
    servos[1].powered = True
    servos[1].poke_item("Status_Return_Level", 0)  # a servo that does not answer reads
    assert frames(bus, inst(0xFE, instruction, "84 00 04 00 02 01")) == []


# ---- Protocol 1.0 (AX-12A, e-Manual "Protocol 1.0" examples) ----------------------------

def ax(servo_id: int = 1) -> SimServo:
    return SimServo("AX-12A", servo_id)


def test_protocol1_ping_and_read_match_the_emanual() -> None:
    servo = ax()
    servo.poke_item("Present_Temperature", 32)
    bus = SimBus([servo])
    assert frames(bus, H("FF FF 01 02 01 FB")) == [H("FF FF 01 02 00 FC")]
    assert frames(bus, H("FF FF 01 04 02 2B 01 CC")) == [H("FF FF 01 03 00 20 DB")]


def test_protocol1_reg_write_action_and_reset() -> None:
    servo = ax(0)
    bus = SimBus([servo])
    assert frames(bus, H("FF FF 00 05 04 1E F4 01 E3")) == [H("FF FF 00 02 00 FD")]
    assert servo.read_item("Goal_Position") != 500
    assert frames(bus, H("FF FF FE 02 05 FA")) == []
    assert servo.read_item("Goal_Position") == 500
    assert frames(bus, H("FF FF 00 02 06 F7")) == [H("FF FF 00 02 00 FD")]
    assert servo.servo_id == 1


def test_protocol1_sync_write_and_bulk_read() -> None:
    zero, one, two = ax(0), ax(1), ax(2)
    bus = SimBus([zero, one, two])
    assert frames(bus, H("FF FF FE 0E 83 1E 04 00 10 00 50 01 01 20 02 60 03 67")) == []
    assert [(s.read_item("Goal_Position"), s.read_item("Moving_Speed")) for s in (zero, one)] == [
        (0x010, 0x150), (0x220, 0x360)]
    two.poke_item("Present_Position", 0x123)
    assert frames(bus, H("FF FF FE 09 92 00 02 01 1E 02 02 24 1D")) == [
        dynamixel1.packet(1, 0, H("20 02")), dynamixel1.packet(2, 0, H("23 01"))]


def test_protocol1_bulk_read_chain_stops_at_a_missing_servo() -> None:
    bus = SimBus([ax(1), ax(3)])
    assert [r.servo_id for r in bus.feed(dynamixel1.packet(0xFE, dynamixel1.BULK_READ, H(
        "00 02 01 24 02 02 24 02 03 24")))] == [1]


@pytest.mark.parametrize(("wire", "error"), [
    (H("FF FF 01 02 01 FA"), 0x10),  # bad checksum
    (dynamixel1.packet(1, 0x7F), 0x40),  # undefined instruction
    # goal 1023 > CCW Angle Limit 800
    (dynamixel1.packet(1, dynamixel1.WRITE, H("1E FF 03")), 0x02),
    (dynamixel1.packet(1, dynamixel1.WRITE, H("18 05")), 0x08),  # Torque Enable 5 is out of range
])
def test_protocol1_error_bits(wire: bytes, error: int) -> None:
    servo = ax()
    servo.poke_item("CCW_Angle_Limit", 800)
    [reply] = frames(SimBus([servo]), wire)
    assert reply[4] == error


def test_protocol1_lock_protects_the_eeprom_until_power_off() -> None:
    servo = ax()
    bus = SimBus([servo])
    bus.feed(dynamixel1.packet(1, dynamixel1.WRITE, H("2F 01")))  # Lock = 1
    assert frames(bus, dynamixel1.packet(1, dynamixel1.WRITE, H("03 05")))[0][4] == 0x08
    assert frames(bus, dynamixel1.packet(1, dynamixel1.WRITE, H("2F 00")))[0][4] == 0x08
    servo.reboot()
    assert frames(bus, dynamixel1.packet(1, dynamixel1.WRITE, H("03 05")))[0][4] == 0
    assert servo.servo_id == 5


# ---- Feetech -----------------------------------------------------------------------------

def test_feetech_ping_and_model_number() -> None:
    bus = SimBus([SimServo("STS3215"), SimServo("SCS0009", 2)])
    assert frames(bus, H("FF FF 01 02 01 FB")) == [H("FF FF 01 02 00 FC")]
    assert frames(bus, dynamixel1.packet(1, dynamixel1.READ, H("03 02"))) == [
        H("FF FF 01 04 00 09 03 EE")]
    big_endian = frames(bus, dynamixel1.packet(2, dynamixel1.READ, H("03 02")))[0][5:7]
    assert big_endian == H("05 04")


def test_feetech_broadcast_ping_answers_in_id_order_and_ax_stays_silent() -> None:
    bus = SimBus([SimServo("STS3215", 9), SimServo("SCS0009", 4), ax(2)])
    assert frames(bus, dynamixel1.packet(0xFE, dynamixel1.PING)) == [dynamixel1.packet(4, 0),
                                                                     dynamixel1.packet(9, 0)]


def test_feetech_sync_read_and_write_through_sdk_packets() -> None:
    servos = [SimServo("STS3215", i) for i in (1, 2, 3)]
    bus = SimBus(servos)
    handler = scs_sdk.PacketHandler(0)
    params = [1, 0x00, 0x08, 2, 0x00, 0x04]  # ID 1 -> 2048 (00 08), ID 2 -> 1024
    assert bus.feed(sent_by(handler.syncWriteTxOnly, 42, 2, params, len(params))) == []
    assert [s.read_item("Goal_Position") for s in servos[:2]] == [2048, 1024]
    servos[1].poke_item("Present_Position", 1000)
    wire = sent_by(handler.syncReadTx, 56, 2, [2, 1, 3], 3)
    assert frames(bus, wire) == [dynamixel1.packet(2, 0, H("E8 03")),
                                 dynamixel1.packet(1, 0, H("00 08")),
                                 dynamixel1.packet(3, 0, H("00 08"))]
    servos[0].powered = False
    assert frames(bus, wire) == [dynamixel1.packet(2, 0, H("E8 03"))]


def test_feetech_write_pos_ex_spans_acceleration_goal_and_speed() -> None:
    servo = SimServo("STS3215")
    bus = SimBus([servo])
    bus.feed(dynamixel1.packet(1, dynamixel1.WRITE, H("28 01")))  # torque on
    # acc 50, 3072, 2400 step/s
    wire = dynamixel1.packet(1, dynamixel1.WRITE, H("29 32 00 0C 00 00 60 09"))
    assert frames(bus, wire) == [H("FF FF 01 02 00 FC")]
    assert (servo.read_item("Acceleration"), servo.read_item("Goal_Position"),
            servo.read_item("Goal_Speed")) == (50, 3072, 2400)


def test_feetech_negative_values_are_sign_magnitude_on_the_wire() -> None:
    servo = SimServo("STS3215")
    bus = SimBus([servo])
    # Homing Offset: 100 with bit 11 set
    bus.feed(dynamixel1.packet(1, dynamixel1.WRITE, H("1F 64 08")))
    assert servo.read_item("Homing_Offset") == -100
    assert servo.read_item("Present_Position") == 2048 + 100  # present = actual - offset


def test_feetech_response_status_level_zero_answers_only_ping_and_read() -> None:
    bus = SimBus([SimServo("STS3215")])
    bus.feed(dynamixel1.packet(1, dynamixel1.WRITE, H("08 00")))
    assert frames(bus, dynamixel1.packet(1, dynamixel1.WRITE, H("29 0A"))) == []
    assert len(frames(bus, dynamixel1.packet(1, dynamixel1.READ, H("29 01")))) == 1
    assert len(frames(bus, H("FF FF 01 02 01 FB"))) == 1


def test_feetech_eeprom_survives_power_off_only_if_written_unlocked() -> None:
    servo = SimServo("STS3215")
    bus = SimBus([servo])
    bus.feed(dynamixel1.packet(1, dynamixel1.WRITE, H("37 01"))
             + dynamixel1.packet(1, dynamixel1.WRITE, H("05 04")))
    assert servo.servo_id == 4  # takes effect at once
    servo.reboot()
    assert servo.servo_id == 1
    bus.feed(dynamixel1.packet(1, dynamixel1.WRITE, H("05 04")))  # Lock = 0 after the power cycle
    servo.reboot()
    assert servo.servo_id == 4


def sts(servo_id: int) -> SimServo:
    return SimServo("STS3215", servo_id)


def answering(bus: SimBus) -> list[int]:
    """The IDs that answer a ping, asked one by one."""
    return [r.servo_id for i in range(12) for r in bus.feed(dynamixel1.packet(i, dynamixel1.PING))]


def expected(bus: SimBus) -> list[int]:
    """The IDs that should answer: every powered servo at the line's baud."""
    return sorted(s.servo_id for s in bus.servos if s.hears(bus.baudrate))


def test_the_bus_hears_each_servo_as_it_stands_after_every_kind_of_change() -> None:
    """The bus keeps who hears which ID between instructions; every change of a servo's ID,
    baud or power, of the line's baud or of the servos on it must show at once."""
    one, two, three = sts(1), sts(2), sts(3)
    bus = SimBus([one, two, three])
    ids = dynamixel1.packet(0xFE, dynamixel1.SYNC_WRITE, H("05 01 02 07"))  # Sync Write ID: 2 -> 7
    swap = dynamixel1.packet(0xFE, dynamixel1.SYNC_WRITE, H("05 01 01 03 03 01"))  # ID 1 <-> ID 3
    steps = [
        lambda: bus.feed(ids),
        lambda: bus.feed(swap),  # addressed as they stood when the Sync Write started
        lambda: two.poke_item("ID", 9),
        # Lock: ID changes unsaved
        lambda: bus.feed(dynamixel1.packet(9, dynamixel1.WRITE, H("37 01"))),
        lambda: bus.feed(dynamixel1.packet(9, dynamixel1.WRITE, H("05 0A"))),
        two.reboot,  # back to its saved ID (poke_item saves)
        lambda: setattr(one, "powered", False),
        three.power_off,
        lambda: setattr(one, "powered", True),
        three.power_on,
        # every servo: 500 kbps
        lambda: bus.feed(dynamixel1.packet(0xFE, dynamixel1.WRITE, H("06 01"))),
        lambda: setattr(bus, "baudrate", 500_000),
        lambda: bus.servos.append(SimServo("STS3215", 5, 500_000)),
        lambda: bus.servos.__setitem__(0, SimServo("STS3215", 11, 500_000)),
    ]
    heard = [answering(bus)]
    for step in steps:
        step()
        heard.append(answering(bus))
        assert heard[-1] == expected(bus)
    assert heard == [[1, 2, 3], [1, 3, 7], [1, 3, 7], [1, 3, 9], [1, 3, 9], [1, 3, 10],
                     [1, 3, 9], [1, 9], [9], [3, 9], [1, 3, 9], [], [1, 3, 9], [1, 3, 5, 9],
                     [1, 5, 9, 11]]


# ---- mixed buses and robustness ----------------------------------------------------------

def test_mixed_bus_replies_in_wire_order() -> None:
    bus = SimBus([xm(1), SimServo("STS3215", 2), ax(3)])
    xm_ping = inst(1, dynamixel2.PING)
    sts_ping, ax_ping = dynamixel1.packet(2, 1), dynamixel1.packet(3, 1)
    assert [r.servo_id for r in bus.feed(sts_ping + xm_ping + ax_ping)] == [2, 1, 3]
    assert [r.servo_id for r in bus.feed(xm_ping + ax_ping + sts_ping)] == [1, 3, 2]


def test_replies_carry_the_return_delay() -> None:
    servo = xm()
    bus = SimBus([servo])
    bus.feed(write(1, 9, 0, 1))
    servo.poke_item("Return_Delay_Time", 0)
    assert bus.feed(inst(1, dynamixel2.PING))[0].delay_s == 0.0
    servo.poke_item("Return_Delay_Time", 100)
    assert bus.feed(inst(1, dynamixel2.PING))[0].delay_s == pytest.approx(200e-6)


def test_random_and_truncated_frames_never_raise_and_a_ping_still_works() -> None:
    rng = random.Random(20261212)
    bus = SimBus([xm(1), SimServo("STS3215", 7)])
    valid = [inst(1, dynamixel2.READ, "84 00 04 00"),
             inst(0xFE, dynamixel2.SYNC_READ, "84 00 04 00 01 07"),
             dynamixel1.packet(7, dynamixel1.READ, H("38 02")), inst(1, dynamixel2.PING),
             dynamixel1.packet(7, 1)]
    for _ in range(2000):
        kind = rng.randrange(4)
        frame = rng.choice(valid)
        if kind == 0:
            chunk = rng.randbytes(rng.randrange(1, 40))
        elif kind == 1:
            chunk = frame[: rng.randrange(len(frame))]
        elif kind == 2:
            corrupted = bytearray(frame)
            corrupted[rng.randrange(len(corrupted))] = rng.randrange(256)
            chunk = bytes(corrupted)
        else:
            chunk = bytes(rng.choice((0xFF, 0xFD, 0x00, 0xFE)) for _ in range(rng.randrange(9)))
        bus.feed(chunk)
    bus.line_idle()
    assert bus.feed(H("FF FF FD 00 01 03 00 01 19 4E")) == [
        Reply(1, sdk_status(1, 0, bytes([0xFC, 0x03, 52])), 500e-6)]
    assert frames(bus, dynamixel1.packet(7, 1)) == [dynamixel1.packet(7, 0)]


@given(st.lists(st.binary(max_size=64), max_size=8))
def test_arbitrary_bytes_never_raise(chunks: list[bytes]) -> None:
    bus = SimBus([xm(1), SimServo("STS3215", 2), ax(3)])
    for chunk in chunks:
        for reply in bus.feed(chunk):
            assert reply.frame[:2] == b"\xff\xff"


def test_bus_state_round_trips() -> None:
    servo = xm(3)
    servo.poke_item("Present_Position", 1234)
    bus = SimBus([servo, SimServo("STS3215", 5)], baudrate=MBPS)
    bus.feed(write(3, 64, 1, 1) + write(3, 116, 3000, 4))
    bus.advance(0.2)
    copy = SimBus.from_state(bus.to_state())
    bus.advance(0.5)
    copy.advance(0.5)
    assert copy.to_state() == bus.to_state()
    assert [s.servo_id for s in copy.servos] == [3, 5]


def test_a_servo_put_in_place_of_another_is_heard_at_once() -> None:
    bus = SimBus([sts(2), sts(3)])
    assert answering(bus) == [2, 3]
    bus.servos[0] = sts(4)  # a servo just like the one it replaces, but for its ID
    assert answering(bus) == [3, 4]
