"""A two-axis head at its keyhole: planned moves and streamed targets through and near it.

The keyhole of a pan-tilt head is the zenith and the nadir (tilt ±90°): the optical axis
lies along the pan's axis, and the pan is undefined there.  A head passing it must make no
flip: no joint faster than its limit (no jump), the pan held while the optical axis passes
the keyhole, a move slowed only as the limits need.  The errors counted are pointing
errors (the angle between the optical axes: the roll about it is not the head's to give).

The shipped heads differ at the zenith: the XL430 head tilts 20° past it (to -110°), so
it can follow a target over the top with the pan held; the STS3215 head stops at it
(-90°), so a target crossing the zenith is followed by swinging the pan round.  Planned
moves are checked on the planner's own samples (``Gimbal.plan``), streams on the
simulator in stepped time, every loop cycle.
"""

from __future__ import annotations

import itertools
import math
import random
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

import pytest

from gimbalctl import Quaternion, load_config
from gimbalctl.gimbal import Gimbal
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.motion.trajectory import rest_to_rest_time
from gimbalctl.orientation.quaternion import cross, dot
from gimbalctl.orientation.targets import Euler, JointAngles, LookAt
from tests.gimbalctl.test_gimbal import open_sim

R = math.radians
D = math.degrees
CONFIGS = Path(__file__).resolve().parents[2] / "configs"
XL430, STS3215 = CONFIGS / "pan-tilt-xl430.toml", CONFIGS / "pan-tilt-sts3215.toml"
X = (1.0, 0.0, 0.0)
Path_ = Callable[[float], Quaternion]


def apart(u: Sequence[float], v: Sequence[float]) -> float:
    """Degrees between two unit vectors (atan2: exact for small angles)."""
    c = cross(u, v)
    return D(math.atan2(math.sqrt(dot(c, c)), dot(u, v)))


def pointing_error(model: GimbalModel, joints: Sequence[float], target: Quaternion) -> float:
    """Degrees between the camera's optical axis at ``joints`` and the target's."""
    return apart(model.pointing(joints), target.rotate(X))


def head(config: Path) -> Gimbal:
    gimbal, _ = open_sim(config=load_config(config))
    return gimbal


# -- planned moves --------------------------------------------------------------------


BEHIND = {  # 75° up, behind: the target given three ways
    "euler": Euler((180.0, -75.0, 0.0), degrees=True),  # upright as seen from behind
    "look-at": LookAt((-math.cos(R(75.0)), 0.0, math.sin(R(75.0)))),
    "camera": Quaternion.from_euler("ZYX", (0.0, -105.0, 0.0), degrees=True),  # over the top
}


@pytest.mark.parametrize(("target", "path"), [
    ("euler", "auto"), ("look-at", "auto"), ("look-at", "orientation"),
    ("camera", "orientation"),
    pytest.param("euler", "orientation", marks=pytest.mark.xfail(strict=True, reason=(
        "planner: a head's orientation path follows the optical axis's great circle, so "
        "to a target upright behind it tilts over the top with the pan held (it turned "
        "the pan half a turn, 1.27 s), but it takes 0.71 s, not the tilt's 0.5 s: the "
        "half turn of roll it cannot give, carried by the free joint, is timed with it"))),
])
def test_a_planned_move_over_the_top_holds_the_pan_and_takes_the_tilts_time(
        target: str, path: str) -> None:
    """From 60° up ahead to 75° up behind, through the zenith: the XL430 head tilts over
    the top (to -105°; it goes to -110°) with the pan held, in the time the tilt alone
    needs, whatever the target's roll; no joint steps between the planner's samples by
    more than its speed allows."""
    with head(XL430) as gimbal:
        model = gimbal.model
        gimbal.goto(JointAngles((0.0, -60.0), degrees=True))
        plan = gimbal.plan(BEHIND[target], path=path)
        assert [D(a) for a in plan.final[:2]] == pytest.approx([0.0, -105.0], abs=1e-6)
        assert plan.duration <= rest_to_rest_time(R(45.0), model.joints[1]) * 1.02
        samples = [plan.sample(plan.duration * k / 400) for k in range(401)]
        assert max(abs(D(s[0])) for s in samples) < 0.01  # the pan held: no flip
        dt = plan.duration / 400
        for a, b in itertools.pairwise(samples):
            for j in range(2):
                assert abs(b[j] - a[j]) <= model.joints[j].max_speed * dt * 1.01
        behind = BEHIND["camera"]
        assert pointing_error(model, plan.final, behind) < 1e-6


SLOWED_IN_THE_BAND = pytest.mark.xfail(strict=True, reason=(
    "planner: inside the hold band (5° of the keyhole) a pure pan on the orientation path "
    "is timed 1.13-1.16x the pan's own time for a quarter turn (up to 1.6x for shorter "
    "pans, 2.5x at the band's very edge): its samples leave the exact solution, which "
    "turns the pan alone (three-axis rigs alike)"))


@pytest.mark.parametrize("distance", [10.0, pytest.param(4.0, marks=SLOWED_IN_THE_BAND),
                                      pytest.param(1.0, marks=SLOWED_IN_THE_BAND)])
def test_a_planned_pan_round_the_keyhole_is_slowed_only_as_the_limits_need(
        distance: float) -> None:
    """The optical axis circling the zenith ``distance``° from it (a quarter turn of pan
    on the orientation path): the pan alone turns, and the move takes the pan's own time
    (the tilt, and the free roll, stay)."""
    with head(XL430) as gimbal:
        model = gimbal.model
        gimbal.goto(JointAngles((0.0, distance - 90.0), degrees=True))
        target = model.forward((R(90.0), R(distance - 90.0)))
        plan = gimbal.plan(target, path="orientation")
        assert [D(a) for a in plan.final[:2]] == pytest.approx([90.0, distance - 90.0],
                                                                abs=1e-6)
        assert plan.duration <= rest_to_rest_time(R(90.0), model.joints[0]) * 1.1


# -- streamed targets -----------------------------------------------------------------


class Passage(NamedTuple):
    """What a stream through the keyhole left: every cycle's commanded joints and pointing
    error (after the settling time), the camera's pointing error at the end."""

    joints: list[tuple[float, float, float]]
    errors: list[float]
    last: float

    @property
    def worst(self) -> float:
        return max(self.errors)

    def pans(self) -> list[float]:
        return [D(j[0]) for j in self.joints]


def zenith_passage(miss: float, speed: float, heading: float, before: float,
                   after: float) -> tuple[Path_, tuple[float, float, float], float]:
    """The optical axis on a great circle passing ``miss``° from the zenith, heading
    ``heading`` (the pan of its start) at ``speed`` °/s, from ``before``° ahead of it to
    ``after``° past it: the path, its angular velocity and how long it takes."""
    turn = Quaternion.from_axis_angle((0, 0, 1), R(heading))
    across = turn.rotate((0.0, 1.0, 0.0))  # turning about it, up and over
    mid = turn * Quaternion.from_axis_angle((1, 0, 0), R(miss)) * Quaternion.from_euler(
        "ZYX", (0.0, -90.0, 0.0), degrees=True)

    def path(t: float) -> Quaternion:
        return Quaternion.from_axis_angle(across, R(before) - R(speed) * t) * mid
    spin = (-R(speed) * across[0], -R(speed) * across[1], -R(speed) * across[2])
    return path, spin, (before + after) / speed


def stream(gimbal: Gimbal, path: Path_, spin: tuple[float, float, float] | None,
           seconds: float, hz: float = 20.0, settle: float = 0.5) -> Passage:
    """Stream ``path`` at ``hz`` (``spin`` fed forward, or None) for ``seconds`` from
    where it starts; every loop cycle's commanded joints, the pointing errors after
    ``settle`` s.  No joint is ever commanded faster than its limit."""
    model = gimbal.model
    gimbal.goto(path(0.0))
    period = 1.0 / gimbal.config.control.rate_hz
    t0, due = gimbal.clock.monotonic(), 0.0
    joints, errors = [gimbal.commanded.position], []
    while (t := gimbal.clock.monotonic() - t0) < seconds:
        if t >= due - 1e-9:
            gimbal.follow(path(t), spin, "base")
            due = t + 1.0 / hz
        gimbal.step(period)
        now = gimbal.clock.monotonic() - t0
        position = gimbal.commanded.position
        for j in range(2):
            step = abs(position[j] - joints[-1][j])
            assert step <= model.joints[j].max_speed * (now - t) * 1.01 + 1e-9, (
                f"{model.names[j]} jumped {D(step):.2f}° at {now:.2f} s")
        joints.append(position)
        if now > settle:
            errors.append(pointing_error(model, position, path(now)))
        assert model.within_limits(position)
    last = apart(gimbal.orientation.rotate(X), path(gimbal.clock.monotonic() - t0).rotate(X))
    return Passage(joints, errors, last)


@pytest.mark.xfail(strict=True, reason=(
    "tracker (the lead, cd249b1): over the XL430 head's top, the path's far side within "
    "the tilt's reach, the pan is led round half a turn, 4.8-5.9° off, where the pan held "
    "(the way through) kept within the miss, 0.2-1.0° (the figures before the lead)"))
@pytest.mark.parametrize("miss", [0.0, 0.1, 1.0])
@pytest.mark.parametrize("feed_forward", [True, False])
def test_a_target_over_the_top_is_followed_with_the_pan_held(miss: float,
                                                             feed_forward: bool) -> None:
    """30°/s over the top of the XL430 head, through the zenith or ``miss``° from it, to
    15° past it (within the tilt's 20° beyond): the pan stays where it was (it would
    swing half a turn to follow the exact solution at the keyhole), the tilt passes -90°,
    and the camera is off by no more than the miss (the 50 Hz loop's own lag beside it),
    measured as commanded (the servos' lag beside it)."""
    path, spin, seconds = zenith_passage(miss, 30.0, 0.0, 40.0, 15.0)
    with head(XL430) as gimbal:
        passed = stream(gimbal, path, spin if feed_forward else None, seconds)
    pans, tilts = passed.pans(), [D(j[1]) for j in passed.joints]
    assert max(abs(p) for p in pans) < 5.0
    assert min(tilts) < -100.0  # over the top: the tilt past the zenith
    assert passed.worst <= miss + 0.3
    assert passed.last <= miss + 0.6


@pytest.mark.parametrize("heading", [
    pytest.param(-90.0, marks=pytest.mark.xfail(strict=True, reason=(
        "tracker: passing the STS3215 head's zenith from pan -90°, the pan first turns 12° "
        "the wrong way (to -102°) as the target reaches the keyhole, then swings back "
        "and round"))),
    30.0,
])
def test_a_target_across_the_zenith_of_a_head_that_stops_there_swings_the_pan_once(
        heading: float) -> None:
    """The STS3215 head's tilt stops at the zenith: a target crossing 1° from it at 30°/s
    is followed by the pan swinging round once, one way (turning back by a few degrees at
    most: a swing at full speed may end past its goal); the camera is on the target again
    once it has moved on."""
    path, spin, seconds = zenith_passage(1.0, 30.0, heading, 40.0, 60.0)
    with head(STS3215) as gimbal:
        passed = stream(gimbal, path, spin, seconds)
    pans = passed.pans()
    turns = [b - a for a, b in itertools.pairwise(pans) if abs(b - a) > 1e-6]
    way = math.copysign(1.0, sum(turns))
    assert sum(-t * way for t in turns if t * way < 0) < 4.0  # no turning back
    assert abs(pans[-1] - pans[0]) == pytest.approx(180.0, abs=5.0)
    assert passed.last < 0.5


# The least worst pointing error of any joint motion within the heads' limits, for
# bench_track's scenario (its optimum, proved against its lower bound, on the loop's
# samples): 30°/s from 15° above the horizon at pan -90° up and over, passing 1° from the
# zenith, for 3.4 s, counted after the first second.
OPTIMUM_DEG = {XL430: 4.623, STS3215: 5.684}


def keyhole_scenario() -> tuple[Path_, tuple[float, float, float], float]:
    """bench_track's scenario on a head: the path, its angular velocity, its length."""
    side = Quaternion.from_axis_angle((0, 0, 1), R(-90.0))
    start = side * Quaternion.from_euler("ZYX", (0.0, -15.0, 0.0), degrees=True)
    axis = side.rotate((math.sin(R(1.0)), math.cos(R(1.0)), 0.0))

    def path(t: float) -> Quaternion:
        return Quaternion.from_axis_angle(axis, -R(30.0) * t) * start
    return path, (-R(30.0) * axis[0], -R(30.0) * axis[1], -R(30.0) * axis[2]), 3.4


@pytest.mark.parametrize("config", [XL430, STS3215], ids=["xl430", "sts3215"])
def test_a_passage_by_the_keyhole_meets_the_lock_tracking_goal(config: Path) -> None:
    """Within 1.25x the optimum + 0.02°, as for three axes (bench_track's scenario): the
    pan's swing led, begun before the closest approach (near the zenith a pan off the
    target costs little pointing); swept after the exact solution it was 18.6° off on the
    STS3215 head, and on the XL430 head, through the zenith to its tilt stop and swung
    there, 28-32° off."""
    path, spin, seconds = keyhole_scenario()
    with head(config) as gimbal:
        passed = stream(gimbal, path, spin, seconds, settle=1.0)
    assert passed.worst <= 1.25 * OPTIMUM_DEG[config] + 0.02


@pytest.mark.parametrize("seed", range(2))
def test_a_target_dithering_next_to_the_keyhole_is_held_without_swinging_the_pan(
        seed: int) -> None:
    """Setpoints 0.3° from the zenith with 0.2° of noise each way, 50 a second: the noise
    is not read as a passage, so the pan stays put (the exact solution's pan swings about
    as the noise carries the optical axis round the keyhole)."""
    centre = Quaternion.from_euler("ZYX", (30.0, -89.7, 0.0), degrees=True)
    rng = random.Random(seed)
    pans, worst = [], 0.0
    with head(XL430) as gimbal:
        gimbal.goto(centre)
        for _ in range(150):
            noise = tuple(rng.gauss(0.0, R(0.2)) for _ in range(3))
            gimbal.follow(Quaternion.from_axis_angle(noise, math.hypot(*noise)) * centre)
            gimbal.step(0.02)
            pans.append(D(gimbal.commanded.position[0]))
            worst = max(worst, pointing_error(gimbal.model, gimbal.commanded.position, centre))
    assert max(abs(p - 30.0) for p in pans) < 5.0
    assert worst < 1.2


@pytest.mark.xfail(strict=True, reason=(
    "tracker (the lead): as for an orientation stream over the top, the walk's predicted "
    "path goes on past the tilt's reach, so the pan is led round (58° of it by the end) "
    "where this walk stops 17° past the zenith; the look-at's spin about the optical axis "
    "next to the keyhole is no longer read as turning (Setpoint.pointing)"))
def test_a_look_at_stream_over_the_top_keeps_the_pan() -> None:
    """Look-at points passing 1 m over a 1 m-high head, 2 m ahead to 0.3 m behind (a
    target walking overhead): the optical axis is pointed with no roll residual, and
    the head follows over the top with the pan held, as for an orientation stream."""
    def point(t: float) -> tuple[float, float, float]:
        return (2.0 - 0.7 * t, 0.02, 1.0)

    with head(XL430) as gimbal:
        model = gimbal.model
        gimbal.goto(LookAt(point(0.0)))
        pans, worst, t0 = [], 0.0, gimbal.clock.monotonic()
        while (t := gimbal.clock.monotonic() - t0) < 3.3:
            gimbal.follow(LookAt(point(t)))
            gimbal.step(0.05)
            now = gimbal.clock.monotonic() - t0
            wanted = point(now)
            norm = math.sqrt(dot(wanted, wanted))
            if now > 0.5:
                worst = max(worst, apart(model.pointing(gimbal.commanded.position),
                                         tuple(c / norm for c in wanted)))
            pans.append(D(gimbal.commanded.position[0]))
        assert D(gimbal.commanded.position[1]) < -100.0  # over the top
        gimbal.follow(LookAt(point(3.3)))  # and there it stays
        gimbal.step(1.0)
        assert abs(D(gimbal.status().roll_residual)) < 0.5
    assert max(abs(p) for p in pans) < 5.0
    assert worst < 2.0
