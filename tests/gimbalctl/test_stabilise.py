"""Holding the camera in the earth frame on a moving base, on the simulator's stepped time.

The stabiliser's bookkeeping (frames, extrapolation, jumps, stale feeds) as pure
functions, then a Gimbal fed its base's attitude: level on a wobbling base against the
same wobble unstabilised, yaw that follows or holds a heading, a feed that stops or
jumps, and a nadir target while the base rolls through the lock beneath it.
"""

from __future__ import annotations

import itertools
import math

import pytest

from gimbalctl import Euler, Quaternion
from gimbalctl.config.rig import StabiliseConfig
from gimbalctl.motion.base_motions import BaseMotion, banked, wobble
from gimbalctl.motion.stabilise import MAX_BASE_RATE, Stabiliser

from .base_motion import fly, rms, stepped_gimbal

R = math.radians
LEVEL = Quaternion.identity()


def rolled(deg: float) -> Quaternion:
    return Quaternion.from_euler("ZYX", (0.0, 0.0, R(deg)))


def turned(deg: float) -> Quaternion:
    return Quaternion.from_euler("ZYX", (R(deg), 0.0, 0.0))


def fed(config: StabiliseConfig, *samples: tuple[Quaternion, float]) -> Stabiliser:
    """A stabiliser fed ``samples`` (attitude, stamp), eased all the way in after them."""
    stabiliser = Stabiliser(config)
    for attitude, stamp in samples:
        assert stabiliser.add(attitude, None, stamp)
        stabiliser.update(stamp)
    return stabiliser


def test_a_level_target_on_a_banked_base_is_the_bank_undone() -> None:
    stabiliser = fed(StabiliseConfig(ease_s=0.01), (rolled(15), 0.0), (rolled(15), 0.1))
    assert stabiliser.state(0.15) == "on"
    camera = stabiliser.to_base(LEVEL, 0.15)
    assert camera.angle_to(rolled(-15)) < 1e-9
    assert (rolled(15) * camera).angle_to(LEVEL) < 1e-9
    assert stabiliser.to_frame(camera, 0.15).angle_to(LEVEL) < 1e-9


@pytest.mark.parametrize(("yaw", "roll", "pitch", "expected"), [
    ("follow", "lock", "lock", lambda b: turned(30)),  # earth turned to the heading
    ("lock", "lock", "lock", lambda b: LEVEL),  # the earth frame
    ("follow", "follow", "follow", lambda b: b),  # FPV: the base itself
])
def test_each_axis_locks_or_follows(yaw: str, roll: str, pitch: str, expected: object) -> None:
    base = Quaternion.from_euler("ZYX", (R(30), R(5), R(12)))
    stabiliser = fed(StabiliseConfig(roll=roll, pitch=pitch, yaw=yaw, ease_s=0.01),
                     (base, 0.0), (base, 0.1))
    camera_in_earth = base * stabiliser.to_base(LEVEL, 0.15)
    assert camera_in_earth.angle_to(expected(base)) < 1e-9  # type: ignore[operator]


def test_a_steady_turn_is_extrapolated_across_the_feeds_delay() -> None:
    """Samples of a base rolling at 40°/s: between and beyond them (up to stale_after_s)
    the attitude is where the roll has got to, not where the last sample was."""
    stabiliser = fed(StabiliseConfig(), *((rolled(40 * t), t) for t in (0.0, 0.02, 0.04)))
    for t in (0.05, 0.08, 0.2):
        attitude = stabiliser.attitude(t)
        assert attitude is not None
        assert math.degrees(attitude.angle_to(rolled(40 * t))) < 1e-6
    assert stabiliser.rate(0.05) == pytest.approx((R(40), 0.0, 0.0), abs=1e-9)
    held = stabiliser.attitude(1.0)  # stale: the last known attitude, not turning on
    assert held is not None and held.angle_to(rolled(40 * 0.24)) < 1e-6
    assert stabiliser.rate(1.0) == (0.0, 0.0, 0.0)


def test_a_jumping_or_stale_or_late_sample_is_not_a_turning() -> None:
    stabiliser = fed(StabiliseConfig(), (LEVEL, 0.0))
    step = math.degrees(MAX_BASE_RATE) * 0.02 * 1.5  # faster than any vehicle turns
    assert stabiliser.add(rolled(step), None, 0.02)
    assert stabiliser.rate(0.03) == (0.0, 0.0, 0.0)  # taken as it is, not turning
    assert not stabiliser.add(rolled(5), None, 0.01)  # older than the last: refused
    assert stabiliser.add(rolled(0), None, 5.0)  # after a gap: no turning from the gap
    assert stabiliser.rate(5.01) == (0.0, 0.0, 0.0)


def test_the_stabiliser_eases_in_and_out_without_a_step() -> None:
    config = StabiliseConfig(ease_s=1.0, stale_after_s=0.2)
    stabiliser = Stabiliser(config)
    stabiliser.update(0.0)
    assert stabiliser.state(0.0) == "waiting" and not stabiliser.active(0.0)
    weights = []
    for k in range(200):  # fed for a second, then not
        t = k * 0.01
        if t < 1.0:
            stabiliser.add(rolled(10), None, t)
        stabiliser.update(t)
        weights.append(stabiliser.weight(t))
    assert max(weights) == 1.0 and weights[0] == 0.0
    assert max(abs(b - a) for a, b in itertools.pairwise(weights)) < 0.02
    assert stabiliser.state(1.5) == "stale" and weights[-1] < 0.2
    assert stabiliser.to_base(LEVEL, 3.0).angle_to(LEVEL) < 1e-12  # base-relative again


def test_a_camera_on_a_wobbling_base_stays_level() -> None:
    """Roll and pitch ±10° at 1 Hz, fed at 50 Hz with 20 ms of declared delay: the camera
    holds the horizon within a fraction of a degree; without the feed it wobbles ±10°."""
    motion = wobble(roll_deg=10, pitch_deg=10, hz=1.0)
    with stepped_gimbal() as gimbal:
        held = fly(gimbal, motion, 4.0, delay=0.02).after(1.5)
        assert gimbal.status().stabilise == "on"
        assert gimbal.status().earth is not None
    with stepped_gimbal() as gimbal:
        loose = fly(gimbal, motion, 4.0, feed_hz=None).after(1.5)
        assert gimbal.status().stabilise == "waiting"
    assert rms(loose) > 8.0
    assert rms(held) < 0.5 and max(held) < 1.0, (rms(held), max(held))


@pytest.mark.parametrize(("yaw", "heading"), [("follow", 30.0), ("lock", 0.0)])
def test_yaw_follows_the_turn_or_holds_its_heading(yaw: str, heading: float) -> None:
    """The base turns at 30°/s for a second: a following camera turns with it, a locked
    one holds north (where the feed's zero heading is: the target's yaw is the earth's)."""
    with stepped_gimbal() as gimbal:
        gimbal.stabilise(yaw=yaw)
        fly(gimbal, BaseMotion(), 1.5)  # eased in on a still base
        run = fly(gimbal, wobble(turn_dps=30.0), 1.0, target=turned(heading))
        assert run.error_deg[-1] < 0.5, run.error_deg[-1]


def test_a_stale_feed_eases_to_the_base_relative_target_without_a_jump() -> None:
    """The feed stops with the base banked 20°: the camera (held level so far) eases back
    to level with its base, within the joints' speed, and the status says so."""
    with stepped_gimbal() as gimbal:
        run = fly(gimbal, banked(20), 4.0, until_feed=1.5)
        assert gimbal.status().stabilise == "stale"
        assert max(abs(j) for j in gimbal.joints) < R(0.5)  # the base-relative target
    roll = [j[2] for j in run.joints]
    assert min(roll) < R(-19)  # was holding the horizon
    steps = [abs(b - a) for a, b in itertools.pairwise(roll)]
    assert max(steps) < R(0.5)  # 1° a cycle would be 100°/s: it eases, it does not jump


def test_a_jump_in_the_feed_moves_the_joints_within_their_limits() -> None:
    """The feed's attitude jumps 30° (a reset): the camera follows it, no joint faster
    than it may turn, and it ends level in the earth frame again."""
    with stepped_gimbal() as gimbal:
        fly(gimbal, BaseMotion(), 1.5)
        run = fly(gimbal, banked(30), 2.0)
        speeds = [max(abs(b - a) for a, b in zip(j0, j1, strict=True)) / 0.01
                  for j0, j1 in itertools.pairwise(run.joints)]
        assert max(speeds) <= 1.1 * max(j.max_speed for j in gimbal.model.joints)
        assert run.error_deg[-1] < 0.3


def test_looking_straight_down_while_the_base_rolls_passes_the_lock_smoothly() -> None:
    """Nadir is the lock of pan-tilt-roll: a base rolling ±10° moves the target across it
    twice a wobble.  The camera stays on the nadir, no joint flips or leaves its limits."""
    down = Quaternion.from_euler("ZYX", (0.0, R(90), 0.0))
    with stepped_gimbal() as gimbal:
        gimbal.goto(Euler((0, 90, 0), degrees=True))
        run = fly(gimbal, wobble(roll_deg=10, hz=0.5), 6.0, target=down)
        joints = gimbal.model.joints
    errors = run.after(2.0)
    assert rms(errors) < 0.5 and max(errors) < 1.5, (rms(errors), max(errors))
    for k, joint in enumerate(joints):
        assert all(joint.min_rad - 1e-9 <= j[k] <= joint.max_rad + 1e-9 for j in run.joints)
    steps = [max(abs(b - a) for a, b in zip(j0, j1, strict=True))
             for j0, j1 in itertools.pairwise(run.joints)]
    assert max(steps) < R(2.0)  # no flip: at most 200°/s for a cycle


def test_a_move_while_stabilising_ends_on_its_earth_frame_target() -> None:
    with stepped_gimbal() as gimbal:
        fly(gimbal, banked(10), 1.5)
        target = Quaternion.from_euler("ZYX", (R(20), R(-15), 0.0))
        fly(gimbal, banked(10), 0.2)
        gimbal.goto(target, wait=False)
        run = fly(gimbal, banked(10), 2.0, target=target)
        assert not gimbal.moving
        assert run.error_deg[-1] < 0.5


def test_the_base_attitude_is_checked() -> None:
    with stepped_gimbal() as gimbal:
        with pytest.raises(ValueError, match="not an orientation"):
            gimbal.base(Quaternion(0.0, 0.0, 0.0, 0.0))
        with pytest.raises(ValueError, match="angular velocity"):
            gimbal.base(LEVEL, (0.0, math.nan, 0.0))
        with pytest.raises(ValueError, match="yaw"):
            gimbal.stabilise(yaw="spin")
        assert gimbal.stabilise(on=False) == "off"
        assert gimbal.base(rolled(10))
        assert not gimbal.base(rolled(10), stamp=gimbal.clock.monotonic() - 1.0)
