"""Persistence of ``sim://NAME`` between opens, the port lock, reset and status."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import serial

from firmware_sim import state, urlhandler
from firmware_sim.protocols import dynamixel2
from firmware_sim.urlhandler.protocol_sim import Serial

TORQUE_ENABLE, RETURN_DELAY, GOAL_POSITION = 64, 9, 116  # XM430-W350 addresses


@contextmanager
def sim(name: str, options: str = "clock=manual&timing=none") -> Iterator[Serial]:
    urlhandler.register()
    port = serial.serial_for_url(f"sim://{name}?{options}", baudrate=1_000_000, timeout=0)
    assert isinstance(port, Serial)
    try:
        yield port
    finally:
        port.close()


def write(port: Serial, servo_id: int, address: int, value: bytes) -> None:
    port.write(dynamixel2.instruction_packet(servo_id, dynamixel2.WRITE,
                                             address.to_bytes(2, "little") + value))
    assert port.read(100)[8] == 0  # status error byte


def age_state(name: str, seconds: float) -> None:
    """Pretend the saved state was written ``seconds`` earlier."""
    path = state.state_path(name)
    document = json.loads(path.read_text())
    document["saved_at"] -= seconds
    for servo in document["bus"]["servos"]:  # every wall-clock time in it moves back
        if servo["returns_at"] is not None:
            servo["returns_at"] -= seconds
    path.write_text(json.dumps(document))


def test_the_state_file_follows_xdg_state_home(isolated_state: Path) -> None:
    assert state.state_path("x") == isolated_state / "gimbalctl" / "sim-x.json"


def test_the_default_state_home(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("XDG_STATE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert state.state_path("x") == tmp_path / ".local" / "state" / "gimbalctl" / "sim-x.json"


def test_servos_move_on_between_two_opens() -> None:
    with sim("keep") as port:
        write(port, 1, TORQUE_ENABLE, b"\x01")
        write(port, 1, GOAL_POSITION, (3000).to_bytes(4, "little"))
        write(port, 2, RETURN_DELAY, b"\x07")
        servo = state.open_link("keep").bus.servo(1)
        assert servo is not None and servo.read_item("Present_Position") == 2048
    age_state("keep", 5.0)  # the next process looks 5 s later
    with sim("keep") as port:
        bus = state.open_link("keep").bus
        one, two = bus.servo(1), bus.servo(2)
        assert one is not None and two is not None
        assert one.read_item("Present_Position") == 3000
        assert one.read_item("Torque_Enable") == 1
        assert two.read_item("Return_Delay_Time") == 7


def test_a_goal_written_by_another_process_is_reached_here() -> None:
    writer = (
        "import serial, firmware_sim.urlhandler as u\n"
        "from firmware_sim.protocols import dynamixel2\n"
        "u.register()\n"
        "port = serial.serial_for_url('sim://shared?timing=none', baudrate=1000000)\n"
        "port.write(dynamixel2.instruction_packet(3, dynamixel2.WRITE, bytes([64, 0, 1])))\n"
        "port.write(dynamixel2.instruction_packet(3, dynamixel2.WRITE,\n"
        "                                         bytes([116, 0, 0x10, 0x04, 0, 0])))\n"
        "port.close()\n"
    )
    subprocess.run([sys.executable, "-c", writer], check=True, timeout=60)
    age_state("shared", 5.0)
    with sim("shared"):
        servo = state.open_link("shared").bus.servo(3)
        assert servo is not None and servo.read_item("Present_Position") == 0x0410


def test_a_saved_bus_of_other_models_is_refused_with_the_fix() -> None:
    with sim("rigged", "servos=5:XL430-W250"):
        assert [s.servo_id for s in state.open_link("rigged").bus.servos] == [5]
    with sim("rigged", "servos=5:XL430-W250"):  # the same models: the saved bus, kept
        assert [s.servo_id for s in state.open_link("rigged").bus.servos] == [5]
    message = (r"sim://rigged: the saved bus holds 5:XL430-W250, not the "
               r"1:XM430-W350,2:XM430-W350 asked for; "
               r"`gimbalctl sim reset --forget rigged` starts it anew")
    other = "servos=1:XM430-W350,2:XM430-W350"
    with pytest.raises(ValueError, match=message), sim("rigged", other):
        pass
    with sim("rigged", "state=none"):
        assert len(state.open_link("rigged").bus.servos) == 3


def test_one_holder_at_a_time() -> None:
    with sim("held"):
        with pytest.raises(serial.SerialException, match="busy"):
            serial.serial_for_url("sim://held", baudrate=1_000_000)
        other = subprocess.run(
            [sys.executable, "-c", "import serial, firmware_sim.urlhandler as u; u.register(); "
             "serial.serial_for_url('sim://held')"],
            capture_output=True, text=True, timeout=60)
        assert other.returncode != 0 and "busy" in other.stderr
    with sim("held"):
        pass  # free again once closed


def test_a_failed_save_keeps_the_old_state(monkeypatch: pytest.MonkeyPatch) -> None:
    with sim("safe") as port:
        write(port, 1, RETURN_DELAY, b"\x03")
    before = state.state_path("safe").read_text()

    def broken(*args: object, **kwargs: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr("firmware_sim.state.json.dump", broken)
    bus = state.load("safe")
    assert bus is not None
    with pytest.raises(OSError, match="disk full"):
        state.save("safe", bus)
    assert state.state_path("safe").read_text() == before
    assert sorted(p.name for p in state.state_dir().iterdir()) == ["sim-safe.json",
                                                                   "sim-safe.lock"]


def test_an_unreadable_state_is_named() -> None:
    path = state.state_path("junk")
    path.parent.mkdir(parents=True)
    path.write_text("{not json")
    with pytest.raises(serial.SerialException, match=r"sim-junk\.json"):
        serial.serial_for_url("sim://junk")


def test_reset_power_cycles_and_forget_deletes() -> None:
    with sim("cycle") as port:
        write(port, 1, TORQUE_ENABLE, b"\x01")
        write(port, 2, TORQUE_ENABLE, b"\x00")
        write(port, 2, RETURN_DELAY, b"\x09")
    assert state.reset("cycle") is True
    servos = {s["id"]: s for s in state.status("cycle")["servos"]}
    assert servos[1]["torque"] is False  # RAM back to defaults
    bus = state.load("cycle")
    assert bus is not None and bus.servos[1].read_item("Return_Delay_Time") == 9  # EEPROM kept
    with sim("cycle"), pytest.raises(state.PortBusyError):
        state.reset("cycle")
    assert state.reset("cycle", forget=True) is True
    assert not state.state_path("cycle").exists()
    assert list(state.state_dir().glob("sim-cycle*")) == []  # nothing left, lock file neither
    assert state.status("cycle")["saved"] is False
    assert state.reset("cycle") is False


# ---- the holder dies, windows end, a state is corrupt ---------------------------------

KILLED_WRITER = (
    "import os, signal, time, serial, firmware_sim.urlhandler as u\n"
    "from firmware_sim.protocols import dynamixel2\n"
    "u.register()\n"
    "port = serial.serial_for_url('sim://killed?timing=none', baudrate=1000000)\n"
    "port.write(dynamixel2.instruction_packet(2, dynamixel2.WRITE, bytes([64, 0, 1])))\n"
    "port.write(dynamixel2.instruction_packet(2, dynamixel2.WRITE,\n"
    "                                         bytes([116, 0, 0xB8, 0x0B, 0, 0])))\n"
    "print('sent', flush=True)\n"
    "time.sleep(60)\n"
)


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM, signal.SIGHUP])
def test_goals_survive_any_death_of_the_process_that_sent_them(signum: int) -> None:
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline() == "sent\n"
        path = state.state_path("killed")
        deadline = time.monotonic() + 30  # the writer saves in the background, soon
        while time.monotonic() < deadline and not (path.exists() and '"target": 3000' in
                                                   path.read_text()):
            time.sleep(0.01)
    finally:
        proc.send_signal(signum)
        proc.wait(timeout=30)
    age_state("killed", 5.0)
    with sim("killed"):
        servo = state.open_link("killed").bus.servo(2)
        assert servo is not None
        assert (servo.read_item("Goal_Position"), servo.read_item("Present_Position")) == (
            3000, 3000)


def test_a_vanish_window_ends_even_after_the_process_has_gone() -> None:
    with sim("gone", "timing=none&vanish=1@0-2"):
        time.sleep(0.05)  # the window opens at once
        servo = state.open_link("gone").bus.servo(1)
        state.open_link("gone").settle()
        assert servo is not None and not servo.powered
    with sim("gone", "timing=none"):  # a second later: still in the window
        assert not state.open_link("gone").bus.servos[0].powered
    age_state("gone", 3.0)  # after the window's end
    with sim("gone", "timing=none"):
        servo = state.open_link("gone").bus.servos[0]
        assert servo.powered and servo.returns_at is None


def test_a_window_that_ends_while_the_next_process_runs_ends_there() -> None:
    with sim("later", "timing=none&vanish=1@0-600"):
        state.open_link("later").settle()
    age_state("later", 600 - 0.2)  # the power returns 0.2 s after the next open
    with sim("later", "timing=none") as port:
        link = state.open_link("later")
        assert not link.bus.servos[0].powered
        time.sleep(0.3)
        port.write(dynamixel2.instruction_packet(1, dynamixel2.PING))
        assert link.bus.servos[0].powered


CORRUPT = {
    "a list": "[]",
    "an empty object": "{}",
    "no bus": '{"saved_at": 1.0}',
    "null saved_at": '{"saved_at": null, "bus": {"baudrate": 1000000, "servos": []}}',
    "string saved_at": '{"saved_at": "now", "bus": {"baudrate": 1000000, "servos": []}}',
    "not JSON": "{",
}


@pytest.mark.parametrize("text", CORRUPT.values(), ids=CORRUPT.keys())
def test_a_corrupt_state_names_the_file_and_the_fix(text: str) -> None:
    path = state.state_path("broken")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    with pytest.raises(state.StateError) as caught:
        state.load("broken")
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    assert message.endswith("`gimbalctl sim reset --forget broken` starts it anew")


@pytest.mark.parametrize("key", ["actual", "temperature", "velocity"])
def test_infinite_or_missing_physics_is_corrupt(key: str) -> None:
    with sim("inf"):
        pass
    path = state.state_path("inf")
    document = json.loads(path.read_text())
    document["bus"]["servos"][0][key] = math.inf
    path.write_text(json.dumps(document))  # writes Infinity, which json.loads accepts
    with pytest.raises(state.StateError, match=r"finite number.*inf"):
        state.load("inf")
    del document["bus"]["servos"][1][key]
    document["bus"]["servos"][0][key] = 1.0
    path.write_text(json.dumps(document))
    with pytest.raises(state.StateError, match=f"no '{key}'"):
        state.load("inf")


@pytest.mark.parametrize("name", ["", "/", "a/b", "..", "../x", "-h", "-", ".hidden", "a b"])
def test_names_are_plain(name: str) -> None:
    with pytest.raises(ValueError, match="bad sim bus name"):
        state.state_path(name)
    with pytest.raises(serial.SerialException, match="bad sim bus name"):
        serial.serial_for_url(f"sim://{name}", baudrate=1_000_000)
