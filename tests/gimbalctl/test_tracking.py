"""Streamed setpoints read as a stream: the turning of setpoints given without a rate."""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gimbalctl import Quaternion
from gimbalctl.motion.tracking import Setpoint, turned_at
from tests.gimbalctl.strategies import unit_quaternions

rates = st.tuples(*[st.floats(-3.0, 3.0) for _ in range(3)]).filter(
    lambda r: 1e-3 < math.hypot(*r) < 3.0)
intervals = st.floats(0.005, 0.5)


def streamed(start: Quaternion, rate: tuple[float, float, float], times: list[float],
             frame: str = "base") -> Setpoint | None:
    """The setpoint the stream of ``start`` turning at ``rate``, sampled at ``times`` and
    given without a rate, ends on."""
    latest = None
    for t in times:
        latest = Setpoint.make(turned_at(start, rate, frame, t), None, "base", t,
                               1.0).after(latest)
    return latest


@given(unit_quaternions(), rates, intervals, intervals)
def test_a_steady_turning_is_read_off_three_setpoints(q: Quaternion,
                                                       rate: tuple[float, float, float],
                                                       a: float, b: float) -> None:
    last = streamed(q, rate, [0.0, a, a + b])
    assert last is not None
    assert last.rate == pytest.approx(rate, abs=1e-6)
    ahead = turned_at(q, rate, "base", a + b + 0.5 * b)
    assert last.at(a + b + 0.5 * b).angle_to(ahead) < 1e-6  # predicted on, as it turns


@given(unit_quaternions(), rates, intervals)
def test_a_turning_about_the_cameras_axes_is_read_too(q: Quaternion,
                                                      rate: tuple[float, float, float],
                                                      a: float) -> None:
    last = streamed(q, rate, [0.0, a, 2 * a], frame="camera")
    assert last is not None and last.given is False
    assert last.at(2.5 * a).angle_to(turned_at(q, rate, "camera", 2.5 * a)) < 1e-6


@given(unit_quaternions(), rates, intervals)
def test_two_setpoints_are_not_yet_a_stream(q: Quaternion, rate: tuple[float, float, float],
                                            a: float) -> None:
    last = streamed(q, rate, [0.0, a])
    assert last is not None and last.rate == (0.0, 0.0, 0.0)
    assert last.at(a + 1.0).angle_to(last.orientation) < 1e-12


@given(unit_quaternions(), rates, intervals)
def test_a_jump_then_a_hold_is_not_carried_on(q: Quaternion, rate: tuple[float, float, float],
                                              a: float) -> None:
    jumped = turned_at(q, rate, "base", a)
    latest = None
    for t, target in [(0.0, q), (a, jumped), (2 * a, jumped), (3 * a, jumped)]:
        latest = Setpoint.make(target, None, "base", t, 1.0).after(latest)
        if t > a:
            assert latest.rate == (0.0, 0.0, 0.0)
    assert latest is not None and latest.at(10.0).angle_to(jumped) < 1e-12


@given(unit_quaternions(), rates, intervals)
def test_a_stream_that_stops_is_predicted_no_further_than_two_intervals(
        q: Quaternion, rate: tuple[float, float, float], a: float) -> None:
    """Predicted on to twice the interval; past that (no setpoint came: the stream stopped,
    or was a burst), the orientation given, the last the stream said."""
    last = streamed(q, rate, [0.0, a, 2 * a])
    assert last is not None and last.until == pytest.approx(4 * a)
    assert last.at(3.9 * a).angle_to(turned_at(q, rate, "base", 3.9 * a)) < 1e-6
    for t in (4 * a, 100.0):
        assert last.at(t).angle_to(turned_at(q, rate, "base", 2 * a)) < 1e-6
        assert last.as_of(t).rate == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("seed", range(5))
def test_a_dithering_target_is_not_read_as_a_turning(seed: int) -> None:
    """Noise about a fixed orientation (0.3° each way, 50 Hz): two steps seldom agree, and
    what is predicted stays near the noise."""
    rng = random.Random(seed)
    centre = Quaternion.from_euler("ZYX", (20, 80, -5), degrees=True)
    latest, turning = None, 0
    for k in range(500):
        noise = tuple(rng.gauss(0.0, math.radians(0.3)) for _ in range(3))
        target = Quaternion.from_axis_angle(noise, math.hypot(*noise)) * centre
        latest = Setpoint.make(target, None, "base", 0.02 * k, 1.0).after(latest)
        turning += latest.rate != (0.0, 0.0, 0.0)
        assert latest.at(0.02 * k + 0.1).angle_to(centre) < math.radians(4.5)
    assert turning < 0.05 * 500


def test_a_rate_given_with_the_setpoint_is_kept() -> None:
    q = Quaternion.identity()
    before = Setpoint.make(q, None, "base", 0.0, 1.0)
    given_rate = Setpoint.make(q, (0.0, 0.0, 0.5), "camera", 0.1, 1.0)
    assert given_rate.after(before) is given_rate
    still = Setpoint.make(q, (0.0, 0.0, 0.0), "base", 0.2, 1.0).after(given_rate)
    assert still.rate == (0.0, 0.0, 0.0) and still.at(5.0) == still.orientation


def test_setpoints_far_apart_in_time_are_not_one_stream() -> None:
    q, rate = Quaternion.identity(), (0.0, 0.0, 0.2)
    last = streamed(q, rate, [0.0, 0.6, 1.2])
    assert last is not None and last.rate == (0.0, 0.0, 0.0)


@given(unit_quaternions(), rates, st.floats(0.005, 0.15))
def test_a_short_interval_after_a_long_one_is_not_read_as_a_stop(
        q: Quaternion, rate: tuple[float, float, float], a: float) -> None:
    """Setpoints 3a then a apart (a stream's intervals vary, as on a 10 ms loop a 20 ms
    stream arrives 10, 20 or 30 ms apart): the turning goes on past the next one's usual
    time, to twice the longer interval."""
    last = streamed(q, rate, [0.0, 3 * a, 4 * a])
    assert last is not None and last.until == pytest.approx(10 * a)
    assert last.at(9 * a).angle_to(turned_at(q, rate, "base", 9 * a)) < 1e-6


@given(unit_quaternions(), rates, st.floats(1e-6, 0.0039))
def test_setpoints_in_a_burst_are_not_read_as_a_turning(
        q: Quaternion, rate: tuple[float, float, float], a: float) -> None:
    """Setpoints a few milliseconds apart or less (a file piped in, a queue let go at once)
    say nothing of how the target turns: read as one, 3° a microsecond is a turning no
    gimbal has, and the lock's allowance grows with the turning."""
    step = [turned_at(q, (10 * rate[0], 10 * rate[1], 10 * rate[2]), "base", k * 0.1)
            for k in range(4)]
    latest = None
    for k, target in enumerate(step):
        latest = Setpoint.make(target, None, "base", k * a, 1.0).after(latest)
        assert latest.rate == (0.0, 0.0, 0.0)


def test_a_turning_faster_than_any_gimbal_is_not_read_off_a_stream() -> None:
    q = Quaternion.identity()
    last = streamed(q, (0.0, 0.0, math.radians(1000.0)), [0.0, 0.01, 0.02])
    assert last is not None and last.rate == (0.0, 0.0, 0.0)
    slower = streamed(q, (0.0, 0.0, math.radians(700.0)), [0.0, 0.01, 0.02])
    assert slower is not None and slower.rate == pytest.approx((0.0, 0.0, math.radians(700.0)))
