"""Motion under real timing: lossy and slow links, signals at chosen moments, moving starts.

These run on the wall clock (the simulator paces the wire and delays replies as
asked), so a retried reply really stalls the loop.  They assert physics with
margins — goal rates over the measured time, stopping distances, limits —
never elapsed times.
"""

from __future__ import annotations

import itertools
import json
import math
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from firmware_sim import state
from firmware_sim.bus import SimBus
from firmware_sim.clock import WallClock
from firmware_sim.link import Link
from firmware_sim.rig import default_rig
from firmware_sim.tcp import TcpServer
from gimbalctl import BusError, Quaternion, default_config
from gimbalctl.config.rig import config_to_toml
from gimbalctl.gimbal import Gimbal
from gimbalctl.orientation.targets import Euler, JointAngles, Rate
from tests.gimbalctl.test_gimbal import open_sim

R = math.radians
SPEED, ACCEL = 180.0, 720.0  # the built-in rig's limits, °/s and °/s²
TARGET = (120.0, 50.0, 30.0)


def rows_of(log: Path) -> list[dict[str, float]]:
    return [json.loads(line) for line in log.read_text().splitlines()]


def goal_rates(rows: list[dict[str, float]], k: str) -> list[float]:
    """Joint k's goal rate over the measured time between writes, °/s."""
    return [(b[f"goal_{k}_deg"] - a[f"goal_{k}_deg"]) / (b["t_s"] - a["t_s"])
            for a, b in itertools.pairwise(rows) if b["t_s"] > a["t_s"]]


@pytest.mark.parametrize("options", ["drop=0.05&seed=1", "drop=0.05&seed=2",
                                     "drop=0.05&seed=12", "drop=0.05&seed=13",
                                     "corrupt=0.05&seed=5", "delay_ms=16"])
def test_stalls_never_make_a_goal_jump(options: str, tmp_path: Path) -> None:
    """Retried replies stall the loop for ~100 ms; the goals stay within the joints'
    speed over the real time, no false following fault, and the move ends on target."""
    name = f"stall{abs(hash(options)) % 10_000}"
    gimbal = Gimbal.open(default_config().with_port(f"sim://{name}?state=none&{options}"))
    log = tmp_path / "move.jsonl"
    try:
        recording = gimbal.record(log)
        gimbal.goto(Euler(TARGET, degrees=True))
        recording.stop()
        joints = [math.degrees(v) for v in gimbal.joints]
    finally:
        gimbal.close()
    rows = rows_of(log)
    times = [r["t_s"] for r in rows]
    assert times == sorted(times)  # the goals' times never run backwards
    for k, target in zip(("pan", "tilt", "roll"), TARGET, strict=True):
        for a, b in itertools.pairwise(rows):  # t_s is rounded to the µs: allow that much
            turned, took = abs(b[f"goal_{k}_deg"] - a[f"goal_{k}_deg"]), b["t_s"] - a["t_s"]
            assert turned <= SPEED * 1.001 * (took + 1e-6), (a, b)
        assert max(r[f"goal_{k}_deg"] for r in rows) <= target + 1e-6  # never past the target
    assert joints == pytest.approx(TARGET, abs=0.5)


def test_a_move_started_while_moving_blends_within_the_acceleration_limit(
        tmp_path: Path) -> None:
    """goto 170° handed to the servos, 0.3 s later goto -100°: the new move starts from
    the servo's measured motion and slows down before turning back."""
    gimbal, name = open_sim()
    log = tmp_path / "reverse.jsonl"
    try:
        gimbal.goto(JointAngles((170, 0, 0), degrees=True), wait=False)
        state.open_link(name).clock.advance(0.3)
        moving = gimbal.bus.telemetry()[0]
        assert math.degrees(moving.velocity_rad_s) > 100  # it is well under way
        recording = gimbal.record(log)
        gimbal.goto(JointAngles((-100, 0, 0), degrees=True))
        recording.stop()
        pan = math.degrees(gimbal.joints[0])
    finally:
        gimbal.close()
    rows = rows_of(log)
    rates = [math.degrees(moving.velocity_rad_s), *goal_rates(rows, "pan")]
    times = [0.0, *(b["t_s"] for a, b in itertools.pairwise(rows) if b["t_s"] > a["t_s"])]
    accels = [(b - a) / max(tb - ta, 0.01) for (a, b), (ta, tb)
              in zip(itertools.pairwise(rates), itertools.pairwise(times), strict=True)]
    assert max(abs(a) for a in accels[1:]) <= ACCEL * 1.05
    assert max(r["goal_pan_deg"] for r in rows) < 170  # slowed and turned back, not at 170
    assert pan == pytest.approx(-100, abs=0.5)


def _pan_goal(log: Path) -> float:
    """The pan goal of the last whole row recorded so far (0 before the first)."""
    lines = log.read_text().split("\n")[:-1] if log.exists() else []
    return float(json.loads(lines[-1])["goal_pan_deg"]) if lines else 0.0


def _signalled(signum: int, options: str, tmp_path: Path,
               ) -> tuple[int, str, list[dict[str, float]], float]:
    """Run ``goto --euler=120,50,30`` on a slow simulated link; send ``signum`` once pan is
    at full speed (its goal past 30°, with 67° to go before it would slow down: the
    trigger is the move's own progress, not the wall clock, so a busy machine cannot make
    it come late); return the exit code, stderr, the telemetry and where pan came to
    rest.  The built-in gimbal waits 200 ms for a reply here, not 50: a reply 45 ms late is
    a slow link, and a busy machine must not turn it into a lost servo."""
    log = tmp_path / "move.jsonl"
    port = f"sim://slow?{options}"
    base = default_config()
    config = tmp_path / "patient.toml"
    config.write_text(config_to_toml(replace(base, bus=replace(base.bus, timeout_ms=200))))
    proc = subprocess.Popen([sys.executable, "-m", "gimbalctl", "--config", str(config),
                             "--port", port, "goto", "--euler=120,50,30", "--record", str(log)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while _pan_goal(log) < 30.0:
        assert time.monotonic() < deadline and proc.poll() is None, proc.stderr
        time.sleep(0.005)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    # Where it came to rest, read over a prompt link (the same bus, saved by name).
    status = subprocess.run([sys.executable, "-m", "gimbalctl", "--port", "sim://slow",
                             "status", "--json"], capture_output=True, text=True, check=True,
                            timeout=60)
    return proc.returncode, err, rows_of(log), json.loads(status.stdout)["joints_deg"]["pan"]


def _assert_braked_within_v2_over_2a(rows: list[dict[str, float]], pan: float) -> None:
    """From the fastest pan moved (when the signal came), it stopped within v²/2a plus a
    cycle of travel, short of the target, and stayed there."""
    rates = goal_rates(rows, "pan")
    # Where the slowing down to the end began: the last cycle at full speed.
    brake = max(i for i, r in enumerate(rates) if r >= 0.99 * max(rates))
    v = rates[brake]
    assert v > 0.9 * SPEED  # the signal came at full speed
    cycle = max(b["t_s"] - a["t_s"] for a, b in itertools.pairwise(rows))
    start = rows[brake]["goal_pan_deg"]
    # The speed the brake began from: a cycle's mean rate can be a hair under it while the
    # joint still accelerated to its top speed, which the commanded speed never exceeds.
    top = min(SPEED, v + ACCEL * cycle)
    assert rows[-1]["goal_pan_deg"] - start <= top * top / (2 * ACCEL) + top * cycle + 1e-6
    assert rows[-1]["goal_pan_deg"] < TARGET[0] - 1.0  # stopped on the way
    assert pan == pytest.approx(rows[-1]["goal_pan_deg"], abs=1.0)  # and the servo stayed there


@pytest.mark.parametrize("delay", [45, 16])
def test_ctrl_c_on_a_slow_link_brakes_and_exits_130(delay: int, tmp_path: Path) -> None:
    code, err, rows, pan = _signalled(signal.SIGINT, f"delay_ms={delay}", tmp_path)
    assert code == 130, err
    assert "stopped" in err
    _assert_braked_within_v2_over_2a(rows, pan)


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_sigterm_and_sighup_brake_and_exit_128_plus_the_signal(signum: int, code: int,
                                                               tmp_path: Path) -> None:
    got, err, rows, pan = _signalled(signum, "delay_ms=16", tmp_path)
    assert got == code, err
    assert signal.Signals(signum).name in err
    _assert_braked_within_v2_over_2a(rows, pan)


def test_a_background_loop_takes_setpoints_from_another_thread() -> None:
    """The way a long-running server drives it: the loop in its own thread, commands
    (follow, a rate, goto without waiting, stop) from this one, on the wall clock."""
    gimbal = Gimbal.open(default_config().with_port("sim://bg?state=none"))
    try:
        with gimbal.running():
            target = Quaternion.from_euler("ZYX", (40, 20, 0), degrees=True)
            for _ in range(30):
                gimbal.follow(target)
                time.sleep(0.05)
            assert gimbal.orientation.angle_to(target) < R(1.0)
            gimbal.goto(JointAngles((-20, 0, 0), degrees=True), wait=False)
            assert gimbal.moving
            gimbal.goto(JointAngles((-20, 0, 0), degrees=True))  # waited for, as it goes on
            assert math.degrees(gimbal.joints[0]) == pytest.approx(-20, abs=0.5)
            gimbal.follow(Rate((0.0, 0.0, R(30)), frame="base", timeout=0.2))
            time.sleep(1.0)  # lapsed after 0.2 s: braked and holding
            assert not gimbal.following and not gimbal.moving
            held = gimbal.joints
            time.sleep(0.2)
            assert gimbal.joints == pytest.approx(held, abs=R(0.1))
            assert -20 < math.degrees(held[0]) < 0  # turned a little, then stopped
            gimbal.stop()
            status = gimbal.status()
            assert status.loop.cycles > 50
    finally:
        gimbal.close()


def test_a_fault_in_the_background_loop_stops_it_and_is_raised() -> None:
    server = TcpServer(Link(SimBus(default_rig()), WallClock(), timing=False))
    server.start()
    try:
        gimbal = Gimbal.open(default_config().with_port(server.url))
        try:
            with gimbal.running() as loop:
                gimbal.follow(Euler((60, 0, 0), degrees=True))
                time.sleep(0.2)
                server.stop()  # the adapter is unplugged
                deadline = time.monotonic() + 10
                while loop.error is None and time.monotonic() < deadline:
                    time.sleep(0.01)
                assert isinstance(loop.error, BusError)
                with pytest.raises(BusError, match="lost port"):
                    gimbal.follow(Euler((0, 0, 0), degrees=True))
        finally:
            gimbal.close()
    finally:
        server.stop()


def test_any_error_in_the_background_loop_is_kept_raised_and_the_loop_runs_on() -> None:
    """Not only bus faults: an error of any kind in a cycle (here a recording hook's) is
    kept in the loop's ``error``, the next command raises it, and the loop goes on."""
    gimbal = Gimbal.open(default_config().with_port("sim://bg-any?state=none"))
    control = gimbal._drive.control

    def broken(*row: object) -> None:
        raise ZeroDivisionError("a hook's bug")

    try:
        with gimbal.running() as loop:
            control.on_cycle = broken
            deadline = time.monotonic() + 10
            while loop.error is None and time.monotonic() < deadline:
                time.sleep(0.01)
            control.on_cycle = None
            assert isinstance(loop.error, ZeroDivisionError) and loop.alive
            with pytest.raises(ZeroDivisionError, match="a hook's bug"):
                gimbal.follow(Euler((10, 0, 0), degrees=True))
            gimbal.goto(JointAngles((15, 0, 0), degrees=True))  # carried out: it runs on
            assert math.degrees(gimbal.joints[0]) == pytest.approx(15, abs=0.5)
    finally:
        gimbal.close()
