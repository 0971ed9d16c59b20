"""The link's wire timing, stepped-clock reads, physics catch-up and bus log, on a SimBus."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from firmware_sim.bus import SimBus
from firmware_sim.buslog import BusLog
from firmware_sim.clock import ManualClock
from firmware_sim.faults import FaultPlan, TimedFault
from firmware_sim.link import Link
from firmware_sim.protocols import dynamixel2
from firmware_sim.servo import SimServo

# e-Manual Protocol 2.0 examples.
PING_1 = bytes.fromhex("ff ff fd 00 01 03 00 01 19 4e")
PRESENT_POSITION, GOAL_POSITION, TORQUE_ENABLE = 132, 116, 64  # XM430-W350 addresses
PING_STATUS_LEN = 14  # 11 + model number (2) + firmware version (1)
READ4_STATUS_LEN = 15  # 11 + 4 data bytes


def sync_read(address: int, length: int, ids: list[int]) -> bytes:
    params = address.to_bytes(2, "little") + length.to_bytes(2, "little") + bytes(ids)
    return dynamixel2.instruction_packet(0xFE, dynamixel2.SYNC_READ, params)


def make_link(delays_units: list[int], *, baud: int = 1_000_000, timing: bool = True,
              **kw: object) -> tuple[Link, SimBus, ManualClock]:
    servos = []
    for n, units in enumerate(delays_units, start=1):
        servo = SimServo("XM430-W350", n, baud)
        servo.poke_item("Return_Delay_Time", units)  # 2 µs per unit
        servos.append(servo)
    bus, clock = SimBus(servos, baudrate=baud), ManualClock()
    return Link(bus, clock, timing=timing, **kw), bus, clock  # type: ignore[arg-type]


def test_a_sync_read_chain_arrives_at_wire_time() -> None:
    baud = 57_600
    bt = 10 / baud
    link, _, clock = make_link([250, 100], baud=baud)
    request = sync_read(PRESENT_POSITION, 4, [1, 2])
    link.write(request)
    first_start = len(request) * bt + 500e-6
    assert link.next_arrival() == pytest.approx(first_start + READ4_STATUS_LEN * bt)
    clock.advance(first_start + bt * 1.5)
    assert link.in_waiting == 1
    clock.advance(4 * bt)
    assert len(link.read(100)) == 5
    # The second status follows the first one's end after its own Return Delay Time.
    second_start = first_start + READ4_STATUS_LEN * bt + 200e-6
    clock.advance(second_start - clock.now() - bt * 0.01)
    assert len(link.read(100)) == READ4_STATUS_LEN - 5
    clock.advance(5.5 * bt)
    assert link.read(100) == bytes.fromhex("ff ff fd 00 02")  # 5 bytes of ID 2's status


def test_host_bytes_written_back_to_back_leave_in_turn() -> None:
    bt = 10 / 1_000_000
    link, _, _ = make_link([0])
    goal = dynamixel2.instruction_packet(0xFE, dynamixel2.SYNC_WRITE,
                                         GOAL_POSITION.to_bytes(2, "little")
                                         + (4).to_bytes(2, "little") + bytes([1]) + bytes(4))
    link.write(goal)  # no reply; still going out when the ping follows at once
    link.write(PING_1)
    # The ping leaves after the sync write's last byte, and the status after the ping's.
    assert link.next_arrival() == pytest.approx((len(goal) + len(PING_1) + PING_STATUS_LEN)
                                                * bt)


def test_a_stepped_read_waits_for_the_next_frame() -> None:
    bt = 10 / 1_000_000
    link, _, clock = make_link([50, 0])
    link.write(sync_read(PRESENT_POSITION, 4, [1, 2]))
    first = link.read(100)  # clock skipped to the end of the first status
    assert first[4] == 1 and len(first) == READ4_STATUS_LEN
    end_first = 16 * bt + 100e-6 + READ4_STATUS_LEN * bt
    assert clock.now() == pytest.approx(end_first)
    assert link.read(100)[4] == 2
    assert clock.now() == pytest.approx(end_first + READ4_STATUS_LEN * bt)
    assert link.read(100) == b"" and link.next_arrival() is None


def test_timing_none_delivers_at_once() -> None:
    link, _, clock = make_link([250, 250], timing=False)
    link.write(sync_read(PRESENT_POSITION, 4, [1, 2]))
    assert len(link.read(100)) == 2 * READ4_STATUS_LEN
    assert clock.now() == 0.0


def test_delay_ms_makes_the_answer_late() -> None:
    link, _, clock = make_link([0], timing=False, faults=FaultPlan(delay_s=0.040))
    link.write(PING_1)
    assert link.next_arrival() == pytest.approx(0.040)  # (the whole frame, with timing off)
    assert len(link.read(100)) == PING_STATUS_LEN  # a stepped read waits for it
    assert clock.now() == pytest.approx(0.040)


def test_reset_input_drops_only_what_arrived() -> None:
    link, _, clock = make_link([0, 500])
    link.write(sync_read(PRESENT_POSITION, 4, [1, 2]))
    clock.advance(0.0005)  # ID 1's status has arrived, ID 2's is still to come
    link.reset_input()
    assert link.read(100)[4] == 2


def test_the_host_talking_over_a_reply_garbles_its_rest() -> None:
    link, _, clock = make_link([0])
    link.write(PING_1)
    clock.advance((len(PING_1) + 5) * 1e-5)  # 5 bytes of the status are in
    link.write(PING_1)
    assert len(link.read(100)) == 5  # the first status, cut short
    assert len(link.read(100)) == PING_STATUS_LEN  # the second, whole
    assert link.read(100) == b"" and link.next_arrival() is None


def test_physics_runs_to_the_clock_before_each_instruction() -> None:
    link, bus, clock = make_link([0])
    servo = bus.servos[0]
    servo.poke_item("Torque_Enable", 1)
    servo.poke_item("Goal_Position", 3000)
    clock.advance(2.0)
    assert servo.read_item("Present_Position") == 2048  # nothing sent: nothing simulated
    link.write(PING_1)
    assert servo.read_item("Present_Position") == 3000


def test_a_stalled_partial_frame_is_forgotten() -> None:
    link, _, clock = make_link([0])
    link.write(PING_1[:6])
    clock.advance(0.002)  # past the 1.5 ms inter-byte timeout
    link.write(PING_1)
    assert len(link.read(100)) == PING_STATUS_LEN


def test_timed_faults_fire_at_their_simulated_time() -> None:
    plan = FaultPlan(timed=(TimedFault(0.3, 2, "overload"), TimedFault(0.1, 2, "vanish"),
                            TimedFault(0.2, 2, "return")))
    link, bus, clock = make_link([0, 0], faults=plan)
    servo = bus.servos[1]
    servo.poke_item("Torque_Enable", 1)
    clock.advance(0.15)
    link.write(dynamixel2.instruction_packet(2, dynamixel2.PING))
    assert servo.powered is False and link.read(100) == b""
    clock.advance(0.1)
    link.settle()
    assert servo.powered is True and servo.read_item("Torque_Enable") == 0  # it rebooted
    servo.poke_item("Torque_Enable", 1)
    clock.advance(0.1)
    link.settle()
    assert servo.read_item("Hardware_Error_Status") == 0x20  # overload, e-Manual bit 5
    assert servo.read_item("Torque_Enable") == 0  # in the default Shutdown mask


def test_a_timed_fault_must_fit_the_bus() -> None:
    with pytest.raises(ValueError, match="no servo 9"):
        make_link([0], faults=FaultPlan(timed=(TimedFault(1.0, 9, "shock"),)))
    with pytest.raises(ValueError, match="AX-12A has no encoder"):
        Link(SimBus([SimServo("AX-12A", 1)]), ManualClock(),
             faults=FaultPlan(timed=(TimedFault(1.0, 1, "encoder"),)))


def test_bus_log_lines(tmp_path: Path) -> None:
    path = tmp_path / "bus.jsonl"
    path.write_text('{"earlier": true}\n')
    link, _, _ = make_link([0], log=BusLog(path))
    link.write(PING_1)
    status = link.read(100)
    link.close()
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert lines[0] == {"earlier": True}
    tx, rx = lines[1:]
    assert tx["dir"] == "tx" and tx["hex"] == "ff ff fd 00 01 03 00 01 19 4e"
    assert (tx["id"], tx["inst"]) == (1, "ping")
    assert rx["dir"] == "rx" and bytes.fromhex(rx["hex"]) == status
    assert (rx["id"], rx["error"]) == (1, 0)
    assert rx["t"] >= tx["t"]
