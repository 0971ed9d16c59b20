"""The command line end to end on the built-in simulator.

Every test runs ``gimbalctl`` as a user would, with the simulator's saved state in the
test's own XDG_STATE_HOME (so commands see each other's moves, as powered servos would),
and checks exit codes, JSON and error lines.  The commands run in this process
(``cli_runner.cli``); Ctrl-C and the interactive pty sessions run real processes.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import pty
import select
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from . import cli_runner
from .cli_runner import cli, ok, refused, spawn

ROOT = Path(__file__).resolve().parents[2]


def gimbalctl(*args: str, check: bool = True, timeout: float = 60,
              ) -> subprocess.CompletedProcess[str]:
    """The CLI as a process of its own; with ``check``, fail the test on a non-zero exit.
    (For test_serve_cli, whose commands go to a serve running in another process.)"""
    return spawn(*args, check=check, timeout=timeout)


def bad_input(*args: str, words: str, code: int = 2) -> None:
    """The command, as a process of its own, fails with ``code`` and one line on stderr
    naming the problem (see ``cli_runner.refused``; in this process: ``refused``)."""
    refused(*args, words=words, code=code, runner=spawn)


def as_json(*args: str) -> Any:
    return json.loads(ok(*args, "--json"))


def joints_deg() -> dict[str, float]:
    return as_json("status")["joints_deg"]  # type: ignore[no-any-return]


def test_help_lists_the_commands() -> None:
    out = ok("--help")
    for command in ("goto", "jog", "status", "scan", "home", "stop", "torque", "calibrate",
                    "run", "sim", "doctor", "config", "analyze", "servo", "plot"):
        assert f"  {command} " in out


def test_help_imports_nothing_heavy() -> None:
    code = ("import sys; from gimbalctl.cli import cli; "
            "print(sorted({m.split('.')[0] for m in sys.modules}))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True).stdout
    for heavy in ("serial", "dynamixel_sdk", "scservo_sdk", "numpy", "scipy", "firmware_sim",
                  "matplotlib", "tomlkit"):
        assert f"'{heavy}'" not in loaded


def test_status_json_describes_the_built_in_gimbal() -> None:
    status = as_json("status")
    assert len(status["quaternion"]) == 4
    assert math.isclose(math.fsum(v * v for v in status["quaternion"]), 1.0, rel_tol=1e-6)
    assert set(status["joints_deg"]) == {"pan", "tilt", "roll"}
    assert [s["servo_id"] for s in status["servos"]] == [1, 2, 3]
    assert all(s["model"] == "XM430-W350" for s in status["servos"])
    assert status["sequence"] == "ZYX"


def test_goto_then_status_sees_the_move() -> None:
    out = as_json("goto", "--euler=30,-20,0")
    assert out["planned"]["duration_s"] > 0
    assert set(out["planned"]["peak_rates_dps"]) == {"pan", "tilt", "roll"}
    joints = joints_deg()
    assert joints["pan"] == pytest.approx(30, abs=0.5)
    assert joints["tilt"] == pytest.approx(-20, abs=0.5)
    assert joints["roll"] == pytest.approx(0, abs=0.5)


def test_goto_every_target_kind() -> None:
    ok("goto", "--joints", "10,20,-5")
    assert list(joints_deg().values()) == pytest.approx([10, 20, -5], abs=0.5)
    ok("goto", "--quat", "0.9659258,0,0,0.258819")  # 30° of pan
    assert joints_deg()["pan"] == pytest.approx(30, abs=0.5)
    ok("goto", "--euler", "0,-10,30", "--order", "XYZ", "--path", "joint")
    status = as_json("status")
    assert status["joints_deg"]["roll"] != pytest.approx(0, abs=1)
    ok("goto", "--look-at", "1,1,0")  # 45° to the left, level
    assert list(joints_deg().values()) == pytest.approx([45, 0, 0], abs=0.6)


def test_jog_home_and_frames() -> None:
    ok("jog", "pan", "10")
    assert joints_deg()["pan"] == pytest.approx(10, abs=0.5)
    ok("jog", "tilt", "-5")
    assert joints_deg()["tilt"] == pytest.approx(-5, abs=0.5)
    ok("jog", "--axis", "0,0,1", "-10", "--frame", "base")
    assert joints_deg()["pan"] == pytest.approx(0, abs=0.6)
    ok("home")
    assert list(joints_deg().values()) == pytest.approx([0, 0, 0], abs=0.5)


def test_no_wait_returns_and_the_servos_finish_on_their_own() -> None:
    out = as_json("goto", "--joints", "40,0,0", "--no-wait")
    assert out["waited"] is False
    time.sleep(0.6)  # the simulated servos move on between commands
    assert joints_deg()["pan"] == pytest.approx(40, abs=0.5)
    # A slow plan stays slow when the servos run it: 20° over 10 s (a loaded machine may
    # take seconds between two commands; the move must still be on its way).
    ok("goto", "--joints", "20,0,0", "--no-wait", "--duration", "10")
    time.sleep(1.0)
    # At full speed pan would be back at 20° within half a second.
    assert 22 < joints_deg()["pan"] < 39.9


def test_torque_off_and_on() -> None:
    ok("torque", "on")
    assert all(s["torque_on"] for s in as_json("status")["servos"])
    ok("torque", "off")
    assert not any(s["torque_on"] for s in as_json("status")["servos"])


def test_bad_input_is_one_line_exit_2_and_nothing_moves(tmp_path: Path) -> None:
    log = tmp_path / "bus.jsonl"
    port = f"sim://default?log={log}"
    ok("--port", port, "status")
    sent = len(log.read_text().splitlines())
    refused("--port", port, "goto", "--quat", "0,0,0,0", words="zero quaternion")
    refused("--port", port, "goto", "--quat", "nan,0,0,1", words="not a number")
    refused("--port", port, "goto", "--euler", "1,2", words="needs 3")
    refused("--port", port, "goto", "--euler", "1,2,3", "--order", "XXY", words="adjacent")
    refused("--port", port, "goto", "--path", "fast", "--euler", "1,2,3", words="fast")
    refused("--port", port, "goto", words="exactly one of")
    refused("--port", port, "goto", "--joints", "0,0,100", words="roll")
    refused("--port", port, "goto", "--euler", "0,150,0", words="tilt")
    refused("--port", port, "goto", "--euler", "0,0,0", "--speed", "-3", words="positive")
    refused("--port", port, "jog", "sideways", "10", words="unknown axis")
    refused("--port", port, "jog", "pan", "190", words="at most 180°")
    refused("--port", port, "goto", "--joints", "1,2,3", "--path", "orientation",
              words="--path is for orientation targets")
    refused("--port", port, "goto", "--joints", "10,0,0", "--speed", "1e-300",
              words="more than a day")
    refused("--port", port, "scan", "--ids", "3-1", words="runs backwards")
    refused("--port", "", "status", words="must not be empty")
    refused("--port", port, "frobnicate", words="No such command")
    frames = [json.loads(line) for line in log.read_text().splitlines()[sent:]]
    # Opening reads the servos; no instruction that writes (Write, Sync Write) was sent.
    writes = [f for f in frames if f["dir"] == "tx" and f["hex"].split()[7] in ("03", "83")]
    assert writes == []


def test_config_and_port_errors(tmp_path: Path) -> None:
    refused("--config", str(tmp_path / "missing.toml"), "status", words="missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text((ROOT / "configs" / "sim-xm430-w350.toml").read_text().replace(
        "max_deg = 120.0", "max_deg = -200.0", 1))
    refused("--config", str(broken), "status", words="axes[1]")
    refused("--port", "/dev/ttyGIMBALCTL-NONE", "status", words="/dev/ttyGIMBALCTL-NONE")


def test_verbose_shows_the_traceback(tmp_path: Path) -> None:
    done = cli("-v", "--config", str(tmp_path / "none.toml"), "status")
    assert done.returncode == 2 and "Traceback" in done.stderr


def test_scan_and_doctor() -> None:
    found = as_json("scan", "--ids", "0-5")
    assert [(f["servo_id"], f["model"], f["baudrate"]) for f in found] == [
        (i, "XM430-W350", 1_000_000) for i in (1, 2, 3)]
    checks = as_json("doctor")
    assert checks and all(c["status"] == "ok" for c in checks)


def test_doctor_finds_a_baud_mismatch(tmp_path: Path) -> None:
    port = "sim://slowtilt?servos=1:XM430-W350,2:XM430-W350@57600,3:XM430-W350"
    done = cli("--port", port, "doctor")
    assert done.returncode == 3
    assert "servo 2 (tilt) answers at 57600 baud" in done.stdout


def test_config_check_explains_every_example() -> None:
    for path in sorted((ROOT / "configs").glob("*.toml")):
        info = as_json("config", "check", str(path))
        letters = "".join(a["axis"] for a in info["axes"])
        head = len(info["axes"]) == 2  # a pan-tilt head: its free roll about x ends it
        assert info["sequence"] == (letters + "x" * head).upper(), path.name
        assert head == path.name.startswith("pan-tilt-")
    text = ok("config", "check", str(ROOT / "configs" / "sim-xm430-w350.toml"))
    assert "ok" in text and "tilt is at ±90°" in text


def test_run_keyframes(tmp_path: Path) -> None:
    script = tmp_path / "move.toml"
    script.write_text('[[keyframe]]\neuler = [0, 0, 0]\n'
                      '[[keyframe]]\neuler = [30, 10, 0]\ntime = 0.5\n'
                      '[[keyframe]]\njoints = [-20, 0, 0]\ntime = 0.5\ndwell = 0.2\n')
    out = as_json("run", str(script))
    assert out["planned"]["duration_s"] >= 1.2
    assert joints_deg()["pan"] == pytest.approx(-20, abs=0.5)
    script.write_text('[[keyframe]]\neuler = [0, 0]\n')
    refused("run", str(script), words="keyframe[0].euler")


def test_sim_status_and_reset() -> None:
    ok("goto", "--joints", "25,0,0")
    status = json.loads(ok("sim", "status", "--json"))
    assert len(status["servos"]) == 3
    ok("sim", "reset")  # a power-cycle: the horn stays where it stood
    assert joints_deg()["pan"] == pytest.approx(25, abs=0.2)
    ok("sim", "reset", "--forget")  # a new bus, at the middle
    assert joints_deg()["pan"] == pytest.approx(0, abs=0.1)
    refused("--port", "/dev/null", "sim", "status", words="not the simulator")


def test_calibrate_zero_here_writes_the_config(tmp_path: Path) -> None:
    ok("goto", "--joints", "10,0,0")
    out = tmp_path / "calibrated.toml"
    ok("calibrate", "--zero-here", "--output", str(out))
    assert joints_deg()["pan"] == pytest.approx(10, abs=0.5)
    calibrated = as_json("--config", str(out), "status")
    assert calibrated["joints_deg"]["pan"] == pytest.approx(0, abs=0.1)
    pan = as_json("config", "check", str(out))["axes"][0]
    # -180..180 moved by 10°, kept within the servo's one turn: -180..170.
    assert (pan["min_deg"], pan["max_deg"], pan["multi_turn"]) == (
        pytest.approx(-180, abs=0.6), pytest.approx(170, abs=0.6), False)


def test_analyze_shows_the_trap_and_the_fix() -> None:
    report = as_json("analyze", "--region", "pan=any, tilt=-30..90, roll=-20..20")
    ranking = [entry["sequence"] for entry in report["ranking"]]
    assert ranking[0] == "ZXY" and "ZYX" in ranking[1:]
    text = ok("analyze", "--region", "pan=any, tilt=-30..90, roll=-20..20")
    assert "ZXY" in text and "straight down" in text


def test_ctrl_c_stops_the_move_and_exits_130() -> None:
    proc = subprocess.Popen(cli_runner.command("goto", "--joints", "170,0,0", "--speed", "30"),
                            stderr=subprocess.PIPE, text=True)
    time.sleep(2.0)  # well into a move of several seconds
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "stopped" in err
    pan = joints_deg()["pan"]
    assert 5 < pan < 150  # stopped on the way, not at the goal


class Terminal:
    """gimbalctl running with a pty as its terminal: type keys, read the screen."""

    def __init__(self, *args: str) -> None:
        self.pid, self.fd = pty.fork()
        if self.pid == 0:  # the child
            os.execv(sys.executable, cli_runner.command(*args))
        self.output = b""

    def read_until(self, text: bytes, timeout: float = 20.0) -> None:
        """Read the screen until ``text`` has appeared (fail after ``timeout``)."""
        end = time.monotonic() + timeout
        while text not in self.output:
            assert time.monotonic() < end, f"no {text!r} in ...{self.output[-300:]!r}"
            ready, _, _ = select.select([self.fd], [], [], 0.05)
            if ready:
                try:
                    self.output += os.read(self.fd, 4096)
                except OSError:
                    break

    def type(self, keys: bytes) -> None:
        os.write(self.fd, keys)

    def answer(self, answers: dict[bytes, bytes]) -> None:
        """Type each answer once its prompt is on the screen, in order; then the program
        must end with exit code 0."""
        try:
            for prompt, keys in answers.items():
                self.read_until(prompt)
                self.type(keys)
        finally:
            code = self.exit_code()
        assert code == 0, self.output.decode(errors="replace")

    def exit_code(self, timeout: float = 30.0) -> int:
        """Wait for the program to end (killing it after ``timeout``); its exit code."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                break
            ready, _, _ = select.select([self.fd], [], [], 0.05)
            if ready:
                with contextlib.suppress(OSError):
                    self.output += os.read(self.fd, 4096)
        else:
            os.kill(self.pid, signal.SIGKILL)
            _, status = os.waitpid(self.pid, 0)
        os.close(self.fd)
        return os.waitstatus_to_exitcode(status)


def pan_left_twice_interactively(*options: str) -> None:
    """The interactive jog through a pty: step 5°, pan left twice, quit (exit 0)."""
    term = Terminal(*options, "jog")
    try:
        term.read_until(b"q quit")
        term.type(b"3\x1b[D\x1b[D")
        term.read_until(b"pan   10.")
        term.type(b"q")
    finally:
        code = term.exit_code()
    assert code == 0, term.output.decode(errors="replace")


def test_interactive_jog_through_a_pty() -> None:
    pan_left_twice_interactively()
    assert joints_deg()["pan"] == pytest.approx(10, abs=0.6)


def test_interactive_calibrate_through_a_pty(tmp_path: Path) -> None:
    out = tmp_path / "calibrated.toml"
    term = Terminal("calibrate", "--output", str(out))
    right, left, enter = b"\x1b[C", b"\x1b[D", b"\r"
    answers = {
        # pan: zero 10° from where it is now; limits at -10° and +30° where it is now,
        # which are -20° and +20° from the new zero
        b"pan: jog to its mechanical zero": b"3" + right * 2 + enter,
        b"pan: jog to its lower limit": b"3" + left * 4 + enter,
        b"pan: jog to its upper limit": b"3" + right * 8 + enter,
        b"tilt: jog to its mechanical zero": enter,
        b"tilt: jog to its lower limit": left * 2 + enter,
        b"tilt: jog to its upper limit": right * 4 + enter,
        b"roll: jog to its mechanical zero": enter,
        b"roll: jog to its lower limit": left + enter,
        b"roll: jog to its upper limit": right * 2 + enter,
    }
    term.answer(answers)
    info = as_json("config", "check", str(out))
    pan, tilt, roll = info["axes"]
    # Marks are where the servos settled: within the move tolerance (0.5°) of the keys.
    tick = 360 / 4096
    assert pan["zero_ticks"] == pytest.approx(2048 + 10 / tick, abs=0.5 / tick)
    assert (pan["min_deg"], pan["max_deg"]) == pytest.approx((-20, 20), abs=1.0)
    assert (tilt["min_deg"], tilt["max_deg"]) == pytest.approx((-2, 2), abs=1.0)
    assert (roll["min_deg"], roll["max_deg"]) == pytest.approx((-1, 1), abs=1.0)
    assert as_json("--config", str(out), "status")["joints_deg"]["pan"] == pytest.approx(
        pan["max_deg"], abs=0.5)


def test_analyze_plot_is_a_png(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    image = tmp_path / "map.png"
    ok("analyze", "--plot", str(image))
    assert image.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_record_writes_telemetry(tmp_path: Path) -> None:
    log = tmp_path / "move.csv"
    ok("goto", "--joints", "30,0,0", "--record", str(log))
    rows = list(csv.DictReader(log.read_text().splitlines()))
    assert float(rows[-1]["goal_pan_deg"]) == pytest.approx(30, abs=1e-6)  # the target
    assert float(rows[-1]["measured_pan_deg"]) == pytest.approx(30, abs=0.5)  # got there
    assert len(rows) > 10


def test_status_reports_a_faulted_servo_and_moves_refuse() -> None:
    port = "sim://faulted?fault=2:overload@0"
    servos = as_json("--port", port, "status")["servos"]
    assert [s["hardware_errors"] for s in servos] == [[], ["overload"], []]
    done = cli("--port", port, "goto", "--euler=10,0,0")
    assert done.returncode == 3 and "servo 2 (tilt) hardware error: overload" in done.stderr


def test_status_watch_refreshes_until_ctrl_c() -> None:
    proc = subprocess.Popen(cli_runner.command("status", "--watch", "--json"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(2.5)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 130
    assert out.count('"quaternion"') >= 2  # it refreshed
