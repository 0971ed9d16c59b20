"""The port adapter: any port string, errors naming the port, baud changes, explicit timing;
and the whole bus over a pty and TCP served by ``python -m firmware_sim``."""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import pytest

from firmware_sim import state
from gimbalctl.bus import JointBus, open_bus
from gimbalctl.config.models import WireProtocol
from gimbalctl.config.rig import config_to_toml
from gimbalctl.errors import BusError, PortError

from .bus_rigs import rig_config, sim_url


def test_missing_device_is_a_port_error_naming_it() -> None:
    config = rig_config("dynamixel2", "/dev/ttyGIMBALCTL-NONE")
    with pytest.raises(PortError, match=r"^cannot open port /dev/ttyGIMBALCTL-NONE: ") as e:
        open_bus(config.bus)
    assert "\n" not in str(e.value)


def test_busy_port_is_a_port_error_naming_it() -> None:
    port = "sim://held?timing=none&servos=1:XM430-W350"
    with (open_bus(rig_config("dynamixel2", port).bus),
          pytest.raises(PortError, match=r"cannot open port sim://held.*busy")):
        open_bus(rig_config("dynamixel2", port).bus)


def test_unknown_url_scheme_is_a_port_error() -> None:
    with pytest.raises(PortError, match="nosuch://x"):
        open_bus(rig_config("feetech-sts", "nosuch://x").bus)


def test_baud_change_keeps_the_port_open() -> None:
    url = sim_url("dynamixel2", models=("XM430-W350@57600", "XM430-W350", "XM430-W350"))
    with open_bus(rig_config("dynamixel2", url).bus) as bus:
        link = state.open_link(url.removeprefix("sim://").partition("?")[0])
        serial_port = bus.sdk_port.ser
        bus.baudrate = 57600
        assert bus.sdk_port.ser is serial_port
        assert state.open_link(url.removeprefix("sim://").partition("?")[0]) is link
        assert link.bus.baudrate == 57600
        assert bus.ping(1) == 1020


def test_packet_timeout_comes_from_the_config() -> None:
    with open_bus(rig_config("feetech-sts", sim_url("feetech-sts"), timeout_ms=7).bus) as bus:
        port = bus.sdk_port
        port.setPacketTimeout(100)
        assert port.packet_timeout == pytest.approx(7 + 100 * 10_000 / 1_000_000)
        bus.timeout_ms = 3
        port.setPacketTimeout(0)
        assert port.packet_timeout == 3


def test_loop_url_opens_and_its_echo_is_no_answer() -> None:
    """loop:// echoes the host's own packet back, which is not a status packet."""
    config = rig_config("dynamixel2", "loop://", retries=1)
    with open_bus(config.bus) as bus, pytest.raises(BusError, match="servo 5: corrupt"):
        bus.ping(5)
    assert bus.stats.servo(5).corrupt == 2


@contextmanager
def served(config_file: Path, *where: str, timing: str = "none") -> Iterator[str]:
    """``python -m firmware_sim`` serving ``config_file``; yields the port it prints."""
    proc = subprocess.Popen([sys.executable, "-m", "firmware_sim", "--config", str(config_file),
                             *where, "--timing", timing],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        yield proc.stdout.readline().strip()
    finally:
        proc.terminate()
        proc.communicate(timeout=30)


@pytest.mark.parametrize(("protocol", "where"), [
    ("dynamixel2", ("--pty",)), ("feetech-sts", ("--pty",)), ("dynamixel1", ("--pty",)),
    ("feetech-scs", ("--listen", "127.0.0.1:0"))])
def test_joint_bus_through_a_served_port(protocol: WireProtocol, where: tuple[str, ...],
                                         tmp_path: Path) -> None:
    config_file = tmp_path / "gimbal.toml"
    config_file.write_text(config_to_toml(rig_config(protocol, "unused")))
    with served(config_file, *where) as port:
        config = rig_config(protocol, port, timeout_ms=200)
        with JointBus.open(config) as joints:
            joints.torque(True)
            goals = (0.2, -0.1, 0.0)
            joints.cycle(goals)
            assert [s.torque_on for s in joints.telemetry()] == [True, True, True]
            assert [f.servo_id for f in joints.bus.scan(range(1, 5))] == [1, 2, 3]
            assert joints.bus.sync_read("Goal_Position", (1, 2, 3)) == {
                a.servo.id: round(a.ticks(math.degrees(g)))
                for a, g in zip(config.axes, goals, strict=True)}
            joints.torque(False)


@pytest.mark.parametrize("where", ["sim", "pty"])
def test_waiting_for_a_reply_leaves_the_core_free(where: str, tmp_path: Path) -> None:
    """At 57,600 baud a ping and its reply take 4 ms on the wire; the SDKs poll the port
    all that time, so the port adapter waits for input instead (the simulator's own wait,
    or select on the pty): the host's CPU time stays a fraction of the wall time."""
    config = rig_config("dynamixel2", "unused", models=("XM430-W350",) * 3, timeout_ms=200)
    config = replace(config, bus=replace(config.bus, baudrate=57600))
    config_file = tmp_path / "gimbal.toml"
    config_file.write_text(config_to_toml(config))
    with contextlib.ExitStack() as stack:
        if where == "pty":
            port = stack.enter_context(served(config_file, "--pty", timing="wire"))
        else:
            port = sim_url("dynamixel2", models=("XM430-W350@57600",) * 3).replace(
                "timing=none", "timing=wire")
        bus = stack.enter_context(open_bus(replace(config.bus, port=port)))
        assert bus.ping(1) == 1020
        wall, cpu = time.perf_counter(), time.process_time()
        for _ in range(20):
            assert bus.ping(2) == 1020
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    assert wall > 20 * 0.004  # the wire's own time: the replies were paced
    assert cpu < 0.5 * wall


def test_importing_the_bus_layer_loads_no_sdk_or_serial() -> None:
    code = ("import sys, json, gimbalctl.bus; "
            "print(json.dumps(sorted(m.split('.')[0] for m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert not set(json.loads(out)) & {"dynamixel_sdk", "scservo_sdk", "serial",
                                        "firmware_sim"}
