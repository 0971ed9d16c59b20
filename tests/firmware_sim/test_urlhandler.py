"""``sim://`` through pyserial: options, port behaviour, the default rig, faults, the log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import serial

from firmware_sim import state, urlhandler
from firmware_sim.clock import ManualClock
from firmware_sim.protocols import dynamixel2
from firmware_sim.urlhandler.protocol_sim import Serial, parse_url

PING_1 = bytes.fromhex("ff ff fd 00 01 03 00 01 19 4e")  # e-Manual
PING_STATUS_LEN = 14


@pytest.fixture(autouse=True)
def registered() -> None:
    urlhandler.register()


def open_url(url: str, timeout: float | None = 0) -> Serial:
    port = serial.serial_for_url(url, baudrate=1_000_000, timeout=timeout)
    assert isinstance(port, Serial)
    return port


@pytest.mark.parametrize(("query", "named"), [
    ("colour=red", "colour"), ("timing=fast", "timing"), ("state=disk", "state"),
    ("clock=slow", "clock"), ("drop=2", "drop"), ("servos=1:XM999", "XM999"),
    ("servos=1:XM430-W350,1:XM430-W350", "duplicate"), ("servos=x:XM430-W350", "servos"),
    ("fault=4:overload@1", "no servo 4"), ("drop", "key=value"),
    ("delay_ms=inf", "delay_ms=inf: not a finite number"),
    ("delay_ms=nan", "delay_ms=nan: not a finite number"), ("vanish=1@0-inf", "finite"),
])
def test_bad_options_are_named(query: str, named: str) -> None:
    with pytest.raises(serial.SerialException, match=named) as caught:
        open_url(f"sim://bad?state=none&{query}")
    assert isinstance(caught.value, ValueError)
    assert state.open_names() == []


def test_bad_names() -> None:
    for url in ("sim://", "sim://../etc", "sim://a b"):
        with pytest.raises(ValueError, match="name"):
            parse_url(url)


def test_default_rig() -> None:
    port = open_url("sim://rig?state=none")
    try:
        bus = state.open_link("rig").bus
        assert bus.baudrate == 1_000_000
        assert [(s.servo_id, s.model.name, s.baudrate, s.return_delay_s) for s in bus.servos] \
            == [(i, "XM430-W350", 1_000_000, 0.0) for i in (1, 2, 3)]
    finally:
        port.close()
    with pytest.raises(KeyError, match="rig"):
        state.open_link("rig")


def test_port_behaviour() -> None:
    port = open_url("sim://io?state=none&timing=none", timeout=0)
    try:
        assert port.read(100) == b"" and port.in_waiting == 0
        assert port.write(PING_1) == len(PING_1)
        port.flush()
        assert port.in_waiting == PING_STATUS_LEN
        assert port.read(4) == dynamixel2.HEADER + b"\x00"
        port.reset_input_buffer()
        assert port.in_waiting == 0
        port.baudrate = 57600
        assert state.open_link("io").bus.baudrate == 57600
        port.write(PING_1)
        assert port.read(100) == b""  # the servos are at 1 Mbps
    finally:
        port.close()
    with pytest.raises(serial.PortNotOpenError):
        port.read(1)


def test_a_read_with_a_timeout_waits_for_the_wire() -> None:
    port = open_url("sim://wait?state=none", timeout=1.0)
    try:
        port.write(PING_1)
        assert len(port.read(PING_STATUS_LEN)) == PING_STATUS_LEN
    finally:
        port.close()


def replies(url: str, n: int) -> list[bool]:
    """Which of n pings are answered intact on ``url``."""
    port = open_url(url, timeout=0)
    try:
        out = []
        for _ in range(n):
            port.reset_input_buffer()
            port.write(PING_1)
            status = port.read(100)
            assert len(status) in (0, PING_STATUS_LEN)
            out.append(status[:-2] != b"" and dynamixel2.crc16(status[:-2]).to_bytes(2, "little")
                       == status[-2:])
        return out
    finally:
        port.close()


def test_seeded_faults_repeat() -> None:
    url = "sim://lossy?state=none&timing=none&drop=0.3&corrupt=0.2&seed=11"
    first = replies(url, 60)
    assert first == replies(url, 60)
    assert first != replies(url.replace("seed=11", "seed=12"), 60)
    assert 0 < first.count(False) < 60


def test_bus_log_option(tmp_path: Path) -> None:
    log = tmp_path / "bus.jsonl"
    for _ in range(2):  # appends across opens
        port = open_url(f"sim://logged?state=none&timing=none&log={log}")
        port.write(PING_1)
        port.read(100)
        port.close()
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    assert [line["dir"] for line in lines] == ["tx", "rx", "tx", "rx"]
    assert lines[0]["hex"] == PING_1.hex(" ")


def test_the_log_stamps_when_frames_are_on_the_wire(tmp_path: Path) -> None:
    """tx when the host's bytes came in, rx when the reply starts: after long motion too,
    the gap is the instruction's wire time (10 bits a byte), not the simulator's work."""
    log = tmp_path / "bus.jsonl"
    port = open_url(f"sim://stamped?state=none&clock=manual&log={log}")
    try:
        link = state.open_link("stamped")
        for servo in link.bus.servos:  # turning for the 100 s before the ping
            servo.poke_item("Operating_Mode", 1)
            servo.poke_item("Torque_Enable", 1)
            servo.poke_item("Goal_Velocity", 100)
        assert isinstance(link.clock, ManualClock)
        link.clock.advance(100.0)
        port.write(PING_1)
        assert len(port.read(14)) == 14
    finally:
        port.close()
    tx, rx = (json.loads(line) for line in log.read_text().splitlines())
    assert rx["t"] - tx["t"] == pytest.approx(len(PING_1) * 10 / 1_000_000, abs=1e-6)


def test_manual_clock_moves_the_servos() -> None:
    port = open_url("sim://steps?state=none&clock=manual&timing=none")
    try:
        link = state.open_link("steps")
        assert isinstance(link.clock, ManualClock)
        servo = link.bus.servos[0]
        # Torque Enable
        port.write(dynamixel2.instruction_packet(1, dynamixel2.WRITE, bytes([64, 0, 1])))
        port.write(dynamixel2.instruction_packet(1, dynamixel2.WRITE,
                                                 bytes([116, 0]) + (3000).to_bytes(4, "little")))
        assert servo.read_item("Present_Position") == 2048
        link.clock.advance(2.0)
        link.settle()
        assert servo.read_item("Present_Position") == 3000
    finally:
        port.close()


def test_a_servo_vanishes_and_comes_back() -> None:
    port = open_url("sim://flaky?state=none&clock=manual&timing=none&vanish=2@1-2")
    ping_2 = dynamixel2.instruction_packet(2, dynamixel2.PING)
    try:
        clock = state.open_link("flaky").clock
        assert isinstance(clock, ManualClock)
        answered = []
        for at in (0.5, 1.5, 2.5):
            clock.advance(at - clock.now())
            port.write(ping_2)
            answered.append(len(port.read(100)) == PING_STATUS_LEN)
        assert answered == [True, False, True]
    finally:
        port.close()


def test_a_second_open_in_this_process_is_refused(tmp_path: Path) -> None:
    log = tmp_path / "bus.jsonl"
    port = open_url("sim://twice?state=none")
    try:
        with pytest.raises(serial.SerialException, match="busy"):
            open_url(f"sim://twice?state=none&log={log}")
        assert state.open_link("twice").bus is not None
    finally:
        port.close()
