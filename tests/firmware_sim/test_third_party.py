"""Third-party clients' habits against the simulator: pypot's output flush before every
packet, and the st3215 package's wait for a move.

pypot's ``DxlIO`` flushes its output (``tcflush(TCOFLUSH)``) before every packet. On a pty
that can take back a write made just before, whatever the server does (``firmware_sim.pty``),
so such hosts are served over TCP, where a flush takes nothing back; the pty server notices
the flushes and the CLI warns of them. The st3215 package's ``MoveTo(wait=True)`` sleeps
d/v + v/(2A), short of the trapezoid's d/v + v/A (Feetech's own example waits the latter):
it returns in the deceleration, with Moving (66) still 1, as a real servo's would be.

pyserial and the vendor SDK reproduce both; pypot and st3215 themselves run too where they
are installed (test-only tools, not dependencies: those tests skip without them).
"""

from __future__ import annotations

import itertools
import subprocess
import sys
import types
from collections.abc import Iterator
from pathlib import Path
from unittest import mock

import pytest
import scservo_sdk as scs
import serial

from firmware_sim import rig, state, urlhandler
from firmware_sim.__main__ import OUTPUT_FLUSH_WARNING
from firmware_sim.bus import SimBus
from firmware_sim.clock import ManualClock, WallClock
from firmware_sim.link import Link
from firmware_sim.protocols import dynamixel1
from firmware_sim.pty import PtyServer
from firmware_sim.tcp import TcpServer
from tests.firmware_sim.sdk_ports import ScsUrlPort, opened

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
AX_GOAL_POSITION = 30
PING_1 = dynamixel1.packet(1, dynamixel1.PING)
PING_1_REPLY = dynamixel1.packet(1, 0)
_names = itertools.count()

# STS3215 control table (reference/feetech-sts-memory-table.md).
MODE, ACCELERATION, GOAL_POSITION, GOAL_SPEED = 33, 41, 42, 46
PRESENT_POSITION, MOVING = 56, 66
# st3215's MoveTo defaults, and a move from 2048 (a new servo's position) long enough to
# reach that speed (speeding up and slowing down take v²/A = 1152 of its 1752 steps).
SPEED, ACC = 2400, 50  # step/s; units of 100 step/s² (8.7°/s²)
A = ACC * 100.0
START, TARGET = 2048, 3800
D = TARGET - START
LIBRARY_WAIT_S = D / SPEED + SPEED / (2 * A)  # st3215 0.4.2: 0.73 + 0.24 = 0.97 s
TRAPEZOID_S = D / SPEED + SPEED / A  # accelerate, cruise, decelerate: 0.73 + 0.48 = 1.21 s


def _sync_write_goals(first: int, second: int) -> bytes:
    """A Protocol 1.0 SYNC_WRITE of Goal Position to AX-12As 1 and 2, as pypot sends it."""
    params = bytes([AX_GOAL_POSITION, 2, 1, first & 0xFF, first >> 8, 2, second & 0xFF,
                    second >> 8])
    return dynamixel1.packet(0xFE, dynamixel1.SYNC_WRITE, params)


def _ax_link() -> Link:
    """Three AX-12As on a bus in real time."""
    return Link(SimBus(rig.parse_servos("1:AX-12A,2:AX-12A,3:AX-12A")), WallClock())


@pytest.fixture
def ax_tcp() -> Iterator[TcpServer]:
    server = TcpServer(_ax_link())
    server.start()
    yield server
    server.stop()


@pytest.fixture
def ax_pty() -> Iterator[PtyServer]:
    server = PtyServer(_ax_link())
    server.start()
    yield server
    server.stop()


def test_a_host_that_flushes_before_every_packet_loses_nothing_over_tcp(ax_tcp: TcpServer
                                                                        ) -> None:
    """pypot's habit, back to back: on socket:// the flush is a no-op, as on hardware."""
    n = 300
    bus = ax_tcp.link.bus
    with serial.serial_for_url(ax_tcp.url, 1_000_000, timeout=5) as host:
        for i in range(n):
            host.reset_input_buffer()
            host.reset_output_buffer()
            host.write(_sync_write_goals(300 + i, 700 - i))
        host.reset_input_buffer()
        host.reset_output_buffer()
        host.write(PING_1)  # answered only after every write before it
        assert host.read(len(PING_1_REPLY)) == PING_1_REPLY
    assert bus.changes == n
    assert [s.mem.get("Goal_Position") for s in bus.servos[:2]] == [300 + n - 1, 700 - n + 1]


def test_the_pty_server_counts_output_flushes_that_follow_writes(ax_pty: PtyServer) -> None:
    flushes: list[int] = []
    ax_pty._on_output_flush = lambda: flushes.append(ax_pty.output_flushes)
    with serial.Serial(ax_pty.path, 1_000_000, timeout=5) as host:
        host.reset_output_buffer()  # nothing written yet: nothing to lose, not counted
        for _ in range(3):
            host.write(PING_1)
            assert host.read(len(PING_1_REPLY)) == PING_1_REPLY
            host.reset_output_buffer()
        host.write(PING_1)  # read after the last flush's notice
        assert host.read(len(PING_1_REPLY)) == PING_1_REPLY
    assert ax_pty.output_flushes == 3
    assert flushes == [1, 2, 3]


def test_a_pty_host_that_never_flushes_its_output_is_not_counted(ax_pty: PtyServer) -> None:
    with serial.Serial(ax_pty.path, 1_000_000, timeout=5) as host:
        for _ in range(3):
            host.reset_input_buffer()  # an input flush takes nothing the host wrote
            host.write(PING_1)
            assert host.read(len(PING_1_REPLY)) == PING_1_REPLY
    assert ax_pty.output_flushes == 0


def test_the_cli_warns_once_of_output_flushes_on_a_pty() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "firmware_sim", "--config",
                             str(CONFIGS / "ax12a-protocol1.toml"), "--pty"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        with serial.Serial(proc.stdout.readline().strip(), 1_000_000, timeout=5) as host:
            for _ in range(3):
                host.reset_output_buffer()
                host.write(PING_1)
                assert host.read(len(PING_1_REPLY)) == PING_1_REPLY
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)
    assert proc.returncode == 0
    assert err.splitlines() == [OUTPUT_FLUSH_WARNING]  # the flushes after writes: one warning


def test_pypot_over_tcp_gets_every_sync_write_through(ax_tcp: TcpServer) -> None:
    """The README's recipe: pypot opens ports with ``serial.Serial``, which takes no URL."""
    pypot_dxl = pytest.importorskip("pypot.dynamixel")
    n = 200
    bus = ax_tcp.link.bus
    with mock.patch("serial.Serial", serial.serial_for_url):
        io = pypot_dxl.DxlIO(ax_tcp.url, baudrate=1_000_000, timeout=1.0)
    with io:
        assert io.scan([1, 2, 3]) == [1, 2, 3]
        before = bus.changes
        for i in range(n):
            io.set_goal_position({1: i * 0.5 - 50, 2: 50 - i * 0.5})
    assert bus.changes - before == n
    # The last goals, 49.5° and -49.5°, in AX-12A ticks of 300°/1023 from 150° at 0.
    assert [s.mem.get("Goal_Position") for s in bus.servos[:2]] == [680, 343]


def test_pypot_flushes_are_noticed_on_a_pty(ax_pty: PtyServer) -> None:
    pypot_dxl = pytest.importorskip("pypot.dynamixel")
    with pypot_dxl.DxlIO(ax_pty.path, baudrate=1_000_000, timeout=1.0) as io:
        assert io.scan([1, 2, 3]) == [1, 2, 3]  # each ping waits for its reply: none lost
    assert ax_pty.output_flushes >= 2  # before the second and third pings at least


@pytest.fixture
def sts_manual() -> Iterator[tuple[ScsUrlPort, ManualClock]]:
    """An SDK port on a STS3215 in stepped time, and its clock."""
    name = f"third-party-sts{next(_names)}"
    with opened(ScsUrlPort, f"sim://{name}?state=none&clock=manual&servos=1:STS3215") as port:
        clock = state.open_link(name).clock
        assert isinstance(clock, ManualClock)
        yield port, clock


def _sts_move(port: ScsUrlPort, clock: ManualClock) -> float:
    """MoveTo's writes through the vendor SDK; the clock time the goal was written."""
    packets = scs.PacketHandler(0)
    assert packets.write1ByteTxRx(port, 1, MODE, 0)[0] == scs.COMM_SUCCESS
    assert packets.write1ByteTxRx(port, 1, ACCELERATION, ACC)[0] == scs.COMM_SUCCESS
    assert packets.write2ByteTxRx(port, 1, GOAL_SPEED, SPEED)[0] == scs.COMM_SUCCESS
    assert packets.read2ByteTxRx(port, 1, PRESENT_POSITION)[0] == START
    written = clock.now()  # the goal acts as its bytes arrive: at once, in stepped time
    assert packets.write2ByteTxRx(port, 1, GOAL_POSITION, TARGET)[0] == scs.COMM_SUCCESS
    return written


def _sts_state(port: ScsUrlPort) -> tuple[int, int, int]:
    """Present Position, Present Speed and Moving, read at one instant."""
    data, result, _ = scs.PacketHandler(0).readTxRx(port, 1, PRESENT_POSITION, MOVING + 1
                                                    - PRESENT_POSITION)
    assert result == scs.COMM_SUCCESS
    return data[0] | data[1] << 8, data[2] | data[3] << 8, data[MOVING - PRESENT_POSITION]


def test_a_sts3215_move_takes_the_whole_trapezoid(sts_manual: tuple[ScsUrlPort, ManualClock]
                                                  ) -> None:
    """Speed in step/s (Phase bit 2 set, as in the simulator's factory Phase 12),
    acceleration in 100 step/s²:
    at st3215's wait the servo is v/(2A) = 0.24 s from the end, decelerating at 1200 step/s
    with A (v/(2A))² / 2 = 144 steps to go; Moving clears at d/v + v/A."""
    port, clock = sts_manual
    written = _sts_move(port, clock)
    clock.jump_to(written + LIBRARY_WAIT_S)
    assert _sts_state(port) == (TARGET - 144, 1200, 1)
    clock.jump_to(written + TRAPEZOID_S - 0.01)
    assert _sts_state(port) == (TARGET, 50, 1)  # a quarter step to go, at 50 step/s
    clock.jump_to(written + TRAPEZOID_S)
    assert _sts_state(port) == (TARGET, 0, 0)


def test_st3215_move_to_returns_while_the_servo_still_moves(monkeypatch: pytest.MonkeyPatch
                                                            ) -> None:
    st3215 = pytest.importorskip("st3215")
    library = sys.modules["st3215.st3215"]

    class UrlPortHandler(library.PortHandler):  # type: ignore[misc]
        """st3215's port, opening pyserial URLs (its own opens device paths only)."""

        def setupPort(self) -> bool:
            urlhandler.register()
            self.ser = serial.serial_for_url(self.port_name, baudrate=self.baudrate, timeout=0)
            self.is_open = True
            self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
            return True

    name = f"third-party-st3215-{next(_names)}"
    monkeypatch.setattr(library, "PortHandler", UrlPortHandler)
    servo = st3215.ST3215(f"sim://{name}?state=none&clock=manual&servos=1:STS3215")
    clock = state.open_link(name).clock
    waited: list[float] = []

    def sleep(dt: float) -> None:  # MoveTo's wait, in stepped time
        waited.append(dt)
        clock.sleep(dt)

    monkeypatch.setattr(library, "time", types.SimpleNamespace(sleep=sleep))
    try:
        assert servo.ReadPosition(1) == START
        assert servo.MoveTo(1, TARGET, speed=SPEED, acc=ACC, wait=True) is True
        assert waited == [pytest.approx(LIBRARY_WAIT_S)]
        assert servo.IsMoving(1) is True
        # 144 steps short at the library's wait; the replies since took about a ms.
        assert TARGET - 144 <= servo.ReadPosition(1) <= TARGET - 140
        clock.sleep(TRAPEZOID_S - LIBRARY_WAIT_S)
        assert servo.IsMoving(1) is False
        assert servo.ReadPosition(1) == TARGET
    finally:
        servo.portHandler.closePort()
