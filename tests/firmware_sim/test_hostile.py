"""Hostile input: no frame crashes the codecs or the servers, and a host that misbehaves
(never reads, flushes right after writing, sets a baud no servo runs at) gets what a real
line gives it."""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import sys
import termios
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import serial
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_sim import rig
from firmware_sim.bus import SimBus
from firmware_sim.clock import WallClock
from firmware_sim.link import Link
from firmware_sim.protocols import dynamixel1, dynamixel2
from firmware_sim.pty import PtyServer
from firmware_sim.server import MAX_PENDING
from firmware_sim.tcp import TcpServer

MIXED = "1:XM430-W350,2:AX-12A,3:STS3215,4:SCS0009"
# The frame of the finding: a valid Fast Sync Read of 32768 bytes from IDs 1-3.
FAST_SYNC_READ_32K = bytes.fromhex("ff ff fd 00 fe 0a 00 8a 84 00 00 80 01 02 03 c6 ed")
PING_1 = dynamixel2.instruction_packet(1, dynamixel2.PING)
# A pause well past the 1.5 ms inter-byte timeout, so that even on a loaded machine the
# server reads what came before it apart from what follows.
PAUSE_S = 0.05
CONFIG = Path(__file__).resolve().parents[2] / "configs" / "sim-xm430-w350.toml"


def _dynamixel2_frame(draw: st.DrawFn) -> bytes:
    ident = draw(st.integers(0, 0xFF))
    inst = draw(st.sampled_from([1, 2, 3, 4, 5, 6, 8, 0x10, 0x82, 0x83, 0x8A, 0x92, 0x93,
                                 0x9A, draw(st.integers(0, 255))]))
    params = draw(st.binary(max_size=40))
    return dynamixel2.instruction_packet(ident, inst, params)


def _p1_frame(draw: st.DrawFn) -> bytes:
    ident = draw(st.integers(0, 0xFF))
    inst = draw(st.sampled_from([1, 2, 3, 4, 5, 6, 0x82, 0x83, 0x92, draw(st.integers(0, 255))]))
    return dynamixel1.packet(ident, inst, draw(st.binary(max_size=40)))


@st.composite
def hostile_frames(draw: st.DrawFn) -> bytes:
    """A frame of either grammar: valid, truncated, oversized (a huge length field or a
    group read asking for more than fits), with a bad CRC, or random bytes."""
    frame = _dynamixel2_frame(draw) if draw(st.booleans()) else _p1_frame(draw)
    kind = draw(st.sampled_from(["valid", "truncated", "oversized", "bad crc", "random"]))
    if kind == "truncated":
        return frame[: draw(st.integers(0, len(frame) - 1))]
    if kind == "oversized":
        length = draw(st.integers(0, 0xFFFF)).to_bytes(2, "little")
        ids = bytes(draw(st.lists(st.integers(0, 253), min_size=1, max_size=20)))
        inst = draw(st.sampled_from([dynamixel2.SYNC_READ, dynamixel2.FAST_SYNC_READ]))
        return dynamixel2.instruction_packet(0xFE, inst, b"\x00\x00" + length + ids)
    if kind == "bad crc":
        return frame[:-1] + bytes([frame[-1] ^ draw(st.integers(1, 255))])
    if kind == "random":
        return draw(st.binary(max_size=80))
    return frame


def power_cycle(bus: SimBus) -> None:
    """Fresh servos on the same line: a hostile frame may rightly have renumbered, muted or
    rebauded them; what is checked after it is that the line still works."""
    bus.servos[:] = rig.parse_servos(MIXED)
    bus.baudrate = 1_000_000


def answers_ping(bus: SimBus) -> bool:
    bus.line_idle()  # a pause on the line ends whatever was half received
    power_cycle(bus)
    return any(r.frame[4] == 1 for r in bus.feed(PING_1))


@given(frames=st.lists(hostile_frames(), max_size=6))
def test_no_frame_crashes_the_bus_and_it_keeps_answering(frames: list[bytes]) -> None:
    bus = SimBus(rig.parse_servos(MIXED))
    for frame in frames:
        for reply in bus.feed(frame):
            assert len(reply.frame) < 0x10000
    assert answers_ping(bus)


def test_the_32k_fast_sync_read_gets_errors_not_a_crash() -> None:
    bus = SimBus(rig.default_rig())
    [reply] = bus.feed(FAST_SYNC_READ_32K)
    # One combined status: each servo's part carries Access error 7 and no data.
    assert [reply.frame[i] for i in (8, 12, 16)] == [7, 7, 7]
    assert answers_ping(bus)


@pytest.fixture
def tcp_server() -> Iterator[TcpServer]:
    server = TcpServer(Link(SimBus(rig.parse_servos(MIXED)), WallClock(), timing=False))
    server.start()
    yield server
    server.stop()


@pytest.fixture
def pty_server() -> Iterator[PtyServer]:
    server = PtyServer(Link(SimBus(rig.parse_servos(MIXED)), WallClock(), timing=False))
    server.start()
    yield server
    server.stop()


def ping_reply(link: Link, send: object, receive: object) -> bytes:
    """Send a ping to servo 1 after a pause, and what comes back within 5 s."""
    time.sleep(PAUSE_S)  # past the inter-byte timeout: the servos wait for a new header
    power_cycle(link.bus)
    send(PING_1)  # type: ignore[operator]
    return receive(14)  # type: ignore[operator, no-any-return]


@pytest.fixture
def tcp_host(tcp_server: TcpServer) -> Iterator[socket.socket]:
    """One host connection for a whole test (the line takes one host at a time)."""
    with socket.create_connection((tcp_server.host, tcp_server.port), timeout=5) as host:
        yield host


@settings(max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frames=st.lists(hostile_frames(), min_size=1, max_size=4))
def test_a_running_tcp_server_keeps_answering(tcp_server: TcpServer, tcp_host: socket.socket,
                                              frames: list[bytes]) -> None:
    for frame in frames:
        tcp_host.sendall(frame)
    time.sleep(PAUSE_S)
    while select.select([tcp_host], [], [], 0.01)[0]:
        assert tcp_host.recv(1 << 16), "the server dropped the host"

    def receive(n: int) -> bytes:
        data = b""
        while len(data) < n and (chunk := tcp_host.recv(n - len(data))):
            data += chunk
        return data

    reply = ping_reply(tcp_server.link, tcp_host.sendall, receive)
    assert reply[:9] == bytes.fromhex("ff ff fd 00 01 07 00 55 00")


@settings(max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frames=st.lists(hostile_frames(), min_size=1, max_size=4))
def test_a_running_pty_server_keeps_answering(pty_server: PtyServer, frames: list[bytes]
                                              ) -> None:
    with serial.Serial(pty_server.path, 1_000_000, timeout=5) as host:
        for frame in frames:
            host.write(frame)
        time.sleep(PAUSE_S)
        host.reset_input_buffer()
        reply = ping_reply(pty_server.link, host.write, host.read)
    assert reply[:9] == bytes.fromhex("ff ff fd 00 01 07 00 55 00")


def test_a_host_that_never_reads_is_dropped_and_the_next_is_served(tcp_server: TcpServer
                                                                   ) -> None:
    stalled = socket.create_connection((tcp_server.host, tcp_server.port), timeout=5)
    stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    burst = dynamixel2.instruction_packet(0xFE, dynamixel2.SYNC_READ,
                                          b"\x00\x00\x93\x00\x01")  # 158 B
    deadline = time.monotonic() + 30
    dropped = False
    try:
        while time.monotonic() < deadline and not dropped:
            try:
                stalled.sendall(burst * 20)
            except OSError:
                dropped = True  # reset by the server
            if select.select([stalled], [], [], 0)[0]:
                dropped = dropped or stalled.recv(1, socket.MSG_PEEK) == b""
            time.sleep(0.001)
    finally:
        stalled.close()
    assert dropped, f"a host that never reads kept the line past {MAX_PENDING} unread bytes"
    with socket.create_connection((tcp_server.host, tcp_server.port), timeout=5) as host:
        host.sendall(PING_1)
        assert host.recv(14)[:5] == bytes.fromhex("ff ff fd 00 01")


def test_a_line_at_a_baud_no_servo_runs_at_is_silent(pty_server: PtyServer) -> None:
    with serial.Serial(pty_server.path, 4800, timeout=0.3) as host:
        host.write(PING_1)
        assert host.read(14) == b""  # a servo at 1 Mbps does not understand 4800 baud
        assert pty_server.link.bus.baudrate == 4800
        host.baudrate = 1_000_000
        time.sleep(PAUSE_S)
        host.write(PING_1)
        assert host.read(14)[:5] == bytes.fromhex("ff ff fd 00 01")


def test_bytes_leave_the_pty_while_the_bus_is_busy(pty_server: PtyServer) -> None:
    """A host that flushes its output after writing (tcflush(TCOFLUSH)) loses only what
    the kernel had not yet handed to the simulator's end; bytes that reached it are kept,
    even while the serving loop is stuck on the bus with the bytes before them."""
    ping_2 = dynamixel1.packet(2, dynamixel1.PING)  # servo 2 is an AX-12A: Protocol 1.0
    with serial.Serial(pty_server.path, 1_000_000, timeout=5) as host:
        with pty_server.link._lock:  # the bus is busy: the loop blocks on the first ping
            host.write(PING_1)
            time.sleep(0.05)
            host.write(ping_2)
            time.sleep(0.05)  # ample time for the reader thread to take it
            termios.tcflush(host.fileno(), termios.TCOFLUSH)
        replies = host.read(14 + 6)  # the XM430's status, then the AX-12A's
    assert replies[:5] == bytes.fromhex("ff ff fd 00 01")
    assert replies[14:] == dynamixel1.packet(2, 0)  # the ping written before the flush


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_a_server_flooded_by_a_host_that_never_reads(signum: int) -> None:
    proc = subprocess.Popen([sys.executable, "-m", "firmware_sim", "--config", str(CONFIG),
                             "--listen", "127.0.0.1:0", "--timing", "none"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        host, _, port = proc.stdout.readline().strip().removeprefix("socket://").rpartition(":")
        with socket.create_connection((host, int(port)), timeout=5) as flood:
            flood.setblocking(False)
            burst = dynamixel2.instruction_packet(0xFE, dynamixel2.SYNC_READ,
                                                  b"\x00\x00\x93\x00\x01\x02\x03")
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                try:
                    flood.send(burst * 50)
                except (BlockingIOError, OSError):
                    time.sleep(0.001)
            os.kill(proc.pid, signum)
            assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=10)
