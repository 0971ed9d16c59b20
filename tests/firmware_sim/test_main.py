"""``python -m firmware_sim`` in a subprocess: serving, signals, status and reset."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import dynamixel_sdk as dxl
import pytest
import serial

from firmware_sim import urlhandler
from firmware_sim.protocols import dynamixel2
from tests.firmware_sim.sdk_ports import DxlPort, DxlUrlPort, opened

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
XM430_W350, AX_12A = 1020, 12


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "firmware_sim", *args],
                          capture_output=True, text=True, timeout=60)


@contextmanager
def serving(*args: str) -> Iterator[tuple[subprocess.Popen[str], str]]:
    proc = subprocess.Popen([sys.executable, "-m", "firmware_sim", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        yield proc, proc.stdout.readline().rstrip("\n")
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=30)


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_serves_a_pty_until_signalled(stop: signal.Signals, tmp_path: Path) -> None:
    log = tmp_path / "bus.jsonl"
    config = str(CONFIGS / "sim-xm430-w350.toml")
    with serving("--config", config, "--pty", "--log", str(log)) as (proc, port_name):
        assert port_name.startswith("/dev/pts/")
        packets = dxl.PacketHandler(2.0)
        with opened(DxlPort, port_name) as port:
            for i in (1, 2, 3):
                assert packets.ping(port, i)[:2] == (XM430_W350, dxl.COMM_SUCCESS)
        proc.send_signal(stop)
        assert proc.wait(timeout=30) == 0
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    assert [(line["dir"], line["id"]) for line in lines[:2]] == [("tx", 1), ("rx", 1)]


def test_serves_tcp_with_the_config_servos() -> None:
    config = str(CONFIGS / "ax12a-protocol1.toml")
    with serving("--config", config, "--listen", "0") as (proc, url):
        assert url.startswith("socket://127.0.0.1:")
        packets = dxl.PacketHandler(1.0)
        with opened(DxlUrlPort, url) as port:
            assert packets.ping(port, 2)[:2] == (AX_12A, dxl.COMM_SUCCESS)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0


@pytest.mark.parametrize("args", [
    [], ["--pty"], ["--config", "nowhere.toml", "--pty"],
    ["--config", str(CONFIGS / "sim-xm430-w350.toml"), "--listen", "localhost"],
])
def test_bad_invocations_exit_2(args: list[str]) -> None:
    result = run(*args)
    assert result.returncode == 2 and result.stderr and not result.stdout


def test_status_and_reset() -> None:
    urlhandler.register()
    port = serial.serial_for_url("sim://cli?timing=none", baudrate=1_000_000, timeout=0)
    try:
        # Torque Enable
        port.write(dynamixel2.instruction_packet(2, dynamixel2.WRITE, bytes([64, 0, 1])))
    finally:
        port.close()
    report = json.loads(run("status", "cli", "--json").stdout)
    assert report["saved"] is True
    assert [(s["id"], s["model"], s["torque"]) for s in report["servos"]] == [
        (1, "XM430-W350", False), (2, "XM430-W350", True), (3, "XM430-W350", False)]
    text = run("status", "cli").stdout
    assert "XM430-W350" in text and "torque on" in text
    assert run("reset", "cli").returncode == 0
    report = json.loads(run("status", "cli", "--json").stdout)
    assert not any(s["torque"] for s in report["servos"])
    assert run("reset", "cli", "--forget").returncode == 0
    assert json.loads(run("status", "cli", "--json").stdout)["saved"] is False
