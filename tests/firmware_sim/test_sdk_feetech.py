"""The unmodified scservo_sdk against the simulator: STS (PacketHandler(0), little-endian)
and SCS (PacketHandler(1), big-endian), over a pty and over ``sim://``.

Addresses are Feetech's SMS/STS and SCS control tables (scservo_sdk examples); model numbers
are the ones the servos report (777 for the STS3215, 1284 for the SCS0009, as LeRobot's
tables list them).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import scservo_sdk as scs

from firmware_sim import rig, state
from firmware_sim.bus import SimBus
from firmware_sim.clock import WallClock
from firmware_sim.link import Link
from firmware_sim.pty import PtyServer
from firmware_sim.servo import SimServo
from tests.firmware_sim.sdk_ports import ScsPort, ScsUrlPort, opened

STS3215, SCS0009 = 777, 1284
ID, TORQUE_ENABLE, GOAL_POSITION, PRESENT_POSITION = 5, 40, 42, 56
IDS = (1, 2, 3)
STS_SERVOS = "1:STS3215,2:STS3215,3:STS3215"

Rig = tuple[scs.PortHandler, SimBus]


@pytest.fixture(params=["pty", "sim"])
def sts_port(request: pytest.FixtureRequest) -> Iterator[Rig]:
    """Three STS3215 at 1 Mbps, and an open SDK port onto them."""
    if request.param == "pty":
        server = PtyServer(Link(SimBus(rig.parse_servos(STS_SERVOS)), WallClock()))
        server.start()
        with opened(ScsPort, server.path) as port:
            yield port, server.link.bus
        server.stop()
    else:
        with opened(ScsUrlPort, f"sim://sts?state=none&servos={STS_SERVOS}") as port:
            yield port, state.open_link("sts").bus


def ok(result: tuple[object, ...]) -> object:
    *value, comm, error = result
    assert (comm, error) == (scs.COMM_SUCCESS, 0)
    return value[0] if value else None


def test_sts_ping_read_write(sts_port: Rig) -> None:
    port, bus = sts_port
    packets = scs.PacketHandler(0)
    for i in IDS:
        assert ok(packets.ping(port, i)) == STS3215
        assert ok(packets.read1ByteTxRx(port, i, ID)) == i
    ok(packets.write2ByteTxRx(port, 2, GOAL_POSITION, 0x0123))
    assert ok(packets.read2ByteTxRx(port, 2, GOAL_POSITION)) == 0x0123
    servo = bus.servo(2)
    assert servo is not None and servo.read_item("Goal_Position") == 0x0123
    port.timeout_ms = 30.0
    assert packets.ping(port, 7)[1] == scs.COMM_RX_TIMEOUT


def test_sts_sync_write_then_sync_read(sts_port: Rig) -> None:
    port, _ = sts_port
    packets = scs.PacketHandler(0)
    goals = {1: 1000, 2: 2000, 3: 3000}
    writer = scs.GroupSyncWrite(port, packets, GOAL_POSITION, 2)
    for i, goal in goals.items():
        assert writer.addParam(i, [scs.SCS_LOBYTE(goal), scs.SCS_HIBYTE(goal)])
    assert writer.txPacket() == scs.COMM_SUCCESS
    reader = scs.GroupSyncRead(port, packets, GOAL_POSITION, 2)
    for i in IDS:
        reader.addParam(i)
    assert reader.txRxPacket() == scs.COMM_SUCCESS
    assert {i: reader.getData(i, GOAL_POSITION, 2) for i in IDS} == goals


def test_sts_reg_write_and_action(sts_port: Rig) -> None:
    port, _ = sts_port
    packets = scs.PacketHandler(0)
    before = ok(packets.read2ByteTxRx(port, 1, GOAL_POSITION))
    ok(packets.regWriteTxRx(port, 1, GOAL_POSITION, 2, [0x10, 0x02]))
    assert ok(packets.read2ByteTxRx(port, 1, GOAL_POSITION)) == before
    assert packets.action(port, scs.BROADCAST_ID) == scs.COMM_SUCCESS
    assert ok(packets.read2ByteTxRx(port, 1, GOAL_POSITION)) == 0x0210


def test_sts_hardware_error_is_reported_in_the_status(sts_port: Rig) -> None:
    port, bus = sts_port
    packets = scs.PacketHandler(0)
    ok(packets.write1ByteTxRx(port, 3, TORQUE_ENABLE, 1))
    servo = bus.servo(3)
    assert servo is not None
    servo.raise_hardware_error("overheating")
    _, comm, error = packets.read2ByteTxRx(port, 3, PRESENT_POSITION)
    assert comm == scs.COMM_SUCCESS and error & scs.ERRBIT_OVERHEAT


def test_scs_is_big_endian() -> None:
    packets = scs.PacketHandler(1)
    with opened(ScsUrlPort, "sim://scs?state=none&servos=1:SCS0009,2:SCS0009") as port:
        assert ok(packets.ping(port, 2)) == SCS0009
        ok(packets.write2ByteTxRx(port, 1, GOAL_POSITION, 0x0203))
        servo = state.open_link("scs").bus.servo(1)
        assert servo is not None and servo.read_item("Goal_Position") == 0x0203
        raw = ok(packets.readTxRx(port, 1, GOAL_POSITION, 2))
        assert raw == [0x02, 0x03]
        reader = scs.GroupSyncRead(port, packets, GOAL_POSITION, 2)
        reader.addParam(1)
        reader.addParam(2)
        assert reader.txRxPacket() == scs.COMM_SUCCESS
        assert reader.getData(1, GOAL_POSITION, 2) == 0x0203


# ---- what the vendor's examples rely on (reference/feetech-sts-memory-table.md §4, §5) ----

ACCELERATION, OFFSET, LOCK, LIMITS_END = 41, 31, 55, 87


def servo_at(bus: SimBus, servo_id: int, position: int | None = None) -> SimServo:
    """The simulated servo ``servo_id``, its horn first turned to ``position`` if given."""
    servo = bus.servo(servo_id)
    assert servo is not None
    if position is not None:
        servo.poke_item("Present_Position", position)
    return servo


def write_pos_ex(packets: scs.PacketHandler, port: scs.PortHandler, servo_id: int,
                 position: int, speed: int, acc: int) -> None:
    """FTServo's ``WritePosEx``: acc, position, time 0, speed, from address 41."""
    block = [acc, position & 0xFF, position >> 8, 0, 0, speed & 0xFF, speed >> 8]
    ok(packets.writeTxRx(port, servo_id, ACCELERATION, len(block), block))


def test_a_goal_moves_the_servo_without_torque_being_enabled(sts_port: Rig) -> None:
    port, bus = sts_port
    packets = scs.PacketHandler(0)
    assert ok(packets.read1ByteTxRx(port, 1, TORQUE_ENABLE)) == 0
    write_pos_ex(packets, port, 1, 3000, 2400, 50)
    assert ok(packets.read1ByteTxRx(port, 1, TORQUE_ENABLE)) == 1
    servo_at(bus, 1).advance(2.0)
    assert ok(packets.read2ByteTxRx(port, 1, PRESENT_POSITION)) == 3000


def test_torque_enable_128_makes_the_present_position_the_midpoint(sts_port: Rig) -> None:
    port, bus = sts_port
    packets = scs.PacketHandler(0)
    servo = servo_at(bus, 3, 628)
    ok(packets.write1ByteTxRx(port, 3, LOCK, 0))  # CalibrationOfs: unlock, 128, lock
    ok(packets.write1ByteTxRx(port, 3, TORQUE_ENABLE, 128))
    ok(packets.write1ByteTxRx(port, 3, LOCK, 1))
    assert ok(packets.read2ByteTxRx(port, 3, PRESENT_POSITION)) == 2048
    assert ok(packets.read1ByteTxRx(port, 3, TORQUE_ENABLE)) == 0  # 128 is a command
    servo.reboot()  # the offset was written unlocked: it survives a power cycle
    assert servo.read_item("Homing_Offset") == 628 - 2048
    assert ok(packets.read2ByteTxRx(port, 3, PRESENT_POSITION)) == 2048


def test_single_turn_positions_wrap_with_the_homing_offset(sts_port: Rig) -> None:
    port, bus = sts_port
    packets = scs.PacketHandler(0)
    servo = servo_at(bus, 2, 628)  # raw 628 with offset 904 reads 3820 (measured)
    ok(packets.write2ByteTxRx(port, 2, OFFSET, 904))
    assert ok(packets.read2ByteTxRx(port, 2, PRESENT_POSITION)) == 3820
    write_pos_ex(packets, port, 2, 100, 0, 0)  # across the wrap, within one turn
    servo.advance(2.0)
    assert ok(packets.read2ByteTxRx(port, 2, PRESENT_POSITION)) == 100


def test_every_documented_address_reads_at_its_size(sts_port: Rig) -> None:
    port, _ = sts_port
    packets = scs.PacketHandler(0)
    data = ok(packets.readTxRx(port, 1, 0, LIMITS_END))
    assert isinstance(data, list) and len(data) == LIMITS_END
    for address in (37, 38, 39, 71, 80, 86):
        assert len(ok(packets.readTxRx(port, 1, address, 1))) == 1  # type: ignore[arg-type]
    ok(packets.write1ByteTxRx(port, 1, 85, 254))  # LeRobot's Maximum_Acceleration
    assert ok(packets.read1ByteTxRx(port, 1, 85)) == 254
