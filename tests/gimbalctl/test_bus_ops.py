"""Every ServoBus and JointBus operation on all four protocols, against firmware_sim."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_sim import state
from firmware_sim.protocols import dynamixel2
from firmware_sim.servo import SimServo
from gimbalctl.bus import JointBus, backend_class, open_bus
from gimbalctl.bus.dynamixel import Protocol2Bus
from gimbalctl.config.models import WireProtocol, servo_model
from gimbalctl.errors import BusError

from .bus_rigs import PROTOCOLS, RIGS, logged_frames, rig_config, sim_url


@pytest.fixture(params=PROTOCOLS)
def joints(request: pytest.FixtureRequest) -> Iterator[JointBus]:
    protocol: WireProtocol = request.param
    with JointBus.open(rig_config(protocol, sim_url(protocol))) as bus:
        yield bus


def sim_servo(joints: JointBus, servo_id: int) -> SimServo:
    """The simulated servo behind the JointBus's port."""
    name = joints.config.bus.port.removeprefix("sim://").partition("?")[0]
    servo = state.open_link(name).bus.servo(servo_id)
    assert servo is not None
    return servo


def test_ping_scan_model_and_firmware(joints: JointBus) -> None:
    bus, models = joints.bus, RIGS[joints.config.bus.protocol]
    for servo_id, model in enumerate(models, start=1):
        assert bus.ping(servo_id) == servo_model(model).model_number
    found = bus.scan(range(0, 6))
    assert [(f.servo_id, f.model, f.baudrate) for f in found] == [
        (i, m, 1_000_000) for i, m in enumerate(models, start=1)]
    assert all(f.firmware == bus.firmware(f.servo_id) > 0 for f in found)


def test_scan_at_several_bauds_finds_each_servo_at_its_own() -> None:
    url = sim_url("dynamixel2", models=("XM430-W350", "XL430-W250@57600", "XL330-M288"))
    config = rig_config("dynamixel2", url)
    with open_bus(config.bus) as bus:
        found = bus.scan(range(1, 4), bauds=(57600, 1_000_000))
        assert [(f.baudrate, f.servo_id) for f in found] == [(57600, 2), (1_000_000, 1),
                                                           (1_000_000, 3)]
        assert bus.baudrate == 1_000_000
        assert bus.ping(1) == servo_model("XM430-W350").model_number


@pytest.mark.parametrize(("ids", "broadcast"), [([2], False), (range(1, 6), False),
                                               (range(1, 200), True)])
def test_a_few_ids_are_pinged_one_by_one_and_many_by_one_broadcast(
        ids: range | list[int], broadcast: bool, tmp_path: Path) -> None:
    """The SDK waits out a broadcast ping's whole window (every ID's slot), so a scan of a
    few IDs pings each of them instead; both find the same servos."""
    log = tmp_path / "bus.jsonl"
    config = rig_config("dynamixel2", sim_url("dynamixel2", f"log={log}"))
    with open_bus(config.bus) as bus:
        found = [f.servo_id for f in bus.scan(ids)]
    assert found == [i for i in (1, 2, 3) if i in ids]
    # Protocol 2.0: FF FF FD 00, the ID at [4], the length, the instruction at [7]
    pings = [f for f in logged_frames(log) if f[7] == 0x01]
    assert [f[4] for f in pings] == ([0xFE] if broadcast else list(ids))


def test_register_write_read_by_name(joints: JointBus) -> None:
    bus = joints.bus
    bus.write(2, "Return_Delay_Time", 7)
    assert bus.read(2, "Return_Delay_Time") == 7
    assert sim_servo(joints, 2).read_item("Return_Delay_Time") == 7
    limit = bus.model_of(2).register("Max_Position_Limit").max
    with pytest.raises(ValueError, match="Max_Position_Limit"):
        bus.write(2, "Max_Position_Limit", limit + 1)
    with pytest.raises(ValueError, match="read-only"):
        bus.write(2, "Present_Position", 0)


def test_cycle_writes_goal_ticks_and_reads_joints(joints: JointBus) -> None:
    goals = (0.3, -0.2, 0.1)
    joints.torque(True)
    assert all(sim_servo(joints, i).read_item("Torque_Enable") == 1 for i in (1, 2, 3))
    joints.cycle(goals)
    for axis, goal in zip(joints.config.axes, goals, strict=True):
        model = servo_model(axis.servo.model)
        expected = axis.zero_ticks + axis.direction * round(math.degrees(goal)
                                                            / model.deg_per_tick)
        assert sim_servo(joints, axis.servo.id).read_item("Goal_Position") == expected
    for axis in joints.config.axes:
        servo = sim_servo(joints, axis.servo.id)
        servo.poke_item("Present_Position", servo.read_item("Goal_Position"))
    tick = [math.radians(servo_model(a.servo.model).deg_per_tick) for a in joints.config.axes]
    for got, goal, step in zip(joints.read_joints(), goals, tick, strict=True):
        assert abs(got - goal) <= step / 2


def test_torque_off(joints: JointBus) -> None:
    joints.torque(True)
    joints.torque(False)
    assert [s.torque_on for s in joints.telemetry()] == [False, False, False]


def test_profile_registers(joints: JointBus) -> None:
    joints.set_profile([math.radians(90.0)] * 3, [math.radians(360.0)] * 3)
    bus, protocol = joints.bus, joints.config.bus.protocol
    speed_reg = {"dynamixel2": "Profile_Velocity", "dynamixel1": "Moving_Speed"}.get(
        protocol, "Goal_Speed")
    speed_unit = {"dynamixel2": 0.229 * 6, "dynamixel1": 0.111 * 6}.get(
        protocol, servo_model(RIGS[protocol][0]).deg_per_tick)
    assert bus.read(1, speed_reg) == round(90.0 / speed_unit)
    if protocol == "dynamixel2":
        assert bus.read(1, "Profile_Acceleration") == round(360.0 / 21.4577)
    if protocol == "feetech-sts":
        assert bus.read(1, "Acceleration") == round(360.0 / (100 * 360 / 4096))
    joints.set_profile(None, None)
    assert bus.read(1, speed_reg) == 0


def test_telemetry_in_physical_units(joints: JointBus) -> None:
    servo = sim_servo(joints, 3)
    servo.poke_item("Present_Temperature", 41)
    status = joints.telemetry()
    assert [s.axis for s in status] == ["pan", "tilt", "roll"]
    assert [s.servo_id for s in status] == [1, 2, 3]
    assert status[2].temperature_c == 41.0
    assert status[2].voltage_v == pytest.approx(servo.input_voltage, abs=0.051)
    assert status[2].hardware_errors == ()
    assert status[2].position_rad == pytest.approx(joints.read_joints()[2])


def test_telemetry_reports_hardware_faults_from_its_one_read(joints: JointBus) -> None:
    sim_servo(joints, 2).raise_hardware_error("overheating")
    before = joints.stats.total.transactions
    status = joints.telemetry()
    assert joints.stats.total.transactions == before + 3  # one read a servo, faults included
    assert [s.hardware_errors for s in status] == [(), ("overheating",), ()]
    assert joints.bus.hardware_errors(2) == ("overheating",)  # as a read of them alone says


def test_opening_a_single_turn_gimbal_reads_no_positions(tmp_path: Path) -> None:
    """Positions are read at opening only to find a multi-turn axis's whole turns."""
    log = tmp_path / "bus.jsonl"
    with JointBus.open(rig_config("dynamixel2", sim_url("dynamixel2", f"log={log}"))):
        pass
    kinds = {json.loads(line).get("inst") for line in log.read_text().splitlines()}
    assert "ping" in kinds and "read" in kinds and not kinds & {"sync_read", "fast_sync_read"}


def test_sync_read_matches_single_reads(joints: JointBus) -> None:
    bus = joints.bus
    for servo_id, ticks in ((1, 100), (2, 700), (3, 1000)):
        sim_servo(joints, servo_id).poke_item("Present_Position", ticks)
    assert bus.sync_read("Present_Position", (1, 2, 3)) == {
        i: bus.read(i, "Present_Position") for i in (1, 2, 3)} == {1: 100, 2: 700, 3: 1000}


def test_stats_count_transactions(joints: JointBus) -> None:
    before = joints.stats.total.transactions
    joints.read_joints()
    one_read = 1 if joints.config.bus.protocol != "dynamixel1" else 3
    assert joints.stats.total.transactions == before + one_read
    assert joints.stats.total.retries == 0


def test_each_read_request_goes_out_before_the_reply_ahead_of_it_is_counted() -> None:
    """Protocol 1.0 has no Sync Read: the next request leaves as soon as a reply is in."""
    with JointBus.open(rig_config("dynamixel1", sim_url("dynamixel1"))) as joints:
        port, stats = joints.bus.sdk_port, joints.stats.total
        send, sent = port.writePort, []

        def recording(packet: list[int]) -> int:
            sent.append((packet[2], stats.transactions))  # (servo id, reads begun)
            return int(send(packet))
        port.writePort = recording  # type: ignore[method-assign]
        before = stats.transactions
        joints.read_joints()
    assert sent == [(1, before + 1), (2, before + 1), (3, before + 2)]


def test_close_is_idempotent() -> None:
    bus = JointBus.open(rig_config("dynamixel2", sim_url("dynamixel2")))
    bus.close()
    bus.close()
    assert not bus.bus.is_open


@pytest.mark.parametrize("fast", [False, True])
def test_fast_and_plain_sync_read_agree(fast: bool) -> None:
    with JointBus.open(rig_config("dynamixel2", sim_url("dynamixel2"))) as joints:
        assert isinstance(joints.bus, Protocol2Bus)
        assert joints.bus.fast_sync_read  # firmware 52 on the simulator
        joints.bus.use_fast_sync_read = fast
        joints.bus.write(2, "Operating_Mode", 3)  # no-op rewrite: also proves torque is off
        assert joints.bus.sync_read("Present_Position", (1, 2, 3)) == {
            i: joints.bus.read(i, "Present_Position") for i in (1, 2, 3)}


def test_fast_sync_read_needs_firmware() -> None:
    with open_bus(rig_config("dynamixel2", sim_url("dynamixel2")).bus) as bus:
        assert isinstance(bus, Protocol2Bus)
        bus.attach(1, "XM430-W350", firmware=45)
        bus.attach(2, "XL330-M288", firmware=45)
        assert not bus.fast_sync_read
        bus.attach(2, "XL330-M288", firmware=46)
        assert bus.fast_sync_read


def test_reboot_and_factory_reset_protocol2() -> None:
    with JointBus.open(rig_config("dynamixel2", sim_url("dynamixel2"))) as joints:
        bus = joints.bus
        bus.write(1, "LED", 1)
        bus.reboot(1)
        assert bus.read(1, "LED") == 0
        bus.write(1, "Return_Delay_Time", 100)
        bus.factory_reset(1, keep_id=True, keep_baud=True)
        assert bus.read(1, "Return_Delay_Time") == 250  # the factory default
        assert bus.ping(1) == 1020  # ID and baud kept
        with pytest.raises(BusError, match="cannot keep the baud without the ID"):
            bus.factory_reset(1, keep_id=False, keep_baud=True)


@pytest.mark.parametrize("protocol", ["dynamixel1", "feetech-sts"])
def test_reboot_unavailable_says_so(protocol: WireProtocol) -> None:
    with (open_bus(rig_config(protocol, sim_url(protocol)).bus) as bus,
          pytest.raises(BusError, match="no reboot")):
        bus.reboot(1)


def test_factory_reset_protocol1() -> None:
    with open_bus(rig_config("dynamixel1", sim_url("dynamixel1")).bus) as bus:
        bus.attach(1, "AX-12A")
        bus.write(1, "Return_Delay_Time", 9)
        # ID 1 and 1 Mbps are the factory settings: still reachable
        bus.factory_reset(1, keep_id=False, keep_baud=False)
        assert bus.read(1, "Return_Delay_Time") == 250


def test_factory_reset_unavailable_on_feetech() -> None:
    with (open_bus(rig_config("feetech-sts", sim_url("feetech-sts")).bus) as bus,
          pytest.raises(BusError, match="feetech-sts servos have no factory reset")):
        bus.factory_reset(1, keep_id=True, keep_baud=True)


def test_a_short_reply_is_corrupt_not_zeros() -> None:
    """An STS3215 whose table ends at 70 (older firmware) answers a read of 80-86 short."""
    with open_bus(rig_config("feetech-sts", sim_url("feetech-sts")).bus) as bus:
        bus.attach(1, "STS3215")
        servo = state.open_link(bus.config.port.removeprefix("sim://").partition("?")[0]
                                ).bus.servo(1)
        assert servo is not None
        del servo.mem.data[71:]
        assert bus.read(1, "Present_Position") >= 0  # a full answer reads fine
        with pytest.raises(BusError, match="corrupt reply"):
            bus.read_registers(1, ("Moving_Velocity_Threshold", "Acceleration_Multiplier"))
        assert bus.stats.servo(1).corrupt == 1 + bus.config.retries


# Each family's facts from its datasheets: (factory baud, EEPROM lock register, reboot,
# factory resets as (keep ID, keep baud)).  e-Manual X series: 57600 baud as shipped, Reboot
# and three resets; AX-12A: 1 Mbps, one reset; Feetech: 1 Mbps, Lock, no reboot or reset.
FACTS = {
    "dynamixel2": (57600, None, True, {(False, False), (True, False), (True, True)}),
    "dynamixel1": (1_000_000, None, False, {(False, False)}),
    "feetech-sts": (1_000_000, "Lock", False, set()),
    "feetech-scs": (1_000_000, "Lock", False, set()),
}


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_each_backend_states_its_protocols_facts(protocol: WireProtocol) -> None:
    cls = backend_class(protocol)
    factory_baud, lock, reboot, resets = FACTS[protocol]
    assert (cls.FACTORY_BAUD, cls.LOCK_REGISTER, cls.HAS_REBOOT, set(cls.RESET_OPTIONS)) == (
        factory_baud, lock, reboot, resets)
    family = cls.family()
    assert {m.name for m in family} == set(RIGS[protocol])
    for model in family:
        assert factory_baud in model.bauds and model.ids == cls.ids()
        assert lock is None or model.register(lock).address > 0
        speed, accel = cls.PROFILE_REGISTERS
        assert model.register(speed).per("°/s") > 0
        if accel is not None and accel in model.registers:
            assert model.register(accel).per("°/s²") > 0


def test_a_prepared_sync_write_is_sent_only_by_send_and_as_built(tmp_path: Path) -> None:
    """The packet is the SDK's, built at ``goals``; ``write_joints`` only sends it."""
    log = tmp_path / "bus.jsonl"
    url = sim_url("dynamixel2", f"log={log}")
    with JointBus.open(rig_config("dynamixel2", url)) as joints:
        before = len(logged_frames(log))
        ready = joints.goals((0.0, math.radians(90 * 0.088), 0.0))
        assert len(logged_frames(log)) == before  # nothing went out yet
        joints.write_joints(ready)
        sent = logged_frames(log)[before:]
    # Sync Write (0x83) of Goal_Position (116, 4 bytes) to servos 1-3, the tilt (direction
    # -1) 90 ticks below the middle; the CRC is the simulator's own, worked out apart.
    body = bytes.fromhex("ff ff fd 00 fe 16 00 83 74 00 04 00"
                         "01 00 08 00 00  02 a6 07 00 00  03 00 08 00 00")
    assert sent == [ready.packet] == [body + dynamixel2.crc16(body).to_bytes(2, "little")]


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_the_next_goals_are_made_while_the_positions_are_on_the_wire(
        protocol: WireProtocol) -> None:
    name_url = sim_url(protocol, "timing=wire", "clock=manual")
    with JointBus.open(rig_config(protocol, name_url)) as joints:
        link = state.open_link(name_url.removeprefix("sim://").partition("?")[0])
        ready = []

        def meanwhile() -> None:
            ready.append((link.next_arrival(), link.clock.now(), joints.goals((0.1, 0, 0))))
        joints.cycle((0.3, -0.2, 0.1), meanwhile)
        [(arrival, now, goals)] = ready
        assert arrival is not None and arrival > now  # a reply still to come
        assert link.next_arrival() is None  # and read, by the time the cycle is done
        joints.write_joints(goals)
        expected = joints._conversions[0].ticks(0.1)
        assert sim_servo(joints, 1).read_item("Goal_Position") == expected
