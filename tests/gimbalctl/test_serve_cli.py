"""``gimbalctl serve`` end to end: real subprocesses, the CLI going through a running serve.

Each test runs a serve on its own simulated bus (in the test's own state and
runtime directories), then the CLI as a user would, and checks output, exit
codes, signals and what the servos did.
"""

from __future__ import annotations

import contextlib
import csv
import itertools
import json
import os
import re
import select
import signal
import stat
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from .cli_runner import spawn
from .test_cli import Terminal, bad_input, gimbalctl, pan_left_twice_interactively

_names = itertools.count()


@dataclass
class Serve:
    process: subprocess.Popen[str]
    port: str
    ready: str

    def stop(self, signum: int = signal.SIGTERM) -> tuple[int, str]:
        """Send ``signum``; the exit code and what it said on stderr."""
        if self.process.poll() is None:
            self.process.send_signal(signum)
        _, err = self.process.communicate(timeout=60)
        return self.process.returncode, err


def start_serve(port: str, *args: str) -> Serve:
    process = subprocess.Popen([sys.executable, "-m", "gimbalctl", "--port", port, "serve",
                                *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    assert process.stdout is not None
    ready, _, _ = select.select([process.stdout], [], [], 60)
    if not ready:
        process.kill()
        pytest.fail("serve printed no ready line within 60 s")
    line = process.stdout.readline()
    if not line:
        _, err = process.communicate(timeout=30)
        pytest.fail(f"serve exited {process.returncode}: {err}")
    return Serve(process, port, line)


@pytest.fixture
def serve() -> Iterator[Serve]:
    running = start_serve(f"sim://cli{next(_names)}?timing=none")
    yield running
    running.stop()


def on(serve: Serve, *args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return gimbalctl("--port", serve.port, *args, check=check)


def status(serve: Serve) -> Any:
    return json.loads(on(serve, "status", "--json").stdout)


def test_ready_line_and_a_private_socket(serve: Serve, runtime_dir: Path) -> None:
    assert serve.ready.startswith(f"serving {serve.port} on {runtime_dir}/gimbalctl/")
    assert f"(pid {serve.process.pid}, its control loop pid " in serve.ready
    (sock,) = (runtime_dir / "gimbalctl").iterdir()
    assert stat.S_ISSOCK(sock.stat().st_mode)
    assert stat.S_IMODE(sock.stat().st_mode) == 0o600
    assert stat.S_IMODE(sock.parent.stat().st_mode) == 0o700
    assert str(sock) in serve.ready
    code, err = serve.stop()
    assert code == 0 and "the gimbal was stopped" in err
    assert not sock.exists()


def test_the_cli_goes_through_the_serve(serve: Serve) -> None:
    out = json.loads(on(serve, "goto", "--euler", "30,15,0", "--json").stdout)
    assert out["waited"] is True
    assert out["joints_deg"]["pan"] == pytest.approx(30.0, abs=0.6)
    record = status(serve)
    assert record["joints_deg"]["pan"] == pytest.approx(30.0, abs=0.6)
    assert [s["servo_id"] for s in record["servos"]] == [1, 2, 3]
    text = on(serve, "jog", "pan", "-10", "--frame", "base").stdout
    assert text.startswith("planned: ") and "\ndone: pan " in text
    assert status(serve)["joints_deg"]["pan"] == pytest.approx(20.0, abs=0.6)
    assert on(serve, "home").stdout.splitlines()[-1].startswith("done: pan 0.0")
    assert on(serve, "torque", "off").stdout == "torque off\n"
    assert [s["torque_on"] for s in status(serve)["servos"]] == [False] * 3
    assert on(serve, "torque", "on").stdout == "torque on\n"
    sent = on(serve, "goto", "--joints", "40,0,0", "--no-wait").stdout
    assert "sent:" in sent
    assert on(serve, "stop").stdout == "stopped\n"
    assert "orientation  q = [" in on(serve, "status").stdout


def test_bad_input_through_the_serve_reads_as_without_it(serve: Serve) -> None:
    bad_input("--port", serve.port, "goto", "--joints", "400,0,0",
              words="pan 400.0° is beyond its limit of 180.0°")
    bad_input("--port", serve.port, "goto", "--quat", "0,0,0,0", words="zero quaternion")
    bad_input("--port", serve.port, "jog", "pan", "500", words="at most 180°")
    assert status(serve)["joints_deg"] == {"pan": 0.0, "tilt": 0.0, "roll": 0.0}
    # The same sentence without a serve, on another simulated bus.
    direct = gimbalctl("--port", "sim://direct?timing=none", "goto", "--joints", "400,0,0",
                       check=False)
    assert direct.stderr == on(serve, "goto", "--joints", "400,0,0", check=False).stderr


@pytest.mark.parametrize("command", [("scan",), ("doctor",), ("servo", "dump", "1"),
                                     ("calibrate", "--output", "x.toml")])
def test_bus_commands_are_refused_naming_the_serve(serve: Serve, command: tuple[str, ...]
                                                   ) -> None:
    bad_input("--port", serve.port, *command,
              words=f"held by gimbalctl serve (pid {serve.process.pid})")


def test_a_second_serve_on_the_same_port_is_refused(serve: Serve) -> None:
    bad_input("--port", serve.port, "serve",
              words=f"already served by gimbalctl serve (pid {serve.process.pid})")


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 0), (signal.SIGINT, 130)])
def test_a_signal_brakes_then_exits(signum: int, code: int) -> None:
    running = start_serve(f"sim://sig{next(_names)}?timing=none")
    on(running, "goto", "--joints", "170,0,0", "--speed", "20", "--no-wait")  # 8.5 s
    time.sleep(1.0)
    exit_code, err = running.stop(signum)
    assert exit_code == code
    assert err.strip().endswith("the gimbal was stopped")
    # Braked where it was: short of the goal, and still.
    first = json.loads(on(running, "status", "--json").stdout)["joints_deg"]["pan"]
    time.sleep(0.3)
    second = json.loads(on(running, "status", "--json").stdout)["joints_deg"]["pan"]
    assert 2.0 < first < 120.0
    assert second == pytest.approx(first, abs=0.1)


def test_serve_killed_mid_move_the_next_command_recovers(runtime_dir: Path) -> None:
    port = f"sim://kill{next(_names)}?timing=none"
    running = start_serve(port)
    on(running, "goto", "--joints", "170,0,0", "--speed", "20", "--no-wait")
    time.sleep(0.5)
    running.process.kill()
    running.process.communicate(timeout=30)
    assert list((runtime_dir / "gimbalctl").iterdir())  # the socket is left behind
    # Commands now go to the bus directly; the stale socket is no serve.
    out = json.loads(gimbalctl("--port", port, "goto", "--joints", "-20,10,0",
                               "--json").stdout)
    assert out["joints_deg"]["pan"] == pytest.approx(-20.0, abs=0.6)
    # And a new serve takes the port over.
    again = start_serve(port)
    try:
        assert status(again)["joints_deg"]["pan"] == pytest.approx(-20.0, abs=0.6)
    finally:
        again.stop()


def test_watch_and_moves_share_the_serve(serve: Serve) -> None:
    watch = subprocess.Popen([sys.executable, "-m", "gimbalctl", "--port", serve.port,
                              "status", "--watch", "--json"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(1.0)
        out = json.loads(on(serve, "goto", "--joints", "0,25,0", "--json").stdout)
        assert out["joints_deg"]["tilt"] == pytest.approx(25.0, abs=0.6)
        time.sleep(1.0)
    finally:
        watch.send_signal(signal.SIGINT)
        stdout, _ = watch.communicate(timeout=30)
    assert watch.returncode == 130
    records = [json.loads(chunk) for chunk in stdout.replace("}\n{", "}\x00{").split("\x00")
               if chunk.strip()]
    tilts = [r["joints_deg"]["tilt"] for r in records]
    assert len(tilts) >= 3 and tilts[0] < 1.0 and tilts[-1] > 24.0


def test_http_on_loopback(tmp_path: Path) -> None:
    bad_input("serve", "--http", "localhost", words="is not HOST:PORT")
    running = start_serve(f"sim://http{next(_names)}?timing=none", "--http", "127.0.0.1:0")
    try:
        url = running.ready.split("http://", 1)[1].split(" ")[0].rstrip(",")
        with urllib.request.urlopen(f"http://{url}/api/status", timeout=30) as response:
            assert json.loads(response.read())["sequence"] == "ZYX"
    finally:
        running.stop()


def test_serve_without_its_extra_names_it() -> None:
    code = ("import sys; sys.modules['aiohttp'] = None; from gimbalctl.cli import main; "
            "main(['serve'])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=False, env={**os.environ})
    assert done.returncode == 2
    assert done.stderr.strip() == ("gimbalctl: error: serve needs aiohttp: install the serve "
                                   "extra, pip install 'gimbalctl[serve]'")


def test_follow_through_the_serve(serve: Serve) -> None:
    lines = "".join(json.dumps({"euler": [pan, 10, 0]}) + "\n" for pan in range(0, 31, 3))
    done = subprocess.run([sys.executable, "-m", "gimbalctl", "--port", serve.port, "follow",
                           "--timeout", "2"], input=lines, capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "followed 11 setpoints\n"
    assert status(serve)["joints_deg"]["pan"] == pytest.approx(30.0, abs=0.6)
    bad = subprocess.run([sys.executable, "-m", "gimbalctl", "--port", serve.port, "follow"],
                         input='{"euler": [1, 2]}\n', capture_output=True, text=True,
                         timeout=120, check=False)
    assert bad.returncode == 2 and "stdin line 1" in bad.stderr


def test_interactive_jog_through_the_serve(serve: Serve) -> None:
    pan_left_twice_interactively("--port", serve.port)
    assert status(serve)["joints_deg"]["pan"] == pytest.approx(10, abs=0.6)


def test_mavlink_from_the_config_table_in_mavlink_2(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    import socket

    from gimbalctl import default_config
    from gimbalctl.config.rig import config_to_toml

    monkeypatch.delenv("MAVLINK20", raising=False)  # MAVLink 2 whatever the environment says
    monkeypatch.setenv("MAVLINK_DIALECT", "minimal")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ground:
        ground.bind(("127.0.0.1", 0))
        ground.settimeout(20)
        port = ground.getsockname()[1]
        config = tmp_path / "rig.toml"
        config.write_text(config_to_toml(default_config()) + "\n[mavlink]\n"
                          f'connection = "udpout:127.0.0.1:{port}"\ncomponent_id = 171\n')
        process = subprocess.Popen([sys.executable, "-m", "gimbalctl", "--config", str(config),
                                    "--port", f"sim://mav{next(_names)}?timing=none", "serve"],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            assert process.stdout is not None
            ready = process.stdout.readline()
            assert f"mavlink udpout:127.0.0.1:{port} as system 1 component 171" in ready
            data, _ = ground.recvfrom(512)
            # The MAVLink 2 header: magic 0xFD, length, flags, sequence, system, component,
            # a 24-bit message id (HEARTBEAT is 0, its payload MAV_TYPE_GIMBAL = 26).
            assert data[0] == 0xFD
            assert (data[5], data[6]) == (1, 171)
            msgid = int.from_bytes(data[7:10], "little")
            while msgid != 0:
                data, _ = ground.recvfrom(512)
                msgid = int.from_bytes(data[7:10], "little")
            assert data[10 + 4] == 26
        finally:
            process.send_signal(signal.SIGTERM)
            process.communicate(timeout=60)
        assert process.returncode == 0


def test_run_through_the_serve(serve: Serve, tmp_path: Path) -> None:
    moves = tmp_path / "short.toml"
    moves.write_text("[[keyframe]]\nname = 'ahead'\neuler = [0, 0, 0]\n\n"
                     "[[keyframe]]\nname = 'left'\neuler = [30, 10, 0]\ntime = 0.8\n\n"
                     "[[keyframe]]\nname = 'right'\neuler = [-20, 0, 0]\nspeed_dps = 60\n")
    direct = gimbalctl("--port", "sim://run-direct?timing=none", "run", str(moves)).stdout
    served = on(serve, "run", str(moves)).stdout.splitlines()
    # Each keyframe named as the camera heads for it, as without a serve, and then
    # "played 3 keyframes: T s a pass".
    for line in ("pass 1/1: heading for left (2/3)", "pass 1/1: heading for right (3/3)"):
        assert line in served and line in direct
    assert served.index("pass 1/1: heading for left (2/3)") < served.index(
        "pass 1/1: heading for right (3/3)")
    assert served[-1] == direct.splitlines()[-1]
    out = json.loads(on(serve, "run", str(moves), "--json").stdout)
    assert out["waited"] is True
    assert out["joints_deg"]["pan"] == pytest.approx(-20.0, abs=0.6)
    assert status(serve)["joints_deg"]["pan"] == pytest.approx(-20.0, abs=0.6)



def test_ctrl_c_during_a_run_through_the_serve_stops_the_run(serve: Serve,
                                                             tmp_path: Path) -> None:
    moves = tmp_path / "long.toml"
    moves.write_text("[[keyframe]]\neuler = [0, 0, 0]\n\n"
                     "[[keyframe]]\nname = 'far left'\neuler = [150, 0, 0]\ntime = 8.0\n")
    run = subprocess.Popen([sys.executable, "-m", "gimbalctl", "--port", serve.port, "run",
                            str(moves)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)
    try:
        assert run.stdout is not None
        # Ctrl-C once the serve is well into the pass (already at the start: no approach).
        assert run.stdout.readline().strip() == "pass 1/1: heading for far left (2/2)"
        time.sleep(1.0)
    finally:
        run.send_signal(signal.SIGINT)
        _, err = run.communicate(timeout=30)
    assert run.returncode == 130, err
    first = status(serve)["joints_deg"]["pan"]
    time.sleep(0.5)
    assert status(serve)["joints_deg"]["pan"] == pytest.approx(first, abs=0.2)  # stopped
    assert 0.5 < first < 100.0  # partway, not on to the end


def test_record_through_the_serve_writes_the_move_and_ends_with_the_command(
        serve: Serve, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    on(serve, "goto", "--joints", "40,-10,0", "--record", "move.csv")
    record = tmp_path / "move.csv"  # relative to the command's directory, not the serve's
    rows = list(csv.DictReader(record.read_text().splitlines()))
    assert len(rows) > 10
    assert float(rows[0]["measured_pan_deg"]) < 5.0
    assert float(rows[-1]["measured_pan_deg"]) == pytest.approx(40.0, abs=0.6)
    assert float(rows[-1]["goal_tilt_deg"]) == pytest.approx(-10.0, abs=1e-3)
    size = record.stat().st_size
    time.sleep(0.5)  # the serve's loop goes on, but the recording ended with the command
    assert record.stat().st_size == size
    bad_input("--port", serve.port, "goto", "--joints", "0,0,0", "--record",
              str(tmp_path / "no" / "such" / "dir.csv"), words="cannot record to")
    # Only regular files: a device or a FIFO nobody reads would stop the serve's loop.
    os.mkfifo(tmp_path / "fifo")
    for path, why in (("/dev/full", "not a regular file"),
                      (str(tmp_path / "fifo"), "No such device or address")):
        bad_input("--port", serve.port, "goto", "--joints", "0,0,0", "--record", path,
                  words=f"cannot record to {path}: {why}")
    assert on(serve, "goto", "--joints", "5,0,0").returncode == 0  # the loop is still there


def test_goto_through_the_serve_shows_its_progress_on_a_terminal(serve: Serve) -> None:
    """As a local goto does: the bar fills while the serve carries the move out."""
    term = Terminal("--port", serve.port, "goto", "--joints", "90,0,0", "--speed", "90")
    try:
        term.read_until(b"done: pan 90.")
    finally:
        code = term.exit_code()
    shown = term.output.decode(errors="replace")
    assert code == 0, shown
    bars = re.findall(r"\] +(\d+)%", shown)
    assert len(bars) >= 3 and bars[-1] == "100", shown  # it moved on while it waited
    assert int(bars[0]) < 100


def test_a_stop_ends_a_follow_stream_and_its_later_setpoints_do_not_undo_it(
        serve: Serve) -> None:
    """follow through the serve, then `gimbalctl stop` from another terminal: the stream is
    over (follow exits 0 saying so), and the setpoints it still had do not move the camera."""
    follow = subprocess.Popen([sys.executable, "-m", "gimbalctl", "--port", serve.port,
                               "follow", "--timeout", "5"], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert follow.stdin is not None

    def send(pan: float) -> None:
        assert follow.stdin is not None
        follow.stdin.write(json.dumps({"euler": [pan, 0, 0]}) + "\n")
        follow.stdin.flush()

    try:
        send(20.0)
        deadline = time.monotonic() + 30
        while status(serve)["joints_deg"]["pan"] < 19.5:  # followed
            assert time.monotonic() < deadline and follow.poll() is None, follow.stderr
            time.sleep(0.05)
        on(serve, "stop")
        held = status(serve)["joints_deg"]["pan"]
        with contextlib.suppress(BrokenPipeError):  # follow ends at the first of them
            for _ in range(3):  # the stream goes on sending; the stop is not undone
                send(80.0)
                time.sleep(0.1)
    finally:
        out, err = follow.communicate(timeout=30)
    assert follow.returncode == 0, err
    assert out == "followed 1 setpoint; then a stop ended the stream\n"
    time.sleep(0.3)
    assert status(serve)["joints_deg"]["pan"] == pytest.approx(held, abs=0.2)
    # A new stream is followed again.
    again = subprocess.run([sys.executable, "-m", "gimbalctl", "--port", serve.port, "follow",
                            "--timeout", "1"], input=json.dumps({"euler": [40, 0, 0]}) + "\n",
                           capture_output=True, text=True, timeout=60, check=False)
    assert again.returncode == 0 and again.stdout == "followed 1 setpoint\n", again.stderr
    assert status(serve)["joints_deg"]["pan"] == pytest.approx(40.0, abs=0.6)


def test_a_plain_status_through_the_serve_takes_the_lean_path_and_says_the_same(
        serve: Serve, tmp_path: Path) -> None:
    on(serve, "goto", "--euler", "0,95,0")  # on the second branch: the status names it
    lean = {"text": on(serve, "status").stdout, "json": status(serve)}
    # -v is not a plain status: the full command line (click, RemoteGimbal) answers it.
    full = {"text": on(serve, "-v", "status").stdout,
            "json": json.loads(on(serve, "-v", "status", "--json").stdout)}
    assert lean["text"] == full["text"]
    assert "(joints' branch 0.00, 95.0" in lean["text"]
    assert lean["json"]["joints_deg"] == full["json"]["joints_deg"]
    assert lean["json"]["quaternion"] == pytest.approx(full["json"]["quaternion"], abs=1e-8)
    # The port from a config file, and from the environment, lead to the same serve.
    config = tmp_path / "rig.toml"
    from gimbalctl.config.source import builtin_text

    config.write_text(builtin_text().replace('port = "sim://default"',
                                             f'port = "{serve.port}"'))
    assert gimbalctl("--config", str(config), "status").stdout == lean["text"]
    assert spawn("status", env={"GIMBALCTL_PORT": serve.port}).stdout == lean["text"]
    # The lean path imports neither click nor the gimbal's classes.
    probe = ("import sys; from gimbalctl.cli import main; "
             f"main(['--port={serve.port}', 'status', '--json']); "
             "print(sorted(m for m in ('click', 'gimbalctl.gimbal', 'gimbalctl.config.rig', "
             "'dynamixel_sdk') if m in sys.modules), file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=60, check=True)
    assert done.stderr.strip() == "[]"
    assert json.loads(done.stdout)["joints_deg"] == lean["json"]["joints_deg"]


@pytest.mark.parametrize(("args", "plain"), [
    (["status"], ({}, False)),
    (["--port", "sim://a", "status", "--json"], ({"--port": "sim://a"}, True)),
    (["--config=rig.toml", "--port=sim://a", "status"],
     ({"--config": "rig.toml", "--port": "sim://a"}, False)),
    (["status", "--watch"], None),
    (["status", "--json", "--json"], None),
    (["-v", "status"], None),
    (["--port", "", "status"], None),  # the full path says it must not be empty
    (["--port"], None),
    (["goto", "status"], None),
    (["--port", "status"], None),  # "status" is the port's value: no command follows
])
def test_which_command_lines_the_lean_status_reads(args: list[str], plain: object) -> None:
    from gimbalctl.cli.lean import _plain_status

    assert _plain_status(args) == plain


NOBODY = 65534


def _sockets_dir(runtime_dir: Path) -> Path:
    folder = runtime_dir / "gimbalctl"
    folder.mkdir(mode=0o700, exist_ok=True)
    return folder


@pytest.mark.skipif(os.getuid() != 0, reason="making a directory another user's needs root")
def test_a_sockets_directory_that_is_not_yours_is_refused(runtime_dir: Path) -> None:
    port = "sim://theirs?timing=none"
    folder = _sockets_dir(runtime_dir)
    from gimbalctl.serve.locate import socket_path

    Path(socket_path(port)).touch()  # a socket file someone left to be found
    os.chown(folder, NOBODY, NOBODY)
    for args in (("status",), ("status", "--json"), ("goto", "--joints", "10,0,0"),
                 ("serve",)):
        bad_input("--port", port, *args, words=f"{folder} belongs to uid {NOBODY}, not to you")


def test_a_sockets_directory_open_to_others_is_refused(runtime_dir: Path) -> None:
    port = "sim://open?timing=none"
    folder = _sockets_dir(runtime_dir)
    from gimbalctl.serve.locate import socket_path

    Path(socket_path(port)).touch()
    folder.chmod(0o777)
    bad_input("--port", port, "status", words=f"{folder} is open to others (mode 0777")
    # Its own serve closes a directory of yours again (and may then be found).
    running = start_serve(port)
    try:
        assert stat.S_IMODE(folder.stat().st_mode) == 0o700
        assert "orientation  q = [" in on(running, "status").stdout
    finally:
        running.stop()


@pytest.mark.skipif(os.getuid() != 0, reason="answering as another user needs root")
def test_a_socket_answered_by_another_user_is_not_talked_to(runtime_dir: Path) -> None:
    """Whoever listens on a socket in your directory (here a process that dropped to
    nobody before listening: SO_PEERCRED reports that) is not your serve."""
    port = "sim://spoofed?timing=none"
    _sockets_dir(runtime_dir)
    from gimbalctl.serve.locate import socket_path

    listener = subprocess.Popen(
        [sys.executable, "-c", "import os, socket, sys, time; "
         "s = socket.socket(socket.AF_UNIX); s.bind(sys.argv[1]); "
         f"os.setuid({NOBODY}); s.listen(); print('ready', flush=True); time.sleep(60)",
         socket_path(port)], stdout=subprocess.PIPE, text=True)
    try:
        assert listener.stdout is not None and listener.stdout.readline() == "ready\n"
        for args in (("status",), ("status", "--json"), ("stop",)):
            bad_input("--port", port, *args,
                      words=f"is answered by uid {NOBODY} (pid {listener.pid}), not by you")
    finally:
        listener.kill()
        listener.wait()


def test_status_through_a_serve_fails_on_a_lost_servo_as_without_one() -> None:
    """Servo 2 goes silent 1 s after the serve opened its bus: a status through the serve
    exits 3 naming it, as a status without a serve does (it used to print the last rows
    read, and exit 0)."""
    direct = gimbalctl("--port", "sim://lost-direct?timing=none&vanish=2@0-1000", "status",
                       check=False)
    assert direct.returncode == 3 and "servo 2" in direct.stderr
    running = start_serve("sim://lost-served?timing=none&vanish=2@1-1000")
    try:
        deadline = time.monotonic() + 30
        while (through := on(running, "status", check=False)).returncode == 0:
            assert time.monotonic() < deadline, "the serve never noticed the lost servo"
            time.sleep(0.2)
        assert through.returncode == 3
        assert through.stdout == "" and "servo 2" in through.stderr
        assert len(through.stderr.strip().splitlines()) == 1
        assert on(running, "status", "--json", check=False).returncode == 3
    finally:
        running.stop()


def test_stabilise_switches_the_serves_stabiliser(serve: Serve) -> None:
    """On, it waits for the base's attitude (no feed yet); off, it is off; with no STATE,
    it says which; the status says the same."""
    assert json.loads(on(serve, "stabilise", "on", "--json").stdout) == {"stabilise": "waiting"}
    assert on(serve, "stabilise").stdout == "stabilise: waiting\n"
    assert on(serve, "stabilise", "off", "--yaw", "lock").stdout == "stabilise: off\n"
    assert json.loads(on(serve, "stabilise", "--json").stdout) == {"stabilise": "off"}
    refused = on(serve, "stabilise", "sideways", check=False)
    assert refused.returncode == 2 and "'sideways' is not one of 'on', 'off'" in refused.stderr


def test_stabilise_without_a_serve_says_to_start_one() -> None:
    port = f"sim://cli{next(_names)}?timing=none"
    done = gimbalctl("--port", port, "stabilise", "on", check=False)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"gimbalctl: error: stabilise acts on a running serve, which takes the base's "
        f"attitude: start gimbalctl --port {port} serve first"]
