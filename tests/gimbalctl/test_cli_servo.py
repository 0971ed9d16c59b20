"""``gimbalctl servo ...`` on the simulator: the setup walk end to end on a pty, and each
command's success and refusal paths (exit codes, one-line errors, nothing written)."""

from __future__ import annotations

import json
import os
import pty
import select
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

from firmware_sim import state
from firmware_sim.bus import SimBus
from firmware_sim.clock import WallClock
from firmware_sim.link import Link
from firmware_sim.pty import PtyServer
from firmware_sim.servo import SimServo
from gimbalctl.config.models import WireProtocol
from gimbalctl.config.rig import config_to_toml

from .bus_rigs import rig_config
from .cli_runner import Input, cli, command
from .test_servo_setup import (
    LIMITS,
    config_for,
    eeprom,
    expected_limits,
    factory,
    limits_of,
    save_rig,
)

PORT = "sim://rig?timing=none"


def write_config(tmp_path: Path, protocol: WireProtocol = "dynamixel2", port: str = PORT,
                 models: Sequence[str] | None = None) -> Path:
    path = tmp_path / "gimbal.toml"
    path.write_text(config_to_toml(config_for(protocol, port, models)), encoding="utf-8")
    return path


def run(config: Path, *args: str, stdin: Input = None) -> tuple[int, str, str]:
    """``gimbalctl --config CONFIG servo ARGS`` in this process: (exit code, stdout, stderr)."""
    done = cli("--config", str(config), "servo", *args, stdin=stdin)
    return done.returncode, done.stdout, done.stderr


def saved() -> list[SimServo]:
    bus = state.load("rig")
    assert bus is not None
    return bus.servos


def refused(config: Path, *args: str, words: str, code: int = 2) -> None:
    """The command fails with ``code``, one line on stderr naming the problem, and leaves
    every servo's EEPROM and torque as they were."""
    before = [eeprom(s) for s in saved()]
    got, _, err = run(config, *args)
    assert got == code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gimbalctl: error: "), err
    assert words in lines[0], lines[0]
    assert [eeprom(s) for s in saved()] == before


@pytest.fixture
def rig(tmp_path: Path) -> Path:
    """Two set-up XM430-W350 at IDs 1 and 2, 1 Mbps (Return Delay Time still 500 µs)."""
    save_rig(PORT, [factory("XM430-W350", powered=True, servo_id=i, baudrate=1_000_000)
                    for i in (1, 2)])
    return write_config(tmp_path)


def test_setup_end_to_end_on_a_pty(tmp_path: Path) -> None:
    """The console command, its stdin and stdout on a pty, against factory servos on a
    simulated bus served on another pty; each servo is plugged in when asked for."""
    models = ("XM430-W350", "XL430-W250", "XL330-M288")
    servos = [factory(m) for m in models]
    check = rig_config("dynamixel2", "unused", models=models, limits=LIMITS, timeout_ms=100,
                       retries=1)
    config = tmp_path / "gimbal.toml"
    config.write_text(config_to_toml(check), encoding="utf-8")
    server = PtyServer(Link(SimBus(servos, baudrate=57600), WallClock()))
    master, slave = pty.openpty()
    server.start()
    try:
        proc = subprocess.Popen(command("--config", str(config), "--port", server.path, "servo",
                                        "setup"), stdin=slave, stdout=slave, stderr=slave)
        os.close(slave)
        output = b""
        asked = 0
        deadline = time.monotonic() + 60
        names = ("pan", "tilt", "roll")
        while time.monotonic() < deadline:
            if select.select([master], [], [], 0.05)[0]:
                try:
                    output += os.read(master, 4096)
                except OSError:  # EIO: the child has exited and closed the terminal
                    break
            if asked < 3 and f"connect only the {names[asked]} servo".encode() in output:
                for n, servo in enumerate(servos):
                    servo.powered = n == asked
                asked += 1
                os.write(master, b"\n")
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            pytest.fail("servo setup did not end; it printed: "
                        + output.decode(errors="replace")[-2000:])
        for servo in servos:
            servo.powered = True
        scan = cli("--config", str(config), "--port", server.path, "scan", "--ids", "0-9",
                   "--json", check=True)
    finally:
        os.close(master)
        server.stop()
    assert [(f["servo_id"], f["model"], f["baudrate"]) for f in json.loads(scan.stdout)] == [
        (1, models[0], 1_000_000), (2, models[1], 1_000_000), (3, models[2], 1_000_000)]
    text = output.decode(errors="replace")
    assert proc.returncode == 0, text
    assert asked == 3
    for name in ("pan", "tilt", "roll"):
        assert f"{name}: set up: servo" in text
    for n, (servo, axis) in enumerate(zip(servos, check.axes, strict=True)):
        assert (servo.servo_id, servo.baudrate) == (axis.servo.id, 1_000_000)
        assert servo.read_item("Return_Delay_Time") == 0
        assert limits_of(servo) == expected_limits(check, n)


class Plugging:
    """stdin for the walk in this process: the n-th answer (Enter) plugs in the servo
    ``order[n]`` of sim://rig alone; then the input ends."""

    def __init__(self, order: Sequence[int]) -> None:
        self.order = list(order)

    def isatty(self) -> bool:
        return False

    def readline(self) -> str:
        if not self.order:
            return ""
        plugged = self.order.pop(0)
        for n, servo in enumerate(state.open_link("rig").bus.servos):
            servo.powered = n == plugged
        return "\n"


def test_setup_json_and_a_second_run(tmp_path: Path) -> None:
    save_rig(PORT, [factory("STS3215") for _ in range(3)])
    config = write_config(tmp_path, "feetech-sts")
    code, out, err = run(config, "setup", "--json", stdin=Plugging([0, 1, 2]))
    assert code == 0, err
    report = json.loads(out)["axes"]
    assert [(a["axis"], a["now"]["id"], a["left_alone"]) for a in report] == [
        ("pan", 1, False), ("tilt", 2, False), ("roll", 3, False)]
    assert all(a["settings"]["Return_Delay_Time"] == 0 for a in report)
    assert err.count("connect only the") == 3
    code, out, _ = run(config, "setup", "--axis", "tilt", stdin=Plugging([1]))
    assert code == 0
    assert out.strip() == ("tilt: already set up: servo 2 at 1000000 baud reads "
                           "Return_Delay_Time 0, Min_Position_Limit 1024, Max_Position_Limit "
                           "2730, ID 2, Baud_Rate 0")


def test_setup_stops_at_the_end_of_input(tmp_path: Path) -> None:
    save_rig(PORT, [factory("XM430-W350")])
    config = write_config(tmp_path)
    code, _, err = run(config, "setup", stdin="")
    assert code == 4
    assert err.strip().endswith("gimbalctl: error: setup stopped: no more answers on stdin")
    assert saved()[0].read_item("Return_Delay_Time") == 250


def test_setup_refuses_an_unknown_axis_or_baud(rig: Path) -> None:
    refused(rig, "setup", "--axis", "yaw", words="'yaw' is not an axis")
    refused(rig, "setup", "--search-baud", "500000",
            words="XM430-W350 (pan) does not support 500000 baud")


def test_set_id(rig: Path) -> None:
    refused(rig, "set-id", "1", "2", words="ID 2 is taken at 1000000 baud")
    refused(rig, "set-id", "1", "253", words="ID: 253 is outside 0..252")
    # 253 is a Feetech or AX-12A ID, not a Protocol 2.0 one; 254 is no servo's.
    refused(rig, "set-id", "253", "3", words="servo ID 253 is outside 0..252 on "
                                                     "dynamixel2")
    refused(rig, "read", "254", "ID", words="254 is outside 0..253")
    refused(rig, "set-id", "7", "3", words="servo 7 does not answer at 1000000 baud",
            code=3)
    code, out, err = run(rig, "set-id", "1", "5", "--json")
    assert code == 0, err
    report = json.loads(out)
    assert (report["before"]["id"], report["now"]["id"]) == (1, 5)
    assert report["registers"][0]["value"] == 5
    assert sorted(s.servo_id for s in saved()) == [2, 5]


def test_set_baud(rig: Path) -> None:
    refused(rig, "set-baud", "1", "500000",
            words="XM430-W350 does not support 500000 baud")
    code, out, err = run(rig, "set-baud", "1", "57600")
    assert code == 0, err
    assert out.splitlines() == [
        "servo 1 moved from 1000000 to 57600 baud",
        "now answers as servo 1 (XM430-W350, firmware 52, 57600 baud): "
        "Baud_Rate = 1 (57600 baud)"]
    assert saved()[0].baudrate == 57600
    code, out, _ = run(rig, "read", "1", "ID", "--baud", "57600")
    assert (code, out.split()[-1]) == (0, "1")


def test_read_by_name_or_address(rig: Path) -> None:
    code, out, _ = run(rig, "read", "2", "Return_Delay_Time")
    assert (code, out.strip()) == (0, "servo 2 (XM430-W350, firmware 52, 1000000 baud) @9:1 "
                                      "Return_Delay_Time = 250 (500 µs)")
    code, out, _ = run(rig, "read", "2", "@132:4", "--json")
    register = json.loads(out)["register"]
    assert (register["name"], register["unit"]) == ("Present_Position", "°")
    assert register["value"] == saved()[1].read_item("Present_Position")
    assert register["physical"] == pytest.approx(register["value"] * 360 / 4096, abs=1e-6)
    refused(rig, "read", "2", "@116:2", words="Goal_Position is @116:4")
    refused(rig, "read", "2", "Speed", words="XM430-W350 has no register 'Speed'")


def test_write(rig: Path) -> None:
    saved_bus = state.load("rig")
    assert saved_bus is not None
    saved_bus.servos[1].poke_item("Torque_Enable", 1)
    state.save("rig", saved_bus)
    code, out, err = run(rig, "write", "2", "Return_Delay_Time", "0", "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["registers"][0]["value"] == 0
    servo = saved()[1]
    assert (servo.read_item("Return_Delay_Time"), servo.read_item("Torque_Enable")) == (0, 1)
    refused(rig, "write", "2", "Present_Position", "0", words="is read-only")
    refused(rig, "write", "2", "Return_Delay_Time", "255", words="outside 0..254")
    refused(rig, "write", "2", "ID", "1", words="ID 1 is taken")
    refused(rig, "write", "2", "Baud_Rate", "8", words="outside 0..7")


def test_write_keeps_goals_within_the_joint_limits(rig: Path) -> None:
    # Servo 1 drives pan (an XM430-W350, -60..90° about 2048 ticks, 4096 per turn).
    # 1365 ticks is -60.029°, just past the lower limit; 3073 is 90.088°, past the upper.
    refused(rig, "write", "1", "Goal_Position", "1365",
            words="Goal_Position 1365: pan -60.029° is beyond its limit of -60.0°")
    refused(rig, "write", "1", "Goal_Position", "3073",
            words="Goal_Position 3073: pan 90.1° is beyond its limit of 90.0°")
    code, _, err = run(rig, "write", "1", "Goal_Position", "3072")
    assert code == 0, err
    assert saved()[0].read_item("Goal_Position") == 3072


def test_write_baud_rate_moves_the_servo(rig: Path) -> None:
    code, out, err = run(rig, "write", "2", "@8:1", "4", "--json")
    assert code == 0, err
    assert json.loads(out)["now"]["baudrate"] == 2_000_000
    assert saved()[1].baudrate == 2_000_000


def test_dump(rig: Path) -> None:
    code, out, _ = run(rig, "dump", "1", "--json")
    assert code == 0
    report: dict[str, Any] = json.loads(out)
    values = {r["name"]: r["value"] for r in report["registers"]}
    servo = saved()[0]
    for name in ("ID", "Baud_Rate", "Return_Delay_Time", "Max_Position_Limit", "Shutdown"):
        assert values[name] == servo.read_item(name)
    code, out, _ = run(rig, "dump", "1")
    lines = out.splitlines()
    assert lines[0] == "servo 1 (XM430-W350, firmware 52, 1000000 baud)"
    assert "   9    1 RW E Return_Delay_Time          250 (500 µs)" in lines


def test_reboot(rig: Path, tmp_path: Path) -> None:
    saved_bus = state.load("rig")
    assert saved_bus is not None
    saved_bus.servos[0].raise_hardware_error("overheating")
    state.save("rig", saved_bus)
    code, out, err = run(rig, "reboot", "1")
    assert code == 0, err
    assert out.splitlines()[-1].endswith("Torque_Enable = 0, Hardware_Error_Status = 0")
    save_rig(PORT, [factory("AX-12A", powered=True)])
    ax = write_config(tmp_path, "dynamixel1")
    refused(ax, "reboot", "1", words="dynamixel1 has no reboot instruction")


def test_factory_reset(rig: Path, tmp_path: Path) -> None:
    before = [eeprom(s) for s in saved()]
    code, _, err = run(rig, "factory-reset", "2", stdin="n\n")
    assert code == 4
    assert err.splitlines() == [
        "reset servo 2 (XM430-W350, firmware 52, 1000000 baud) to factory settings (it will "
        "answer at ID 1, 57600 baud)? [y/N]: ",
        "gimbalctl: error: factory reset not confirmed: nothing written"]
    assert [eeprom(s) for s in saved()] == before
    refused(rig, "factory-reset", "2", "--keep-baud", "--yes",
            words="Protocol 2.0 cannot keep the baud without the ID: add --keep-id")
    code, out, err = run(rig, "factory-reset", "2", "--keep-id", "--json", stdin="y\n")
    assert code == 0, err
    assert "(it will answer at ID 2, 57600 baud)?" in err
    assert json.loads(out)["now"] == {"id": 2, "baudrate": 57600, "model": "XM430-W350",
                                      "model_number": 1020, "firmware": 52}
    assert saved()[1].baudrate == 57600
    save_rig(PORT, [factory("STS3215", powered=True)])
    sts = write_config(tmp_path, "feetech-sts")
    refused(sts, "factory-reset", "1", "--yes",
            words="feetech-sts servos have no factory reset instruction")


def test_write_takes_negative_values(rig: Path) -> None:
    code, out, err = run(rig, "write", "2", "Homing_Offset", "-100")
    assert code == 0, err
    assert out.splitlines()[0] == "servo 2 Homing_Offset = 0 (0 °) -> -100 (-8.78906 °)"
    assert saved()[1].read_item("Homing_Offset") == -100
