"""Faults as the user sees them: retried and counted, or an error naming servo and axis."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from firmware_sim import state
from firmware_sim.clock import ManualClock
from firmware_sim.link import Link
from firmware_sim.servo import SimServo
from gimbalctl.bus import JointBus, open_bus
from gimbalctl.config.models import WireProtocol
from gimbalctl.errors import (
    BusError,
    BusTimeoutError,
    ConfigError,
    ServoFaultError,
    UnreachableError,
)

from .bus_rigs import PROTOCOLS, logged_frames, rig_config, sim_url

WRITES = {0x03, 0x04, 0x83}  # Write, Reg Write, Sync Write: the same codes on every protocol


def link_of(joints: JointBus) -> Link:
    return state.open_link(joints.config.bus.port.removeprefix("sim://").partition("?")[0])


def advance(joints: JointBus, seconds: float) -> None:
    """Step the simulated time of a ``clock=manual`` bus."""
    clock = link_of(joints).clock
    assert isinstance(clock, ManualClock)
    clock.advance(seconds)


def sim_servo(link: Link, servo_id: int) -> SimServo:
    servo = link.bus.servo(servo_id)
    assert servo is not None
    return servo


def instruction(frame: bytes, protocol: WireProtocol) -> int:
    """The instruction byte of a host frame (Protocol 2.0 header is 7 bytes, others 4)."""
    return frame[7] if protocol == "dynamixel2" else frame[4]


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_dropped_replies_are_retried_and_counted(protocol: WireProtocol) -> None:
    url = sim_url(protocol, "drop=0.2", "seed=7")
    with JointBus.open(rig_config(protocol, url, retries=4)) as joints:
        servos = [sim_servo(link_of(joints), i) for i in (1, 2, 3)]
        for n in range(8):
            for servo in servos:
                servo.poke_item("Present_Position", 400 + 10 * n + servo.servo_id)
            ticks = [round(a.ticks(math.degrees(j)))
                     for a, j in zip(joints.config.axes, joints.read_joints(), strict=True)]
            assert ticks == [400 + 10 * n + i for i in (1, 2, 3)]
        total = joints.stats.total
        assert total.timeouts > 0
        assert total.retries >= total.timeouts - 1
        assert sum(joints.stats.servo(i).timeouts for i in (1, 2, 3)) >= total.timeouts


@pytest.mark.parametrize("protocol", ["dynamixel2", "feetech-sts"])
def test_corrupt_replies_are_retried_and_counted(protocol: WireProtocol) -> None:
    url = sim_url(protocol, "corrupt=0.3", "seed=3")
    with JointBus.open(rig_config(protocol, url, retries=5)) as joints:
        sim_servo(link_of(joints), 2).poke_item("Present_Position", 1234)
        for _ in range(6):
            assert joints.bus.read(2, "Present_Position") == 1234
        stats = joints.stats
        assert stats.total.corrupt + stats.total.timeouts > 0  # a flipped header is unseen
        assert stats.servo(2).retries > 0


@pytest.mark.parametrize("protocol", ["dynamixel2", "dynamixel1", "feetech-scs"])
def test_vanished_servo_names_servo_and_axis(protocol: WireProtocol) -> None:
    url = sim_url(protocol, "clock=manual", "vanish=2@5-100")
    with JointBus.open(rig_config(protocol, url)) as joints:
        joints.read_joints()
        advance(joints, 6.0)
        with pytest.raises(BusTimeoutError, match=r"servo 2 \(tilt\)") as caught:
            joints.read_joints()
        assert (caught.value.servo_id, caught.value.axis) == (2, "tilt")
        assert joints.stats.servo(2).timeouts >= 3
        assert joints.stats.servo(1).transactions > joints.stats.servo(1).timeouts


def test_missing_servo_at_open_names_it() -> None:
    url = sim_url("dynamixel2", models=("XM430-W350", "XM430-W350", "XM430-W350"))
    config = rig_config("dynamixel2", url, models=("XM430-W350",) * 3)
    config = config.with_port(url.replace("servos=1:XM430-W350,2:", "servos=1:XM430-W350,4:"))
    with pytest.raises(BusTimeoutError, match=r"servo 2 \(tilt\) did not answer ping"):
        JointBus.open(config)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_overload_alert_raises_with_bits(protocol: WireProtocol) -> None:
    url = sim_url(protocol, "clock=manual", "fault=3:overload@1")
    with JointBus.open(rig_config(protocol, url)) as joints:
        joints.check_faults()
        advance(joints, 2.0)
        with pytest.raises(ServoFaultError) as caught:
            joints.read_joints()
        assert "overload" in caught.value.bits
        assert (caught.value.servo_id, caught.value.axis) == (3, "roll")
        with pytest.raises(ServoFaultError, match=r"servo 3 \(roll\).*overload"):
            joints.check_faults()
        assert "overload" in joints.telemetry()[2].hardware_errors
        joints.torque(False)  # still possible: the controlled stop after a fault


def test_no_read_runs_ahead_of_a_servo_reporting_a_fault(tmp_path: Path) -> None:
    """On Protocol 1.0 (a read per servo) servo 3 is not asked once servo 2 reports one."""
    log = tmp_path / "bus.jsonl"
    url = sim_url("dynamixel1", "clock=manual", "fault=2:overload@1", f"log={log}")
    with JointBus.open(rig_config("dynamixel1", url)) as joints:
        advance(joints, 2.0)
        before = len(logged_frames(log))
        with pytest.raises(ServoFaultError, match=r"servo 2 \(tilt\).*overload"):
            joints.read_joints()
        asked = [frame[2] for frame in logged_frames(log)[before:]]
    assert asked == [1, 2, 2]  # servo 2 again: its fault bits


def test_reboot_clears_the_alert() -> None:
    url = sim_url("dynamixel2", "clock=manual", "fault=1:overheating@1")
    with JointBus.open(rig_config("dynamixel2", url)) as joints:
        advance(joints, 2.0)
        assert joints.bus.hardware_errors(1) == ("overheating",)
        joints.bus.reboot(1)
        joints.check_faults()


@pytest.mark.parametrize("protocol", ["dynamixel2", "dynamixel1"])
def test_eeprom_write_refused(protocol: WireProtocol) -> None:
    """X series lock the EEPROM while torque is on, the AX-12A by its Lock register."""
    with JointBus.open(rig_config(protocol, sim_url(protocol))) as joints:
        if protocol == "dynamixel1":
            joints.bus.write(1, "Lock", 1)
        else:
            joints.torque(True)
        with pytest.raises(ServoFaultError, match=r"servo 1 \(pan\) refused") as caught:
            joints.bus.write(1, "Return_Delay_Time", 3)
        assert caught.value.bits  # the status error, by name
        assert joints.bus.read(1, "Return_Delay_Time") == 0


def test_wrong_model_on_an_axis() -> None:
    url = sim_url("dynamixel2", models=("XM430-W350", "XL330-M288", "XM430-W350"))
    found = r"axis tilt: servo 2 is XL330-M288 \(model number 1200\), the config says XL430"
    with pytest.raises(ConfigError, match=found):
        JointBus.open(rig_config("dynamixel2", url))


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_goal_outside_limits_is_refused_before_sending(protocol: WireProtocol,
                                                       tmp_path: Path) -> None:
    log = tmp_path / "bus.jsonl"
    with JointBus.open(rig_config(protocol, sim_url(protocol, f"log={log}"))) as joints:
        beyond = r"roll 90\.5° is beyond its limit of 90\.0°"
        with pytest.raises(UnreachableError, match=beyond) as caught:
            joints.cycle((0.0, 0.1, math.radians(90.5)))
        assert caught.value.axis == "roll"
        assert caught.value.limit_deg == 90.0
    sent = logged_frames(log)
    assert sent, "the log records the host's frames"
    assert not [f for f in sent if instruction(f, protocol) in WRITES]


@pytest.mark.parametrize(("protocol", "model"), [("feetech-sts", "STS3215"),
                                               ("dynamixel2", "XM430-W350")])
def test_stale_reply_is_never_taken_for_the_next(protocol: WireProtocol, model: str) -> None:
    # The reply comes 300 ms late, long after the 20 ms wait: a busy machine that wakes the
    # waiting reader late cannot make it see the reply in time.
    url = sim_url(protocol, "delay_ms=300")
    with open_bus(rig_config(protocol, url, retries=0).bus) as bus:
        bus.attach(2, model)
        link = state.open_link(url.removeprefix("sim://").partition("?")[0])
        sim_servo(link, 2).poke_item("Present_Position", 2000)
        with pytest.raises(BusTimeoutError):
            bus.read(2, "Present_Position")
        deadline = time.monotonic() + 30.0
        while not link.in_waiting:  # the late reply has now arrived, unread
            assert time.monotonic() < deadline, "the late reply never arrived"
            time.sleep(0.001)
        bus.timeout_ms = 1000  # long enough for the next reply, late as it is
        assert bus.read(2, "Goal_Position") == 2048  # not the stale 2000


def test_sts_and_scs_cannot_be_open_together() -> None:
    with (open_bus(rig_config("feetech-sts", sim_url("feetech-sts")).bus),
          pytest.raises(BusError, match=r"feetech-scs.*feetech-sts.*byte order")):
        open_bus(rig_config("feetech-scs", sim_url("feetech-scs")).bus)
    with open_bus(rig_config("feetech-scs", sim_url("feetech-scs")).bus) as scs:
        assert scs.ping(1) == 1284
