"""The Gimbal on the simulated bus, in stepped simulated time.

Each test opens its own ``sim://`` bus with ``clock=manual``: the control loop's
sleeps and the wire's byte times advance the simulated clock instantly, so a
ten-second move runs in a fraction of a second and every run is the same.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from firmware_sim import state
from firmware_sim.clock import ManualClock
from gimbalctl import (
    BusTimeoutError,
    GimbalConfig,
    MoveTimeoutError,
    Quaternion,
    ServoFaultError,
    UnreachableError,
    default_config,
)
from gimbalctl.gimbal import Gimbal
from gimbalctl.motion.keyframes import Keyframe
from gimbalctl.orientation.targets import HOME, Euler, JointAngles, LookAt, Rate, Turn

R = math.radians
_names = itertools.count()


def open_sim(options: str = "", config: GimbalConfig | None = None) -> tuple[Gimbal, str]:
    """A Gimbal on a fresh simulated bus in manual time; returns it and the bus name."""
    name = f"gimbal{next(_names)}"
    cfg = (config or default_config()).with_port(
        f"sim://{name}?state=none&clock=manual{'&' + options if options else ''}")
    gimbal = Gimbal.open(cfg)  # the port's stepped clock drives the loop
    return gimbal, name


@pytest.fixture
def gimbal() -> Iterator[Gimbal]:
    g, _ = open_sim()
    yield g
    g.close()


def sync_writes(log: Path) -> list[dict[str, object]]:
    """Host frames of the bus log that are Protocol 2.0 Sync Writes (instruction 0x83)."""
    frames = [json.loads(line) for line in log.read_text().splitlines()]
    return [f for f in frames if f["dir"] == "tx"
            and str(f["hex"]).split()[7:8] == ["83"]]


def test_open_reads_positions_and_moves_nothing(gimbal: Gimbal) -> None:
    assert gimbal.joints == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)
    assert gimbal.orientation.same_rotation(Quaternion.identity(), 1e-3)


def test_goto_euler_reaches_the_target(gimbal: Gimbal) -> None:
    plan = gimbal.goto(Euler((30, -20, 10), degrees=True))
    target = Quaternion.from_euler("ZYX", (30, -20, 10), degrees=True)
    assert plan.duration > 0 and all(r <= R(180) + 1e-9 for r in plan.peak_rates)
    assert gimbal.model.forward(plan.final).angle_to(target) <= 1e-9
    assert gimbal.orientation.angle_to(target) <= R(0.5) * 2
    stats = gimbal.status().loop
    assert stats.p50 == pytest.approx(0.01, rel=0.05) and stats.cycles > 10


def test_every_target_kind(gimbal: Gimbal) -> None:
    gimbal.goto(JointAngles((10, 20, -5), degrees=True))
    assert [math.degrees(a) for a in gimbal.joints] == pytest.approx([10, 20, -5], abs=0.5)
    gimbal.goto(Quaternion.from_axis_angle((0, 0, 1), R(-45)))
    assert gimbal.orientation.angle_to(Quaternion.from_axis_angle((0, 0, 1), R(-45))) < R(1)
    gimbal.goto(HOME)
    assert gimbal.joints == pytest.approx((0.0, 0.0, 0.0), abs=R(0.5))


def test_jog_turns_about_the_camera_or_the_base_axis(gimbal: Gimbal) -> None:
    gimbal.goto(Euler((0, 30, 0), degrees=True))
    before = gimbal.model.forward(gimbal.bus.read_joints())
    gimbal.goto(Turn(R(20), "pan", frame="camera"))
    expected = before * Quaternion.from_axis_angle((0, 0, 1), R(20))
    assert gimbal.orientation.angle_to(expected) < R(1)
    before = gimbal.orientation
    gimbal.goto(Turn(R(20), "pan", frame="base"))
    expected = Quaternion.from_axis_angle((0, 0, 1), R(20)) * before
    assert gimbal.orientation.angle_to(expected) < R(1)
    with pytest.raises(ValueError, match="frame"):
        gimbal.goto(Turn(R(5), "pan", frame="world"))


def test_look_at_points_the_optical_axis_with_a_level_horizon(gimbal: Gimbal) -> None:
    point = (2.0, 1.0, -1.0)
    gimbal.goto(LookAt(point))
    forward = gimbal.orientation.rotate((1, 0, 0))
    n = math.hypot(*point)
    assert math.degrees(math.acos(sum(f * p / n for f, p in zip(forward, point,
                                                                strict=True)))) < 1.0
    assert abs(gimbal.orientation.rotate((0, 1, 0))[2]) < R(1)  # camera's left is level


def test_move_through_the_lock_is_continuous_and_within_limits(tmp_path: Path) -> None:
    """Tilting from 60° to 119° passes straight through gimbal lock."""
    g, _ = open_sim()
    try:
        g.goto(JointAngles((20, 60, 10), degrees=True))
        log = tmp_path / "move.csv"
        recording = g.record(log)
        target = g.model.forward((R(20), R(119), R(10)))
        plan = g.goto(target, path="orientation")
        recording.stop()
    finally:
        g.close()
    rows = list(csv.DictReader(log.open()))
    goals = [[float(r[f"goal_{k}_deg"]) for k in ("pan", "tilt", "roll")] for r in rows]
    times = [float(r["t_s"]) for r in rows]
    for (t0, a), (t1, b) in itertools.pairwise(zip(times, goals, strict=True)):
        for j in range(3):
            assert abs(b[j] - a[j]) / (t1 - t0) <= 180.0 * 1.01  # every joint within its speed
    assert max(abs(g2[0] - 20) for g2 in goals) < 1.0  # pan never swings (a 180° flip)
    assert g.model.forward(plan.final).angle_to(target) <= 1e-9
    assert goals[-1] == pytest.approx([20, 119, 10], abs=1e-6)
    assert max(float(r["orientation_error_deg"]) for r in rows) < 5.0


def test_unreachable_target_sends_no_goal(tmp_path: Path) -> None:
    log = tmp_path / "bus.jsonl"
    g, _ = open_sim(f"log={log}")
    try:
        before = len(sync_writes(log))
        with pytest.raises(UnreachableError, match="tilt"):
            g.goto(Euler((0, 150, 0), degrees=True))
        with pytest.raises(UnreachableError, match="roll"):
            g.goto(JointAngles((0, 0, 120), degrees=True))
        assert len(sync_writes(log)) == before
    finally:
        g.close()


def test_overload_mid_move_stops_and_names_the_servo() -> None:
    g, name = open_sim("fault=2:overload@0.25")
    try:
        with pytest.raises(ServoFaultError) as info:
            g.goto(JointAngles((90, 60, 30), degrees=True))
        err = info.value
        assert err.servo_id == 2 and err.axis == "tilt" and "overload" in err.bits
        link = state.open_link(name)
        link.clock.advance(2.0)  # let everything come to rest
        link.settle()
        pan, roll = link.bus.servo(1), link.bus.servo(3)
        assert pan is not None and roll is not None
        # The other axes were braked where they were, not driven on to the goal.
        assert abs(pan.read_item("Goal_Position") - 2048) < 1024  # short of 90° (3072)
        assert abs(roll.read_item("Goal_Position") - 2048) < 341  # short of 30°
    finally:
        g.close()


def test_lost_servo_mid_move_names_servo_and_axis() -> None:
    g, name = open_sim("vanish=3@0.2-9")
    try:
        with pytest.raises(BusTimeoutError) as info:
            g.goto(JointAngles((60, 0, 40), degrees=True))
        assert info.value.servo_id == 3 and info.value.axis == "roll"
        pan = state.open_link(name).bus.servo(1)
        assert pan is not None
        # The servos still there were stopped on the way, not sent on to 60°.
        assert pan.read_item("Goal_Position") < 2048 + round(50 / (360 / 4096))
    finally:
        g.close()


class InterruptingClock(ManualClock):
    """A manual clock whose n-th sleep raises KeyboardInterrupt, like Ctrl-C."""

    def __init__(self, inner: ManualClock, after: int) -> None:
        super().__init__()
        self.inner, self.left = inner, after

    def monotonic(self) -> float:
        return self.inner.monotonic()

    def sleep(self, dt: float) -> None:
        self.left -= 1
        if self.left == 0:
            raise KeyboardInterrupt
        self.inner.sleep(dt)


def test_ctrl_c_decelerates_to_a_stop_then_raises(tmp_path: Path) -> None:
    g, _ = open_sim()
    try:
        g.clock = InterruptingClock(g.clock, after=30)  # type: ignore[arg-type]
        log = tmp_path / "stop.jsonl"
        recording = g.record(log)
        with pytest.raises(KeyboardInterrupt):
            g.goto(JointAngles((170, 0, 0), degrees=True))
        recording.stop()
    finally:
        g.close()
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    pans = [r["goal_pan_deg"] for r in rows]
    # Goal rates over the measured time between writes (cycles need not be evenly spaced).
    rates = [(b["goal_pan_deg"] - a["goal_pan_deg"]) / (b["t_s"] - a["t_s"])
             for a, b in itertools.pairwise(rows) if b["t_s"] > a["t_s"]]
    assert pans[-1] < 150  # stopped well short of the goal
    assert abs(rates[-1]) <= 720 * 0.01 * 1.05  # came to rest: the last cycle's braking
    peak = max(rates)
    after_peak = rates[rates.index(peak):]
    assert all(b <= a + 1e-6 for a, b in itertools.pairwise(after_peak))  # braking, no jump
    assert max(rates) <= 180 * 1.001
    # Deceleration within 720°/s² (rates are averages over a cycle: a cycle's margin).
    times = [b["t_s"] for a, b in itertools.pairwise(rows) if b["t_s"] > a["t_s"]]
    decel = [(a - b) / max(tb - ta, 0.01) for (a, b), (ta, tb)
             in zip(itertools.pairwise(rates), itertools.pairwise(times), strict=True)]
    assert max(decel) <= 720 * 1.05


def test_rate_jog_lapses_on_its_own(gimbal: Gimbal) -> None:
    gimbal.follow(Rate((0.0, 0.0, R(45)), timeout=0.5))
    gimbal.step(2.0)
    pan = math.degrees(gimbal.joints[0])
    # 0.5 s at up to 45°/s, then braking: it turned, but stopped far short of 90°.
    assert 10 < pan < 30
    gimbal.step(1.0)
    assert math.degrees(gimbal.joints[0]) == pytest.approx(pan, abs=0.3)


def test_keyframes_play_through_every_orientation(gimbal: Gimbal) -> None:
    frames = [Keyframe(Quaternion.from_euler("ZYX", e, degrees=True), time=1.0)
              for e in [(0, 0, 0), (40, 20, 0), (80, -10, 10), (20, 30, 0)]]
    plan = gimbal.play(frames)
    assert plan.duration >= 3.0
    assert gimbal.orientation.angle_to(frames[-1].orientation) < R(1)


def test_no_wait_hands_the_move_to_the_servos() -> None:
    g, name = open_sim()
    try:
        g.goto(JointAngles((45, -30, 0), degrees=True), wait=False)
        link = state.open_link(name)
        link.clock.advance(3.0)
        joints = g.bus.read_joints()
        assert [math.degrees(a) for a in joints] == pytest.approx([45, -30, 0], abs=0.3)
    finally:
        g.close()


def test_move_timeout_is_a_clear_error() -> None:
    base = default_config()
    config = replace(base, control=replace(base.control, tolerance_deg=0.001,
                                           move_timeout_s=0.5))
    g, _ = open_sim(config=config)
    try:
        with pytest.raises(MoveTimeoutError, match=r"did not reach its goal within 0\.5 s"):
            g.goto(JointAngles((10.03, 0, 0), degrees=True))
    finally:
        g.close()


def test_status_reports_everything(gimbal: Gimbal) -> None:
    gimbal.goto(JointAngles((0, 80, 0), degrees=True))
    status = gimbal.status()
    assert status.sequence == "ZYX"
    assert set(status.joints) == {"pan", "tilt", "roll"}
    assert math.degrees(status.lock_distance) == pytest.approx(10, abs=0.5)
    assert [s.servo_id for s in status.servos] == [1, 2, 3]
    assert all(s.torque_on for s in status.servos)
    assert status.bus.total.transactions > 0


def test_rate_jog_brakes_before_a_limit(tmp_path: Path) -> None:
    """Rolling at full speed towards the 90° roll limit: slow down in time, stop at it."""
    g, _ = open_sim()
    try:
        log = tmp_path / "roll.jsonl"
        recording = g.record(log)
        g.follow(Rate((R(180), 0.0, 0.0), timeout=5.0))
        g.step(2.0)
        recording.stop()
    finally:
        g.close()
    rolls = [json.loads(line)["goal_roll_deg"] for line in log.read_text().splitlines()]
    rates = [(b - a) / 0.01 for a, b in itertools.pairwise(rolls)]
    accels = [(b - a) / 0.01 for a, b in itertools.pairwise(rates)]
    assert max(rolls) <= 90.0 + 1e-9 and rolls[-1] == pytest.approx(90.0, abs=0.5)
    assert max(rates) > 150  # it did get going
    # It braked within the limit; the last cycle, landing exactly on 90°, may be a
    # fraction of a cycle's braking over.
    over = sorted(abs(a) for a in accels)
    assert over[-2] <= 720 * 1.01 and over[-1] <= 720 * 1.15


@pytest.mark.parametrize("kind", ["move", "setpoint"])
def test_a_pause_between_two_runs_of_the_loop_is_a_stall_not_a_leap(kind: str,
                                                                      tmp_path: Path) -> None:
    """The loop driven in chunks (as serve drives it) with a 0.3 s pause between two: the
    first goal after the pause is one usual cycle's travel from the last before it, as
    after any stall, so the servos are never left behind (no false following fault)."""
    g, _ = open_sim()
    log = tmp_path / "pause.jsonl"
    target = JointAngles((150, 0, 0), degrees=True)
    try:
        recording = g.record(log)
        if kind == "move":
            g.step(0.0)
            g.goto(target, wait=False)
        else:
            g.follow(target, timeout=10.0)
        g.step(0.2)
        g.clock.sleep(0.3)  # the thread that runs the loop is busy elsewhere
        g.step(1.5)
        recording.stop()
        pan = math.degrees(g.joints[0])
    finally:
        g.close()
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    gap = max(range(1, len(rows)), key=lambda n: rows[n]["t_s"] - rows[n - 1]["t_s"])
    assert rows[gap]["t_s"] - rows[gap - 1]["t_s"] >= 0.3
    step = abs(rows[gap]["goal_pan_deg"] - rows[gap - 1]["goal_pan_deg"])
    usual_travel = 180.0 / g.config.control.rate_hz  # at the pan's top speed, °
    assert 0.0 < step <= usual_travel * 1.05
    assert pan == pytest.approx(150.0, abs=0.5)


def test_a_port_in_simulated_time_lends_the_loop_its_clock() -> None:
    """sim://NAME?clock=manual: the control loop runs on the simulator's stepped clock, so
    a move takes simulated seconds, not wall time; on real time the loop keeps real time."""
    g, name = open_sim()
    try:
        assert g.clock is state.open_link(name).clock
        before = g.clock.monotonic()
        plan = g.goto(JointAngles((90, 0, 0), degrees=True))
        assert g.clock.monotonic() - before >= plan.duration  # the move's time passed on it
    finally:
        g.close()
    real = Gimbal.open(default_config().with_port("sim://realtime?state=none&timing=none"))
    try:
        assert type(real.clock).__name__ == "SystemClock"
    finally:
        real.close()


def test_goto_takes_a_target_or_a_plan_and_refuses_anything_else(gimbal: Gimbal) -> None:
    with pytest.raises(TypeError, match="a target or a plan, not tuple"):
        gimbal.goto((0.3, 0.0, 0.0))  # type: ignore[arg-type]
    assert gimbal.joints == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)  # nothing moved
    plan = gimbal.plan(HOME)
    assert gimbal.goto(plan) is plan  # a plan is carried out as it is


def test_a_keyframe_run_of_no_pass_is_refused_before_anything_moves(gimbal: Gimbal) -> None:
    keyframes = [Keyframe(Quaternion.from_euler("ZYX", (40, 0, 0), degrees=True), time=1.0)]
    with pytest.raises(ValueError, match="at least 1 pass, not 0"):
        gimbal.play(keyframes, loops=0)
    assert gimbal.joints == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)
