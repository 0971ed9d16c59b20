"""The pty and TCP transports: baud detection, raw bytes, reconnects, one host at a time."""

from __future__ import annotations

import socket
from collections.abc import Iterator

import dynamixel_sdk as dxl
import pytest
import scservo_sdk as scs
import serial

from firmware_sim import rig
from firmware_sim.bus import SimBus
from firmware_sim.clock import WallClock
from firmware_sim.link import Link
from firmware_sim.pty import PtyServer, pty_baudrate
from firmware_sim.tcp import TcpServer
from tests.firmware_sim.sdk_ports import DxlPort, DxlUrlPort, ScsPort, opened

XM430_W350, STS3215 = 1020, 777
GOAL_POSITION, HOMING_OFFSET = 116, 20


@pytest.fixture
def pty_server(request: pytest.FixtureRequest) -> Iterator[PtyServer]:
    spec = getattr(request, "param", rig.DEFAULT_SERVOS)
    server = PtyServer(Link(SimBus(rig.parse_servos(spec)), WallClock()))
    server.start()
    yield server
    server.stop()


@pytest.mark.parametrize("pty_server", ["1:XM430-W350@57600,2:XM430-W350"], indirect=True)
def test_the_host_baud_selects_the_servos(pty_server: PtyServer) -> None:
    packets = dxl.PacketHandler(2.0)
    with opened(DxlPort, pty_server.path, 57600) as port:
        port.timeout_ms = 30.0
        assert packets.ping(port, 1)[:2] == (XM430_W350, dxl.COMM_SUCCESS)
        assert packets.ping(port, 2)[1] == dxl.COMM_RX_TIMEOUT
        assert pty_server.link.bus.baudrate == 57600


@pytest.mark.parametrize("pty_server", ["1:STS3215@128000"], indirect=True)
def test_a_baud_without_a_termios_constant(pty_server: PtyServer) -> None:
    packets = scs.PacketHandler(0)
    with opened(ScsPort, pty_server.path, 128000) as port:
        assert packets.ping(port, 1)[:2] == (STS3215, scs.COMM_SUCCESS)
    assert pty_server.link.bus.baudrate == 128000


def test_pty_baudrate_reads_the_termios() -> None:
    server = PtyServer(Link(SimBus(), WallClock()))
    try:
        with serial.Serial(server.path, baudrate=230400) as host:
            assert pty_baudrate(host.fileno()) == 230400
            host.baudrate = 250000  # no B250000: pyserial sets it through termios2
            assert pty_baudrate(host.fileno()) == 250000
    finally:
        server.stop()


def test_raw_bytes_and_reconnects(pty_server: PtyServer) -> None:
    packets = dxl.PacketHandler(2.0)
    value = 0x0D1113  # CR, DC1 (XON), DC3 (XOFF): mangled unless the line is raw
    for _ in range(2):  # the slave end stays open: a second host session works the same
        with opened(DxlPort, pty_server.path) as port:
            assert packets.write4ByteTxRx(port, 1, HOMING_OFFSET, value) == (0, 0)
            assert packets.read4ByteTxRx(port, 1, HOMING_OFFSET) == (value, 0, 0)


def test_tcp_serves_one_host_at_a_time() -> None:
    server = TcpServer(Link(SimBus(rig.default_rig()), WallClock()))
    assert server.url.startswith("socket://127.0.0.1:")
    server.start()
    packets = dxl.PacketHandler(2.0)
    try:
        with opened(DxlUrlPort, server.url) as port:
            assert packets.ping(port, 3)[:2] == (XM430_W350, dxl.COMM_SUCCESS)
            reader = dxl.GroupSyncRead(port, packets, GOAL_POSITION, 4)
            for i in (1, 2, 3):
                reader.addParam(i)
            assert reader.txRxPacket() == dxl.COMM_SUCCESS
            with socket.create_connection((server.host, server.port), timeout=5) as second:
                assert second.recv(16) == b""  # closed at once: the line is taken
        with opened(DxlUrlPort, server.url) as port:
            assert packets.ping(port, 1)[:2] == (XM430_W350, dxl.COMM_SUCCESS)
    finally:
        server.stop()
