"""A two-axis pan-tilt head through the Gimbal, on the simulated bus in stepped time.

The head points the optical axis (camera x) and cannot roll about it: every target
kind still works, the pointing is exact, and the roll it cannot give is the free
joint's angle, reported as the roll residual.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from gimbalctl import Quaternion, UnreachableError, load_config
from gimbalctl.gimbal import Gimbal
from gimbalctl.motion.inputs import InputError, parse_aim
from gimbalctl.orientation.targets import HOME, Euler, JointAngles, LookAt, Turn
from tests.gimbalctl.test_gimbal import open_sim

R = math.radians
CONFIGS = Path(__file__).resolve().parents[2] / "configs"
X = (1.0, 0.0, 0.0)


def optical(q: Quaternion) -> tuple[float, float, float]:
    return q.rotate(X)


def apart(u: tuple[float, float, float], v: tuple[float, float, float]) -> float:
    """Degrees between two unit vectors."""
    dot = sum(a * b for a, b in zip(u, v, strict=True))
    return math.degrees(math.acos(max(-1.0, min(1.0, dot))))


@pytest.fixture(params=["pan-tilt-xl430", "pan-tilt-sts3215"])
def head(request: pytest.FixtureRequest) -> Iterator[Gimbal]:
    g, _ = open_sim(config=load_config(CONFIGS / f"{request.param}.toml"))
    yield g
    g.close()


def test_a_head_drives_two_servos_and_reads_three_joints(head: Gimbal) -> None:
    assert head.model.driven == 2 and head.model.names == ("pan", "tilt")
    assert len(head.joints) == 3 and head.joints[2] == 0.0
    status = head.status()
    assert list(status.joints) == ["pan", "tilt"] and len(status.servos) == 2
    assert status.roll_residual == 0.0 and status.pointing == pytest.approx((0.0, 0.0), abs=1e-3)


def test_euler_target_points_exactly_and_reports_the_roll_it_cannot_give(head: Gimbal) -> None:
    target = Quaternion.from_euler("ZYX", (30, -40, 10), degrees=True)
    plan = head.goto(Euler((30, -40, 10), degrees=True))
    assert math.degrees(plan.final[2]) == pytest.approx(10.0, abs=1e-6)  # the free roll
    assert apart(optical(head.model.camera(plan.final)), optical(target)) < 1e-6
    assert apart(optical(head.orientation), optical(target)) < 0.3  # measured, in ticks
    status = head.status()
    assert math.degrees(status.roll_residual) == pytest.approx(10.0, abs=1e-6)
    azimuth, elevation = (math.degrees(a) for a in status.pointing)
    assert azimuth == pytest.approx(30.0, abs=0.3) and elevation == pytest.approx(40.0, abs=0.3)
    # The camera's own orientation has no roll: the orientation reported is that.
    assert status.orientation.angle_to(target) == pytest.approx(R(10.0), abs=R(0.3))


def test_joint_targets_take_two_values_and_three_are_refused(head: Gimbal) -> None:
    head.goto(JointAngles((20, -30), degrees=True))
    assert [math.degrees(a) for a in head.joints[:2]] == pytest.approx([20, -30], abs=0.3)
    before = head.joints
    with pytest.raises(ValueError, match=r"pan-tilt head takes 2 joint angles \(pan, tilt\)"):
        head.goto(JointAngles((0, 0, 10), degrees=True))
    head.step(0.2)
    assert head.joints == pytest.approx(before, abs=1e-9)  # nothing moved
    head.goto(HOME)
    assert head.joints == pytest.approx((0.0, 0.0, 0.0), abs=R(0.3))
    with pytest.raises(InputError, match="pan-tilt head takes 2 joint angles"):
        parse_aim({"joints": [1, 2, 3]}, joints=2)
    with pytest.raises(InputError, match="needs 3 numbers"):
        parse_aim({"joints": [1, 2]}, joints=3)
    assert parse_aim({"joints": [1, 2]}, joints=2).target == JointAngles((1, 2), degrees=True)


def test_an_unreachable_pointing_names_the_joint() -> None:
    """55° below the horizon is past the STS3215 head's tilt (to 45° down), and the other
    branch would need tilt 125°: out of reach, named, and nothing moves."""
    gimbal, _ = open_sim(config=load_config(CONFIGS / "pan-tilt-sts3215.toml"))
    with gimbal, pytest.raises(UnreachableError, match=r"tilt would need 55\.0°"):
        gimbal.goto(Euler((0, 55, 0), degrees=True))


def test_a_look_at_leaves_no_residual_on_a_tilt_pan_head() -> None:
    """Tilt at the base and pan above it (y then z): a level-horizon look-at orientation is
    not one it can reach, but a look-at asks for a direction only."""
    config = load_config(CONFIGS / "pan-tilt-xl430.toml")
    tilt, pan = config.axes[1], config.axes[0]
    config = replace(config, axes=(replace(tilt, servo=config.axes[0].servo),
                                   replace(pan, servo=config.axes[1].servo)))
    gimbal, _ = open_sim(config=config)
    with gimbal:
        assert gimbal.model.sequence.text == "YZX"
        point = (1.0, 1.0, -0.6)
        plan = gimbal.goto(LookAt(point))
        assert plan.final[2] == pytest.approx(0.0, abs=1e-9)
        n = math.hypot(*point)
        assert apart(optical(gimbal.model.camera(plan.final)),
                     tuple(p / n for p in point)) < 1e-6
        assert gimbal.status().roll_residual == pytest.approx(0.0, abs=1e-9)


def test_a_roll_jog_moves_nothing_but_the_residual(head: Gimbal) -> None:
    head.goto(Euler((10, -20, 0), degrees=True))
    before = head.joints[:2]
    head.goto(Turn(R(15), "roll"))
    assert head.joints[:2] == pytest.approx(before, abs=R(0.1))
    assert math.degrees(head.status().roll_residual) == pytest.approx(15.0, abs=0.2)


def test_a_pass_through_the_zenith_is_followed_without_a_flip() -> None:
    """A target crossing the zenith from ahead to 10° past it at 30°/s, streamed at 20 Hz,
    then held: no joint ever turns faster than its limit allows (no flip of the pan
    through the keyhole, where it is undefined), the pan turns one way only (round the
    keyhole, or not at all: over the top), and the head ends on the target."""
    gimbal, _ = open_sim(config=load_config(CONFIGS / "pan-tilt-xl430.toml"))
    rate, end = R(30.0), 2.0  # from 40° to 100° above the horizon ahead

    def path(t: float) -> Quaternion:  # the optical axis turning about the base's y
        return Quaternion.from_axis_angle((0.0, 1.0, 0.0), -R(40.0) - rate * min(t, end))

    with gimbal:
        gimbal.goto(path(0.0))
        limits = [j.max_speed for j in gimbal.model.joints[:2]]
        t0, last = gimbal.clock.monotonic(), gimbal.joints
        turns = []
        while (t := gimbal.clock.monotonic() - t0) < end + 2.0:
            gimbal.follow(path(t))
            gimbal.step(0.05)
            joints, dt = gimbal.joints, gimbal.clock.monotonic() - t0 - t
            for k in range(2):
                assert abs(joints[k] - last[k]) <= limits[k] * dt * 1.05 + R(0.2)
            turns.append(joints[0] - last[0])
            last = joints
        way = math.copysign(1.0, sum(turns))
        assert sum(-t * way for t in turns if t * way < 0) < R(1.0)  # never back
        assert apart(optical(gimbal.orientation), optical(path(end))) < 0.5


def test_stabilising_a_head_holds_pitch_and_yaw_and_says_roll_is_not_available(
        head: Gimbal) -> None:
    axes = head.status().stabilise_axes
    assert axes["roll"] == "not available" and set(axes) == {"roll", "pitch", "yaw"}
    assert axes["pitch"] == head.config.stabilise.pitch


def test_a_streamed_target_is_missed_by_its_pointing_not_its_roll(head: Gimbal) -> None:
    """The tracking error of a head is the angle between the optical axes: a setpoint with
    15° of roll is met, and the roll is the residual."""
    for _ in range(30):
        head.follow(Euler((20, -30, 15), degrees=True))
        head.step(0.05)
    error = head.tracking_error
    assert error is not None and math.degrees(error) < 0.3
    assert math.degrees(head.status().roll_residual) == pytest.approx(15.0, abs=1e-6)
    target = Quaternion.from_euler("ZYX", (20, -30, 15), degrees=True)
    assert head.model.miss(head.joints, target) == pytest.approx(error, abs=R(0.05))
    assert head.model.miss((0.0, 0.0), target) == pytest.approx(
        R(apart(X, optical(target))), abs=1e-12)


def test_an_orientation_path_moves_the_optical_axis_along_its_great_circle() -> None:
    """To a target upright 75° up behind (the head ends over the top, its roll residual a
    half turn), the orientation path keeps the optical axis in the vertical plane it
    starts in, with the pan held: the geodesic of the whole orientation, roll and all,
    swung the pan half a turn instead."""
    gimbal, _ = open_sim(config=load_config(CONFIGS / "pan-tilt-xl430.toml"))
    with gimbal:
        gimbal.goto(JointAngles((0.0, -60.0), degrees=True))
        plan = gimbal.plan(Euler((180.0, -75.0, 0.0), degrees=True), path="orientation")
        assert math.degrees(abs(math.remainder(plan.final[2], 2 * math.pi))) == \
            pytest.approx(180.0, abs=1e-6)
        for k in range(101):
            joints = plan.sample(plan.duration * k / 100)
            assert abs(math.degrees(joints[0])) < 0.01
            assert abs(gimbal.model.pointing(joints)[1]) < 1e-6  # in the x-z plane
