"""How a streamed target passes the lock: the rollouts' times and the way they choose."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalctl import Quaternion, default_config
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.motion import passage
from gimbalctl.motion.tracking import Setpoint
from tests.gimbalctl.test_gimbal_streaming import crossing

MODEL = GimbalModel.from_config(default_config())


@settings(deadline=None)
@given(st.floats(0.05, 10.0), st.floats(5.0, 90.0), st.floats(-180.0, 180.0),
       st.floats(-80.0, 80.0), st.floats(0.0, 0.9))
def test_a_rollout_looks_at_the_closest_approach(miss: float, speed: float, heading: float,
                                                roll: float, gone: float) -> None:
    """However slow the passage (a step of the horizon can be 0.4 s of it) the rollout's
    times include the closest approach, where a sweep's error peaks for a moment, and
    steps either side of it no longer than the target takes to turn its own miss."""
    path, spin, _ = crossing(miss, speed, heading, roll)
    closest = math.radians(25.0) / math.radians(speed)  # 25° before the lock at the start
    now = gone * closest
    found = passage._times(MODEL, Setpoint.make(path(now), spin, "base", now, 1.0), now)
    if found is None:  # the lock more than NEAR_LOCK away over the whole horizon
        assert math.radians(25.0) * (1 - gone) > passage.NEAR_LOCK
        return
    times, when = found
    assert when == pytest.approx(closest, abs=2e-3 * max(closest, 1.0))
    assert times == sorted(times) and times[0] > now
    nearest = min(times, key=lambda t: abs(t - closest))
    assert nearest == pytest.approx(closest, abs=2e-3 * max(closest, 1.0))
    k = times.index(nearest)
    spacing = max(math.radians(miss) / math.radians(speed), 0.005)
    for a, b in zip(times[max(k - 3, 0):k + 3], times[max(k - 3, 0) + 1:k + 4], strict=False):
        assert b - a <= spacing * 1.01 + 1e-9


def test_a_target_that_stays_clear_of_the_lock_is_no_passage() -> None:
    """A pan at tilt 30° (60° from the lock), turning or still: nothing to roll out."""
    q = Quaternion.from_euler("ZYX", (0.0, 30.0, 0.0), degrees=True)
    turning = Setpoint.make(q, (0.0, 0.0, math.radians(30.0)), "base", 0.0, 1.0)
    assert passage._times(MODEL, turning, 0.0) is None
    assert passage._times(MODEL, Setpoint.make(q, None, "base", 0.0, 1.0), 0.0) is None


def test_a_target_beyond_a_limit_is_not_looked_at_anew_every_cycle(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Streamed past the roll limit for a second (100 cycles), turning, held at the last
    reachable joints: whether it passes the lock is looked at every RECHOOSE_S, as when
    reachable, not every cycle (each look samples the whole horizon)."""
    from gimbalctl.orientation.targets import JointAngles
    from tests.gimbalctl.test_gimbal import open_sim

    looked = []
    times = passage._times
    monkeypatch.setattr(passage, "_times", lambda *a: looked.append(1) or times(*a))
    gimbal, _ = open_sim()
    try:
        gimbal.goto(JointAngles((0, 0, 85), degrees=True))
        beyond = gimbal.model.forward((0.0, 0.0, math.radians(85))) * \
            Quaternion.from_axis_angle((1, 0, 0), math.radians(20))  # roll 105°
        for _ in range(20):
            gimbal.follow(beyond, (0.0, 0.0, 0.1), "base")
            gimbal.step(0.05)
        assert math.degrees(gimbal.joints[2]) <= 90.0 + 1e-6  # held at the limit
    finally:
        gimbal.close()
    assert 0 < len(looked) <= 1.0 / passage.RECHOOSE_S + 2
