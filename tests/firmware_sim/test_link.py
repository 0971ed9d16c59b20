"""The link's wire timing, stepped-clock reads, physics catch-up and bus log."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from firmware_sim.buslog import BusLog
from firmware_sim.clock import ManualClock
from firmware_sim.faults import FaultPlan, TimedFault
from firmware_sim.link import Link


@dataclass(frozen=True)
class Reply:
    servo_id: int
    frame: bytes
    delay_s: float


@dataclass
class ServoDouble:
    servo_id: int
    events: list[tuple[float, str]] = field(default_factory=list)
    powered: bool = True
    bus: BusDouble | None = None

    def raise_hardware_error(self, kind: str) -> None:
        assert self.bus is not None
        self.events.append((self.bus.elapsed, kind))

    def reboot(self) -> None:
        assert self.bus is not None
        self.events.append((self.bus.elapsed, "reboot"))


@dataclass
class BusDouble:
    """Answers every instruction with the replies it was given; records physics steps."""

    replies: list[Reply]
    baudrate: int = 1_000_000
    elapsed: float = 0.0
    fed: list[bytes] = field(default_factory=list)
    servos: list[ServoDouble] = field(default_factory=list)

    def feed(self, data: bytes) -> list[Reply]:
        self.fed.append(data)
        return list(self.replies)

    def advance(self, dt: float) -> None:
        self.elapsed += dt

    def servo(self, servo_id: int) -> ServoDouble | None:
        return next((s for s in self.servos if s.servo_id == servo_id), None)


FRAME_A = bytes(range(14))
FRAME_B = bytes(range(100, 111))


def make_link(replies: list[Reply], *, timing: bool = True, baud: int = 1_000_000,
              **kw: object) -> tuple[Link, BusDouble, ManualClock]:
    bus, clock = BusDouble(replies, baudrate=baud), ManualClock()
    return Link(bus, clock, timing=timing, **kw), bus, clock  # type: ignore[arg-type]


def test_replies_arrive_at_wire_time() -> None:
    baud = 57_600
    bt = 10 / baud
    link, _, clock = make_link([Reply(1, FRAME_A, 0.0005), Reply(2, FRAME_B, 0.001)], baud=baud)
    link.write(b"\x00" * 12)
    first_start = 12 * bt + 0.0005
    assert link.next_arrival() == pytest.approx(first_start + bt)  # its first byte complete
    clock.advance(first_start + bt * 1.5)
    assert link.in_waiting == 1
    clock.advance(4 * bt)
    assert link.read(100) == FRAME_A[:5]
    # The second reply starts after the first ends plus its own Return Delay Time.
    second_start = first_start + len(FRAME_A) * bt + 0.001
    clock.advance(second_start - clock.now() - bt * 0.01)
    assert link.read(100) == FRAME_A[5:]
    clock.advance(2.5 * bt)
    assert link.read(100) == FRAME_B[:2]


def test_stepped_read_waits_for_the_next_frame() -> None:
    bt = 10 / 1_000_000
    link, _, clock = make_link([Reply(1, FRAME_A, 0.0002), Reply(2, FRAME_B, 0.0)])
    link.write(b"\x00" * 10)
    assert link.read(100) == FRAME_A  # clock skipped to the end of the first frame
    assert clock.now() == pytest.approx(10 * bt + 0.0002 + 14 * bt)
    assert link.read(100) == FRAME_B
    assert clock.now() == pytest.approx(10 * bt + 0.0002 + 25 * bt)
    assert link.read(100) == b"" and link.next_arrival() is None


def test_timing_none_delivers_at_once() -> None:
    link, _, clock = make_link([Reply(1, FRAME_A, 0.5), Reply(2, FRAME_B, 0.5)], timing=False)
    link.write(b"\x01")
    assert link.read(100) == FRAME_A + FRAME_B
    assert clock.now() == 0.0


def test_delay_ms_makes_the_answer_late() -> None:
    link, _, clock = make_link([Reply(1, FRAME_A, 0.0)], timing=False,
                               faults=FaultPlan(delay_s=0.040))
    link.write(b"\x01")
    clock.advance(0.039)
    link.reset_input()
    assert link.next_arrival() == pytest.approx(0.040)
    clock.advance(0.002)
    assert link.read(100) == FRAME_A  # the late reply survives a flush made before it came


def test_reset_input_drops_only_what_arrived() -> None:
    link, _, clock = make_link([Reply(1, FRAME_A, 0.0), Reply(2, FRAME_B, 0.001)])
    link.write(b"\x00")
    clock.advance(0.0005)
    link.reset_input()
    assert link.read(100) == FRAME_B


def test_physics_runs_to_the_clock_before_each_instruction() -> None:
    link, bus, clock = make_link([])
    clock.advance(0.25)
    link.write(b"\x00")
    assert bus.elapsed == pytest.approx(0.25)
    clock.advance(0.5)
    assert bus.elapsed == pytest.approx(0.25)  # nothing sent: nothing simulated yet
    link.settle()
    assert bus.elapsed == pytest.approx(0.75)


def test_timed_faults_fire_at_their_simulated_time() -> None:
    plan = FaultPlan(timed=(TimedFault(0.3, 2, "overload"), TimedFault(0.1, 2, "vanish"),
                            TimedFault(0.2, 2, "return"), TimedFault(0.1, 9, "shock")))
    link, bus, clock = make_link([], faults=plan)
    servo = ServoDouble(2, bus=bus)
    bus.servos.append(servo)
    clock.advance(0.15)
    link.write(b"\x00")
    assert servo.powered is False and servo.events == []
    clock.advance(1.0)
    link.settle()
    assert servo.powered is True
    assert servo.events == [(pytest.approx(0.2), "reboot"), (pytest.approx(0.3), "overload")]
    assert bus.elapsed == pytest.approx(1.15)


def test_bus_log_lines(tmp_path: Path) -> None:
    path = tmp_path / "bus.jsonl"
    path.write_text('{"earlier": true}\n')
    ping = bytes.fromhex("ff ff fd 00 01 03 00 01 19 4e")
    status = bytes.fromhex("ff ff fd 00 01 07 00 55 00 06 04 26 65 5d")
    link, _, _ = make_link([Reply(1, status, 0.0)], log=BusLog(path))
    link.write(ping)
    link.close()
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert lines[0] == {"earlier": True}
    tx, rx = lines[1:]
    assert tx["dir"] == "tx" and tx["hex"] == "ff ff fd 00 01 03 00 01 19 4e"
    assert (tx["id"], tx["inst"]) == (1, "ping")
    assert rx["dir"] == "rx" and bytes.fromhex(rx["hex"]) == status
    assert (rx["id"], rx["error"]) == (1, 0)
    assert rx["t"] >= tx["t"]
