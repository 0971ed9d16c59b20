"""The unmodified dynamixel_sdk against the simulator, over a pty and over ``sim://``.

Addresses and golden values are the e-Manual's (XM430-W350 control table, Protocol 2.0
error numbers; AX-12A and Protocol 1.0 for the last tests).
"""

from __future__ import annotations

from collections.abc import Iterator

import dynamixel_sdk as dxl
import pytest

from firmware_sim import rig, state
from firmware_sim.bus import SimBus
from firmware_sim.clock import WallClock
from firmware_sim.link import Link
from firmware_sim.pty import PtyServer
from tests.firmware_sim.sdk_ports import DxlPort, DxlUrlPort, opened

XM430_W350 = 1020
AX_12A = 12
MODEL_NUMBER, FIRMWARE, ID, RETURN_DELAY, OPERATING_MODE = 0, 6, 7, 9, 11
MAX_POSITION_LIMIT, TORQUE_ENABLE, LED, HARDWARE_ERROR = 48, 64, 65, 70
GOAL_POSITION, PRESENT_POSITION = 116, 132
ERR_RESULT_FAIL, ERR_INSTRUCTION, ERR_CRC, ERR_DATA_LIMIT, ERR_ACCESS = 1, 2, 3, 6, 7
ALERT = 0x80
IDS = (1, 2, 3)

Rig = tuple[dxl.PortHandler, SimBus]


@pytest.fixture(params=["pty", "sim"])
def bus_port(request: pytest.FixtureRequest) -> Iterator[Rig]:
    """The default rig (three XM430-W350, 1 Mbps) and an open SDK port onto it."""
    if request.param == "pty":
        server = PtyServer(Link(SimBus(rig.default_rig()), WallClock()))
        server.start()
        port = DxlPort(server.path)
        assert port.openPort()
        yield port, server.link.bus
        port.closePort()
        server.stop()
    else:
        port = DxlUrlPort("sim://dxl?state=none")
        assert port.openPort()
        yield port, state.open_link("dxl").bus
        port.closePort()


@pytest.fixture
def packets() -> dxl.Protocol2PacketHandler:
    return dxl.PacketHandler(2.0)


def ok(result: tuple[object, ...]) -> object:
    """The value of an SDK ``(value, comm, error)`` or ``(comm, error)`` result, checked."""
    *value, comm, error = result
    assert (comm, error) == (dxl.COMM_SUCCESS, 0)
    return value[0] if value else None


def test_ping_and_read_identity(bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, _ = bus_port
    for i in IDS:
        assert ok(packets.ping(port, i)) == XM430_W350
        assert ok(packets.read2ByteTxRx(port, i, MODEL_NUMBER)) == XM430_W350
        assert ok(packets.read1ByteTxRx(port, i, ID)) == i
    port.timeout_ms = 30.0
    _, comm, _ = packets.ping(port, 4)
    assert comm == dxl.COMM_RX_TIMEOUT


def test_write_read_back(bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, bus = bus_port
    ok(packets.write1ByteTxRx(port, 2, LED, 1))
    ok(packets.write4ByteTxRx(port, 2, GOAL_POSITION, 1234))
    assert ok(packets.read1ByteTxRx(port, 2, LED)) == 1
    assert ok(packets.read4ByteTxRx(port, 2, GOAL_POSITION)) == 1234
    servo = bus.servo(2)
    assert servo is not None and servo.read_item("Goal_Position") == 1234
    assert ok(packets.read4ByteTxRx(port, 1, GOAL_POSITION)) != 1234


def test_eeprom_write_with_torque_on_is_refused(
        bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, _ = bus_port
    ok(packets.write1ByteTxRx(port, 1, OPERATING_MODE, 4))
    ok(packets.write1ByteTxRx(port, 1, TORQUE_ENABLE, 1))
    comm, error = packets.write1ByteTxRx(port, 1, OPERATING_MODE, 3)
    assert (comm, error) == (dxl.COMM_SUCCESS, ERR_ACCESS)
    assert ok(packets.read1ByteTxRx(port, 1, OPERATING_MODE)) == 4


def test_read_past_the_table(bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, _ = bus_port
    _, comm, error = packets.readTxRx(port, 1, 4000, 4)
    assert (comm, error) == (dxl.COMM_SUCCESS, ERR_ACCESS)


def test_goal_outside_the_position_limits(
        bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, _ = bus_port
    ok(packets.write4ByteTxRx(port, 3, MAX_POSITION_LIMIT, 3000))
    ok(packets.write1ByteTxRx(port, 3, TORQUE_ENABLE, 1))
    ok(packets.write4ByteTxRx(port, 3, GOAL_POSITION, 2999))
    comm, error = packets.write4ByteTxRx(port, 3, GOAL_POSITION, 3001)
    assert (comm, error) == (dxl.COMM_SUCCESS, ERR_DATA_LIMIT)
    assert ok(packets.read4ByteTxRx(port, 3, GOAL_POSITION)) == 2999


def test_crc_error_and_unknown_instruction(
        bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, _ = bus_port
    port.clearPort()
    port.writePort(bytes.fromhex("ff ff fd 00 01 03 00 01 19 4f"))  # e-Manual ping, CRC off by 1
    port.setPacketTimeout(0)
    status, comm = packets.rxPacket(port, False)
    assert comm == dxl.COMM_SUCCESS and status[dxl.protocol2_packet_handler.PKT_ERROR] == ERR_CRC
    _, comm, error = packets.txRxPacket(port, [0xFF, 0xFF, 0xFD, 0x00, 1, 3, 0, 0x7A, 0, 0])
    assert (comm, error) == (dxl.COMM_SUCCESS, ERR_INSTRUCTION)


def test_sync_write_then_sync_and_fast_sync_read(
        bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, _ = bus_port
    writer = dxl.GroupSyncWrite(port, packets, GOAL_POSITION, 4)
    goals = {1: 1000, 2: 2000, 3: 3000}
    for i, goal in goals.items():
        assert writer.addParam(i, list(goal.to_bytes(4, "little")))
    assert writer.txPacket() == dxl.COMM_SUCCESS
    reader = dxl.GroupSyncRead(port, packets, GOAL_POSITION, 4)
    for i in IDS:
        reader.addParam(i)
    for read in (reader.txRxPacket, reader.fastSyncRead):
        assert read() == dxl.COMM_SUCCESS
        assert {i: reader.getData(i, GOAL_POSITION, 4) for i in IDS} == goals


def test_sync_read_with_a_missing_id_fails(
        bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, _ = bus_port
    reader = dxl.GroupSyncRead(port, packets, PRESENT_POSITION, 4)
    for i in (1, 9, 3):
        reader.addParam(i)
    port.timeout_ms = 50.0
    assert reader.txRxPacket() != dxl.COMM_SUCCESS
    assert not reader.isAvailable(3, PRESENT_POSITION, 4)


def test_bulk_write_then_bulk_and_fast_bulk_read(
        bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, _ = bus_port
    writer = dxl.GroupBulkWrite(port, packets)
    assert writer.addParam(1, GOAL_POSITION, 4, list((1500).to_bytes(4, "little")))
    assert writer.addParam(2, LED, 1, [1])
    assert writer.txPacket() == dxl.COMM_SUCCESS
    reader = dxl.GroupBulkRead(port, packets)
    assert reader.addParam(1, GOAL_POSITION, 4)
    assert reader.addParam(2, LED, 1)
    assert reader.addParam(3, MODEL_NUMBER, 2)
    for read in (reader.txRxPacket, reader.fastBulkRead):
        assert read() == dxl.COMM_SUCCESS
        assert reader.getData(1, GOAL_POSITION, 4) == 1500
        assert reader.getData(2, LED, 1) == 1
        assert reader.getData(3, MODEL_NUMBER, 2) == XM430_W350


def test_reg_write_waits_for_action(bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, _ = bus_port
    before = ok(packets.read4ByteTxRx(port, 1, GOAL_POSITION))
    for i in (1, 2):
        ok(packets.regWriteTxRx(port, i, GOAL_POSITION, 4, list((2500).to_bytes(4, "little"))))
    assert ok(packets.read4ByteTxRx(port, 1, GOAL_POSITION)) == before
    # Broadcast: a unicast Action is answered, and the SDK leaves that status unread.
    assert packets.action(port, dxl.BROADCAST_ID) == dxl.COMM_SUCCESS
    assert ok(packets.read4ByteTxRx(port, 1, GOAL_POSITION)) == 2500
    assert ok(packets.read4ByteTxRx(port, 2, GOAL_POSITION)) == 2500
    assert ok(packets.read4ByteTxRx(port, 3, GOAL_POSITION)) == before


def test_hardware_error_alert_and_reboot(
        bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, bus = bus_port
    ok(packets.write1ByteTxRx(port, 2, TORQUE_ENABLE, 1))
    servo = bus.servo(2)
    assert servo is not None
    servo.raise_hardware_error("overheating")
    value, comm, error = packets.read1ByteTxRx(port, 2, HARDWARE_ERROR)
    assert (value, comm, error) == (0x04, dxl.COMM_SUCCESS, ALERT)
    assert packets.read1ByteTxRx(port, 2, TORQUE_ENABLE)[0] == 0  # in the Shutdown mask
    assert packets.reboot(port, 2) == (dxl.COMM_SUCCESS, ALERT)  # answered before it reboots
    assert ok(packets.read1ByteTxRx(port, 2, HARDWARE_ERROR)) == 0


def test_factory_reset_keeps_id_and_baud(
        bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, _ = bus_port
    assert ok(packets.read1ByteTxRx(port, 3, RETURN_DELAY)) == 0  # the rig's setting
    ok(packets.factoryReset(port, 3, 0x02))
    assert ok(packets.read1ByteTxRx(port, 3, RETURN_DELAY)) == 250  # factory: 500 µs
    assert ok(packets.ping(port, 3)) == XM430_W350


def test_clear_multi_turn_refused_while_moving(
        bus_port: Rig, packets: dxl.Protocol2PacketHandler) -> None:
    port, _ = bus_port
    ok(packets.clearMultiTurn(port, 1))
    ok(packets.write1ByteTxRx(port, 1, OPERATING_MODE, 4))
    ok(packets.write1ByteTxRx(port, 1, TORQUE_ENABLE, 1))
    ok(packets.write4ByteTxRx(port, 1, GOAL_POSITION, 40_000))
    assert packets.clearMultiTurn(port, 1) == (dxl.COMM_SUCCESS, ERR_RESULT_FAIL)


def test_broadcast_ping_finds_every_servo() -> None:
    packets = dxl.PacketHandler(2.0)
    with opened(DxlUrlPort, "sim://broadcast?state=none&timing=none") as port:
        found, comm = packets.broadcastPing(port)
        firmware = ok(packets.read1ByteTxRx(port, 1, FIRMWARE))
    assert comm == dxl.COMM_SUCCESS
    assert found == {i: [XM430_W350, firmware] for i in IDS}


def test_baud_change_reaches_only_servos_at_that_baud() -> None:
    packets = dxl.PacketHandler(2.0)
    url = "sim://bauds?state=none&servos=1:XM430-W350@57600,2:XM430-W350"
    with opened(DxlUrlPort, url) as port:
        port.timeout_ms = 30.0
        assert packets.ping(port, 1)[1] == dxl.COMM_RX_TIMEOUT
        assert ok(packets.ping(port, 2)) == XM430_W350
        assert port.setBaudRate(57600)
        assert state.open_link("bauds").bus.baudrate == 57600
        assert ok(packets.ping(port, 1)) == XM430_W350
        assert packets.ping(port, 2)[1] == dxl.COMM_RX_TIMEOUT


def test_protocol_1_on_ax12a() -> None:
    packets = dxl.PacketHandler(1.0)
    goal_position, torque_enable = 30, 24  # AX-12A control table
    with opened(DxlUrlPort, "sim://p1?state=none&servos=1:AX-12A,2:AX-12A") as port:
        assert ok(packets.ping(port, 2)) == AX_12A
        writer = dxl.GroupSyncWrite(port, packets, goal_position, 2)
        for i, goal in ((1, 100), (2, 900)):
            writer.addParam(i, list(goal.to_bytes(2, "little")))
        assert writer.txPacket() == dxl.COMM_SUCCESS
        assert ok(packets.read2ByteTxRx(port, 1, goal_position)) == 100
        assert ok(packets.read2ByteTxRx(port, 2, goal_position)) == 900
        ok(packets.write1ByteTxRx(port, 1, torque_enable, 1))
        comm, error = packets.write2ByteTxRx(port, 1, goal_position, 2000)  # past 1023
        assert comm == dxl.COMM_SUCCESS and error & dxl.ERRBIT_RANGE
        comm, error = packets.txRxPacket(port, [0xFF, 0xFF, 1, 2, 0x7A, 0])[1:]
        assert comm == dxl.COMM_SUCCESS and error & dxl.ERRBIT_INSTRUCTION
