"""Opt-in smoke test on real servos: set GIMBALCTL_TEST_PORT (and, if not Dynamixel 2.0 at
1 Mbps, GIMBALCTL_TEST_PROTOCOL and GIMBALCTL_TEST_BAUD). Skipped otherwise."""

from __future__ import annotations

import os

import pytest

from gimbalctl.bus import open_bus
from gimbalctl.config.models import PROTOCOLS
from gimbalctl.config.rig import BusConfig

PORT = os.environ.get("GIMBALCTL_TEST_PORT", "")
pytestmark = pytest.mark.skipif(not PORT, reason="GIMBALCTL_TEST_PORT is not set")


def hardware_bus() -> BusConfig:
    protocol = os.environ.get("GIMBALCTL_TEST_PROTOCOL", "dynamixel2")
    assert protocol in PROTOCOLS, f"GIMBALCTL_TEST_PROTOCOL must be one of {PROTOCOLS}"
    baud = int(os.environ.get("GIMBALCTL_TEST_BAUD", "1000000"))
    return BusConfig(protocol, PORT, baud)


def test_scan_and_read_positions() -> None:
    with open_bus(hardware_bus()) as bus:
        found = [f for f in bus.scan() if f.model is not None]
        assert found, f"no known servo answered on {PORT}"
        for servo in found:
            bus.attach(servo.servo_id, servo.model or "", firmware=servo.firmware)
        positions = bus.sync_read("Present_Position", [f.servo_id for f in found])
        for servo in found:
            reg = bus.model_of(servo.servo_id).register("Present_Position")
            assert reg.min <= positions[servo.servo_id] <= reg.max
            assert bus.telemetry(servo.servo_id).voltage_v > 0
