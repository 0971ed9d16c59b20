"""Streamed setpoints and rate commands on the simulator, in stepped simulated time."""

from __future__ import annotations

import itertools
import json
import math
import random
import subprocess
import threading
from collections.abc import Callable, Iterator

import pytest

from gimbalctl import Quaternion
from gimbalctl.gimbal import Gimbal
from gimbalctl.orientation.targets import Euler, JointAngles, LookAt, Rate
from tests.gimbalctl.cli_runner import spawn
from tests.gimbalctl.test_gimbal import open_sim

R = math.radians
Path_ = Callable[[float], Quaternion]


@pytest.fixture
def rig() -> Iterator[Gimbal]:
    g, _ = open_sim()
    yield g
    g.close()


def stream(gimbal: Gimbal, path: Path_, omega: tuple[float, float, float] | None,
           seconds: float, hz: float = 20.0, settle: float = 1.0, jitter: float = 0.0,
           until: float = math.inf) -> tuple[float, float, float]:
    """Stream ``path(t)`` at ``hz`` (with ``omega`` as feed-forward) for ``seconds``, each
    interval off by up to ``jitter`` of itself (seeded), none sent after ``until``; the
    worst commanded and measured orientation errors after ``settle`` s, and the last."""
    t0 = gimbal.clock.monotonic()
    worst_commanded = worst_measured = 0.0
    due = 0.0
    error = math.inf
    intervals = random.Random(7)
    while (t := gimbal.clock.monotonic() - t0) < seconds:
        if t >= due - 1e-9 and t < until:
            gimbal.follow(path(t), omega, "base")
            due = t + (1.0 + intervals.uniform(-jitter, jitter)) / hz
        gimbal.step(0.01)
        t = gimbal.clock.monotonic() - t0
        target = path(t)
        commanded = gimbal.model.forward(gimbal.commanded.position)
        error = gimbal.orientation.angle_to(target)
        if t > settle:
            worst_commanded = max(worst_commanded, commanded.angle_to(target))
            worst_measured = max(worst_measured, error)
    return math.degrees(worst_commanded), math.degrees(worst_measured), math.degrees(error)


def pan_path(start: Quaternion, rate: float) -> Path_:
    return lambda t: Quaternion.from_axis_angle((0, 0, 1), rate * t) * start


@pytest.mark.parametrize("feed_forward", [True, False])
def test_a_target_turning_30_dps_far_from_the_lock_is_tracked_closely(
        feed_forward: bool) -> None:
    """With its angular velocity, or without it, read off the stream's last setpoints
    (their intervals off by up to 20 %): without that reading, the camera lagged a
    setpoint period behind (1.5° at 20 Hz)."""
    gimbal, _ = open_sim()
    try:
        start = Quaternion.from_euler("ZYX", (0, 30, 0), degrees=True)
        gimbal.goto(start)
        commanded, measured, _ = stream(gimbal, pan_path(start, R(30)),
                                        (0, 0, R(30)) if feed_forward else None, 4.0,
                                        jitter=0.0 if feed_forward else 0.2)
    finally:
        gimbal.close()
    assert commanded <= 0.05
    assert measured <= 0.5


@pytest.mark.parametrize("feed_forward", [True, False])
@pytest.mark.parametrize("distance", [1.0, 0.1])
def test_a_target_passing_next_to_the_lock_is_followed_and_caught_up(
        distance: float, feed_forward: bool) -> None:
    """A 30°/s target whose optical axis passes ``distance`` from straight down: the
    outer joints cannot keep up there, but the joints never flip or stick, and the camera
    is back on the target once it has moved on; the same without feed-forward (the
    turning read off the stream)."""
    gimbal, _ = open_sim()
    d = R(distance)
    axis = (math.sin(d), math.cos(d), 0.0)
    start = Quaternion.from_euler("ZYX", (0, 15, 0), degrees=True)
    path: Path_ = lambda t: Quaternion.from_axis_angle(axis, R(30) * t) * start  # noqa: E731
    try:
        gimbal.goto(start)
        omega = tuple(R(30) * a for a in axis) if feed_forward else None
        _, worst, last = stream(gimbal, path, omega, 3.4)  # type: ignore[arg-type]
        joints = gimbal.joints
    finally:
        gimbal.close()
    # The least error any controller could keep is 0.965° and 0.0964° (bench_track's
    # bound): tilt crosses the lock as the target passes it, with pan held across the
    # target's path, instead of lagging behind a half-turn swing (4.4× the bound when tilt
    # turned back first, 1.6× with pan held where it was).
    assert worst < {1.0: 1.3, 0.1: 0.5}[distance]
    assert last < 0.5
    assert gimbal.model.within_limits(joints)


def crossing(miss: float, speed: float, heading: float, roll: float = 0.0,
             before: float = 25.0) -> tuple[Path_, tuple[float, float, float], float]:
    """A target whose optical axis passes ``miss`` (deg) from straight down along a great
    circle, heading ``heading`` at ``speed`` (deg/s) with the camera rolled ``roll`` about
    it, from ``before`` degrees before the lock to 25° after: the path, its angular
    velocity, and how long it takes."""
    turn = Quaternion.from_axis_angle((0, 0, 1), R(heading))
    across = turn.rotate((0.0, 1.0, 0.0))
    mid = turn * Quaternion.from_axis_angle((1, 0, 0), R(miss)) * Quaternion.from_euler(
        "ZYX", (0, 90, roll), degrees=True)
    path: Path_ = lambda t: Quaternion.from_axis_angle(  # noqa: E731
        across, R(speed) * t - R(before)) * mid
    spin = (R(speed) * across[0], R(speed) * across[1], R(speed) * across[2])
    return path, spin, R(before + 25.0) / R(speed)


@pytest.mark.parametrize(("heading", "feed_forward"),
                         [(0.0, True), (135.0, True), (-100.0, True), (-100.0, False)])
def test_a_fast_target_passing_wide_of_the_lock_is_passed_with_pan_across_its_path(
        heading: float, feed_forward: bool) -> None:
    # 60°/s, 5° from straight down, heading any way: following it exactly needs pan at
    # about 60/sin 5° = 690°/s; no controller keeps nearer than about 5° (the miss) with
    # pan at 180°/s, and gimbalctl keeps about that (30° off with a fixed band of 5°;
    # without feed-forward, 28° before the turning was read off the stream).
    gimbal, _ = open_sim()
    path, spin, seconds = crossing(5.0, 60.0, heading, before=55.0)
    try:
        gimbal.goto(path(0.0))
        commanded, measured, _ = stream(gimbal, path, spin if feed_forward else None,
                                        seconds - R(30) / R(60), settle=0.5)  # tilt 65-115°
        joints = gimbal.joints
    finally:
        gimbal.close()
    assert commanded < 5.0 * 1.1
    assert measured < 5.0 * 1.1 + 0.4
    assert gimbal.model.within_limits(joints)


@pytest.mark.parametrize(("miss", "speed", "heading", "roll", "hz", "was", "back"), [
    (4.298, 8.64, -81.51, -61.21, 10.0, 21.4, 0.5),  # round on this branch: roll past its limit
    (2.481, 12.12, 170.94, 75.08, 50.0, 12.1, 0.5),
    # From the far branch: through, or round the back; still held 25° past the lock.
    (1.138, 6.62, 5.27, -96.56, 20.0, 178.4, 1.0),
])
def test_a_passage_whose_way_round_meets_a_limit_is_passed_through_the_lock(
        miss: float, speed: float, heading: float, roll: float, hz: float, was: float,
        back: float) -> None:
    """Slow passages with the camera rolled: swinging the pan round keeps the joints on
    their branch, but there the roll comes out past its limit (``was``: the error then, in
    degrees, the pan swung back the whole way).  Rolled out beforehand (as far as the
    target turns 60°, however slow), passing straight through the lock is found to cost
    no more than the miss, and taken, and kept while the usual way looks no better."""
    gimbal, _ = open_sim()
    path, spin, seconds = crossing(miss, speed, heading, roll, before=25.0 + 0.5 * speed)
    try:
        gimbal.goto(path(0.0))
        commanded, _, last = stream(gimbal, path, spin, seconds, hz=hz, settle=0.5)
        joints = gimbal.joints
    finally:
        gimbal.close()
    assert commanded < miss * 1.05 + 0.1 < was
    assert last < back
    assert gimbal.model.within_limits(joints)


@pytest.mark.parametrize("seed", range(3))
def test_a_target_dithering_next_to_the_lock_is_held_without_swinging_round(seed: int) -> None:
    """Setpoints 0.3° from the lock with 0.2° of noise each way, 50 a second, no rate: the
    noise is not read as a passage (two steps seldom agree), so the pan stays put, where
    a tracker chasing each setpoint's exact solution would swing it about."""
    gimbal, _ = open_sim()
    centre = Quaternion.from_euler("ZYX", (30, 89.7, 0), degrees=True)
    rng = random.Random(seed)
    pans, worst = [], 0.0
    try:
        gimbal.goto(centre)
        for _ in range(150):
            noise = tuple(rng.gauss(0.0, R(0.2)) for _ in range(3))
            gimbal.follow(Quaternion.from_axis_angle(noise, math.hypot(*noise)) * centre)
            gimbal.step(0.02)
            pans.append(math.degrees(gimbal.commanded.position[0]))
            worst = max(worst, gimbal.model.forward(gimbal.commanded.position).angle_to(centre))
    finally:
        gimbal.close()
    assert max(abs(p - 30.0) for p in pans) < 5.0
    assert math.degrees(worst) < 1.2


def test_a_setpoint_lapses_and_the_gimbal_holds() -> None:
    gimbal, _ = open_sim()
    try:
        gimbal.follow(Euler((0, 0, 0), degrees=True), (0.0, 0.0, R(40)), timeout=0.5)
        gimbal.step(0.4)
        assert gimbal.following
        gimbal.step(1.0)  # lapsed at 0.5 s: slowed to a stop
        assert not gimbal.following and not gimbal.moving
        held = gimbal.joints
        gimbal.step(0.5)
        assert gimbal.joints == pytest.approx(held, abs=R(0.05))
        assert 10 < math.degrees(held[0]) < 40  # it turned with the target, then stopped
    finally:
        gimbal.close()


def lock_passage(miss: float, speed: float) -> Path_:
    """The optical axis turning at ``speed`` (deg/s) from tilt 15° through ``miss`` (deg)
    of straight down."""
    axis = (math.sin(R(miss)), math.cos(R(miss)), 0.0)
    start = Quaternion.from_euler("ZYX", (0, 15, 0), degrees=True)
    return lambda t: Quaternion.from_axis_angle(axis, R(speed) * t) * start


def test_a_stepped_target_is_met_without_overshoot(rig: Gimbal) -> None:
    """Setpoints that jump and then hold (no rate given) are not read as a turning: the
    pan goes to the new target and no further."""
    pans = []
    for k in range(60):
        rig.follow(Euler((10.0 if k < 2 else 30.0, 20.0, 0.0), degrees=True))
        rig.step(0.05)
        pans.append(math.degrees(rig.commanded.position[0]))
    assert max(pans) <= 30.0 + 1e-6
    assert pans[-1] == pytest.approx(30.0, abs=1e-3)


def test_a_target_that_stops_is_overshot_by_at_most_a_setpoint_interval(rig: Gimbal) -> None:
    """30°/s at 20 Hz without a rate (read off the stream, predicted on), then the same
    setpoint again and again: the commanded pan goes past the last by no more than the
    turn of one interval (1.5°) and comes back to it."""
    start = Quaternion.from_euler("ZYX", (0, 30, 0), degrees=True)
    rig.goto(start)
    path = pan_path(start, R(30))
    t0 = rig.clock.monotonic()
    pans = []
    while (t := rig.clock.monotonic() - t0) < 3.0:
        rig.follow(path(min(t, 1.5)))
        rig.step(0.05)
        pans.append(math.degrees(rig.commanded.position[0]))
    assert 45.0 < max(pans) <= 45.0 + 1.5 + 0.3  # and the joints' own braking from it
    assert pans[-1] == pytest.approx(45.0, abs=0.01)


def test_a_stream_that_lapses_mid_passage_brakes_and_holds_within_the_limits() -> None:
    """A target passing 1° from the lock, no rate given, whose stream stops as it passes
    (the last setpoint lapsing 0.3 s later): the joints slow to a stop inside their limits
    and stay there."""
    gimbal, _ = open_sim()
    try:
        path = lock_passage(1.0, 30.0)
        gimbal.goto(path(0.0))
        t0 = gimbal.clock.monotonic()
        due = 0.0
        while (t := gimbal.clock.monotonic() - t0) < 2.6:  # the lock at about 2.5 s
            if t >= due - 1e-9:
                gimbal.follow(path(t), timeout=0.3)
                due = t + 0.05
            gimbal.step(0.01)
        assert gimbal.following
        speeds = []
        for _ in range(150):
            before = gimbal.commanded.position
            gimbal.step(0.01)
            speeds.append(max(abs(b - a) / 0.01 for a, b in zip(
                before, gimbal.commanded.position, strict=True)))
            assert gimbal.model.within_limits(gimbal.commanded.position)
        assert not gimbal.following and not gimbal.moving
        held = gimbal.joints
        gimbal.step(0.5)
        assert gimbal.joints == pytest.approx(held, abs=R(0.05))
        assert max(speeds) <= max(j.max_speed for j in gimbal.model.joints) + 1e-6
        assert speeds[-1] == 0.0
    finally:
        gimbal.close()


@pytest.mark.parametrize("link", ["drop=0.1&seed=3", "delay_ms=16&drop=0.05&seed=5"])
def test_a_passage_on_a_lossy_slow_link_is_still_passed_at_the_lock(link: str) -> None:
    """Answers lost or late on the wire: the commanded passage is the same as on a clean
    link (0.966° off at least, by the geometry), and the camera is back on the target."""
    gimbal, _ = open_sim(link)
    try:
        path = lock_passage(1.0, 30.0)
        gimbal.goto(path(0.0))
        commanded, _, last = stream(gimbal, path, None, 3.4)
        joints = gimbal.joints
    finally:
        gimbal.close()
    assert commanded < 0.966 * 1.25 + 0.02
    assert last < 0.5
    assert gimbal.model.within_limits(joints)


def test_every_kind_of_setpoint(rig: Gimbal) -> None:
    for target, wanted in [
            (Euler((30, 10, 0), degrees=True), Quaternion.from_euler("ZYX", (30, 10, 0),
                                                                      degrees=True)),
            (JointAngles((-20, 5, 5), degrees=True), rig.model.forward(
                (R(-20), R(5), R(5)))),
            (Quaternion.from_axis_angle((0, 0, 1), R(15)), Quaternion.from_axis_angle(
                (0, 0, 1), R(15)))]:
        rig.follow(target)
        rig.step(1.0)
        assert rig.orientation.angle_to(wanted) < R(0.5)
    rig.follow(LookAt((1.0, 1.0, 0.0)))
    rig.step(1.0)
    forward = rig.orientation.rotate((1, 0, 0))
    assert forward == pytest.approx((math.sqrt(0.5), math.sqrt(0.5), 0.0), abs=0.01)
    with pytest.raises(ValueError, match="frame"):
        rig.follow(Quaternion.identity(), (0, 0, 1), frame="world")


def test_an_unreachable_setpoint_holds_at_the_limit_and_comes_back(rig: Gimbal) -> None:
    rig.follow(JointAngles((0, 0, 85), degrees=True))
    rig.step(1.0)
    rig.follow(rig.model.forward((0.0, 0.0, R(85))) *
                  Quaternion.from_axis_angle((1, 0, 0), R(20)))  # roll 105°: beyond 90°
    rig.step(1.0)
    roll = math.degrees(rig.joints[2])
    assert 84 < roll <= 90.0 + 1e-6  # held at the last reachable target, within the limit
    rig.follow(Euler((10, 0, 40), degrees=True))  # reachable again
    rig.step(1.0)
    assert [math.degrees(v) for v in rig.joints] == pytest.approx([10, 0, 40], abs=0.5)


@pytest.mark.parametrize("tilt", [30.0, 10.0])
def test_rate_jog_turns_at_the_rate_without_drift(tilt: float) -> None:
    """20°/s about base z for 5 s at a tilt: the camera turns 100° about the vertical,
    joints 100/tilt/0, horizon level."""
    gimbal, _ = open_sim()
    try:
        gimbal.goto(JointAngles((0, tilt, 0), degrees=True))
        start = gimbal.orientation
        t0 = gimbal.clock.monotonic()
        while gimbal.clock.monotonic() - t0 < 5.0:
            gimbal.follow(Rate((0.0, 0.0, R(20)), frame="base", timeout=0.3))  # renewed
            gimbal.step(0.1)
        turned = gimbal.clock.monotonic() - t0
        ideal = Quaternion.from_axis_angle((0, 0, 1), R(20) * turned) * start
        error = math.degrees(gimbal.orientation.angle_to(ideal))
        left = gimbal.orientation.rotate((0, 1, 0))
        joints = [math.degrees(v) for v in gimbal.joints]
    finally:
        gimbal.close()
    assert error <= 0.5
    assert abs(math.degrees(math.asin(left[2]))) <= 0.2  # the horizon stays level
    assert joints[1] == pytest.approx(tilt, abs=0.2) and joints[2] == pytest.approx(0, abs=0.2)
    assert joints[0] == pytest.approx(20 * turned, abs=0.6)


def test_rate_jog_stops_at_a_limit_and_turns_back_at_once(rig: Gimbal) -> None:
    rig.follow(Rate((R(90), 0.0, 0.0), timeout=5.0))  # roll towards its 90° limit
    rig.step(2.0)
    assert math.degrees(rig.joints[2]) == pytest.approx(90, abs=0.5)
    rig.follow(Rate((-R(90), 0.0, 0.0), timeout=5.0))  # no wound-up reference to unwind
    rig.step(0.5)
    assert math.degrees(rig.joints[2]) < 80


@pytest.mark.parametrize("pan_rate", [-60.0, 60.0])
def test_a_pan_rate_stops_at_the_pan_limit_instead_of_going_round_the_back(
        rig: Gimbal, pan_rate: float) -> None:
    # Pan ±180°: past -180° the same orientation is at +180°, inside the limits, but the
    # turn asked for goes on the other way: the pan stops at its limit, and stays.
    edge = math.copysign(180.0, pan_rate)
    rig.goto(JointAngles((edge - math.copysign(15.0, pan_rate), 0, 0), degrees=True))
    pans = []
    for _ in range(20):
        rig.follow(Rate((0.0, 0.0, R(pan_rate)), frame="base", timeout=0.3))  # renewed
        rig.step(0.1)
        pans.append(math.degrees(rig.commanded.position[0]))
    assert all(abs(p) <= 180.0 + 1e-9 and p * edge > 0 for p in pans)
    assert pans[-1] == pytest.approx(edge, abs=0.5)
    assert math.degrees(rig.joints[0]) == pytest.approx(edge, abs=0.6)
    # Nothing wound up past the limit: turned the other way, it comes back at once.
    rig.follow(Rate((0.0, 0.0, -R(pan_rate)), frame="base", timeout=0.3))
    rig.step(0.2)
    assert abs(math.degrees(rig.commanded.position[0]) - edge) > 5.0


def test_a_target_just_past_the_pan_limit_is_waited_for_not_gone_round_to(rig: Gimbal) -> None:
    # Pan ±180°: a target turning from pan 165° to 190° (-170°) is met with pan at its
    # limit, 10° off at the end, not by a whole turn the other way (180° off on the way).
    start = Quaternion.from_euler("ZYX", (165, 30, 0), degrees=True)
    rig.goto(start)
    commanded, _, last = stream(rig, pan_path(start, R(10)), (0.0, 0.0, R(10)), 2.5,
                                settle=0.0)
    assert commanded < 11.0
    assert last < 11.5
    assert math.degrees(rig.commanded.position[0]) == pytest.approx(180.0, abs=0.5)


def test_run_for_interrupted_each_cycle_keeps_the_loops_schedule(rig: Gimbal) -> None:
    # The serve's way: a stretch of loop until work comes, the work (3 ms of it), again.
    # Each stretch runs a cycle at least, and the work between is no drift: 100 cycles
    # still take 100 periods (they took 130 when each stretch began the schedule anew).
    rig.follow(Rate((0.0, 0.0, R(10)), frame="base", timeout=5.0))
    work = threading.Event()
    work.set()  # always some: each stretch ends after its first cycle
    rig.step(0.05, work)
    cycles, t0 = rig.status().loop.cycles, rig.clock.monotonic()
    for _ in range(100):
        rig.step(0.05, work)
        rig.clock.sleep(0.003)
    elapsed = rig.clock.monotonic() - t0
    assert rig.status().loop.cycles - cycles == 100
    assert elapsed == pytest.approx(100 / rig.config.control.rate_hz, abs=0.02)


def follow_cli(lines: list[str], *args: str) -> subprocess.CompletedProcess[str]:
    return spawn("follow", *args, stdin="".join(line + "\n" for line in lines))


def test_follow_reads_json_lines_and_reports_with_json() -> None:
    done = follow_cli(['{"euler": [20, 10, 0]}', '{"quat": [1, 0, 0, 0.2]}',
                       '{"look_at": [1, 0.2, 0], "rate": [0, 0, 5]}'],
                      "--json", "--timeout", "1.5")
    assert done.returncode == 0, done.stderr
    status = [json.loads(line) for line in done.stdout.splitlines()]
    assert status and {"following", "quaternion", "joints_deg", "error_deg"} <= set(status[0])
    assert not status[-1]["following"]  # lapsed at the end
    pan = status[-1]["joints_deg"]["pan"]
    assert math.degrees(math.atan2(0.2, 1.0)) < pan < 25  # went on turning at 5°/s


def test_follow_refuses_a_bad_line_naming_it() -> None:
    done = follow_cli(['{"euler": [20, 10]}'])
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "stdin line 1: euler: needs 3 numbers" in lines[0]
    done = follow_cli(['{"euler": [0, 0, 0]}', "not json"])
    assert done.returncode == 2 and "stdin line 2: not JSON" in done.stderr


def test_replanning_every_cycle_moves_on_smoothly(rig: Gimbal) -> None:
    """A new plan every cycle starts from the joints' motion, not from rest: the camera
    gets there, with no joint over its acceleration limit on the way."""
    target = JointAngles((90, 20, 0), degrees=True)
    single = rig.plan(target).duration
    velocities = []
    t0 = rig.clock.monotonic()
    rig.step(0.0)  # the loop is run here: a move handed over goes to it
    while rig.clock.monotonic() - t0 < single + 1.0:
        rig.goto(target, wait=False)
        rig.step(0.01)
        velocities.append((rig.clock.monotonic(), rig.commanded.velocity[0]))
    assert [math.degrees(v) for v in rig.joints] == pytest.approx([90, 20, 0], abs=0.5)
    accels = [abs(b - a) / (tb - ta) for (ta, a), (tb, b) in itertools.pairwise(velocities)
              if tb > ta]
    assert max(accels) <= R(720) * 1.05


def test_a_setpoint_given_while_the_loop_engages_is_kept(rig: Gimbal) -> None:
    """A setpoint given from another thread while ``step`` switches torque on is kept:
    the loop's own engagement must not switch torque on a second time (which resets the
    controller) after the streaming thread has already done it and given its setpoint."""
    rig.torque(False)
    given = threading.Event()

    def setpoints() -> None:
        rig.follow(Euler((20, 10, 0), degrees=True), timeout=5.0)
        given.set()

    servos = rig._drive.servos  # what engages: torque on, the servos set to stream
    real_torque = servos.torque

    def torque(on: bool) -> None:  # the loop's switch waits until the other thread is done
        if threading.current_thread() is threading.main_thread():
            threading.Thread(target=setpoints).start()
            given.wait(timeout=1.0)
        real_torque(on)

    servos.torque = torque  # type: ignore[method-assign]
    rig.step(0.0)
    assert given.wait(timeout=5.0)
    assert rig.following
