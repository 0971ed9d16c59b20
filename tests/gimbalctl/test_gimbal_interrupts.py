"""Interruptions at the worst moments: inside an SDK transaction, right after a servo-run
move, and a serial link that disappears mid-move."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_sim import state
from firmware_sim.bus import SimBus
from firmware_sim.clock import WallClock
from firmware_sim.link import Link
from firmware_sim.rig import default_rig
from firmware_sim.tcp import TcpServer
from gimbalctl import BusError, JointAngles, default_config
from gimbalctl.gimbal import Gimbal
from tests.gimbalctl.test_gimbal import InterruptingClock, open_sim


class InterruptingRead:
    """A sim link's read that raises KeyboardInterrupt once, on its n-th call: Ctrl-C
    arriving while the SDK waits for a reply."""

    def __init__(self, link: Link, after: int) -> None:
        self.link, self.left = link, after
        self.inner = link.read

    def __call__(self, size: int) -> bytes:
        self.left -= 1
        if self.left == 0:
            raise KeyboardInterrupt
        return self.inner(size)


def test_ctrl_c_inside_a_transaction_still_brakes(monkeypatch: pytest.MonkeyPatch,
                                                  tmp_path: Path) -> None:
    gimbal, name = open_sim()
    try:
        link = state.open_link(name)
        log = tmp_path / "stop.jsonl"
        recording = gimbal.record(log)
        plan = gimbal.plan(JointAngles((170, 0, 0), degrees=True))
        gimbal.step(0.0)
        gimbal.goto(plan, wait=False)
        gimbal.step(0.3)  # moving fast now
        monkeypatch.setattr(link, "read", InterruptingRead(link, after=2))
        with pytest.raises(KeyboardInterrupt):  # not "port is in use"
            gimbal.step(5.0)
        recording.stop()
        monkeypatch.undo()
        link.clock.advance(1.0)
        pan = math.degrees(gimbal.bus.read_joints()[0])
    finally:
        gimbal.close()
    goals = [float(line.split('"goal_pan_deg": ')[1].split(",")[0])
             for line in log.read_text().splitlines()]
    assert goals[-1] == pytest.approx(pan, abs=1.0)  # braked to a stop and stayed there
    assert 20 < pan < 160  # on the way, well short of the goal


def test_stop_right_after_a_servo_run_move_brakes_from_where_it_is() -> None:
    gimbal, name = open_sim()
    try:
        gimbal.goto(JointAngles((90, 0, 0), degrees=True), wait=False)  # the servos run it
        state.open_link(name).clock.advance(0.05)  # ... and have barely started
        gimbal.clock = InterruptingClock(gimbal.clock, after=1)  # type: ignore[arg-type]
        with pytest.raises(KeyboardInterrupt):
            gimbal.goto(JointAngles((-30, 0, 0), degrees=True))
        pan = state.open_link(name).bus.servo(1)
        assert pan is not None
        # The move back started from rest where pan was (a degree or so from 0), so the
        # brake stays there: no goal extrapolated from the 90° that was last sent.
        goal_deg = (pan.read_item("Goal_Position") - 2048) * 360 / 4096
        assert -3 < goal_deg < 3
    finally:
        gimbal.close()


@pytest.fixture
def tcp_bus() -> Iterator[TcpServer]:
    server = TcpServer(Link(SimBus(default_rig()), WallClock(), timing=False))
    server.start()
    yield server
    server.stop()


def test_a_link_lost_mid_move_is_a_bus_fault(tcp_bus: TcpServer) -> None:
    gimbal = Gimbal.open(default_config().with_port(tcp_bus.url))
    try:
        gimbal.step(0.0)
        gimbal.goto(JointAngles((90, 0, 0), degrees=True), wait=False)
        gimbal.step(0.1)
        tcp_bus.stop()  # the adapter is unplugged
        with pytest.raises(BusError, match=f"lost port {tcp_bus.url}"):
            gimbal.step(2.0)
    finally:
        gimbal.close()
