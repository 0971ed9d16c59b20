"""Jerk limits on orientation paths and keyframe moves: within every limit, near the bound."""

from __future__ import annotations

import itertools
import math
import pickle
import random
from collections.abc import Sequence

import pytest

from gimbalctl import GimbalModel, Joint, Quaternion, UnreachableError
from gimbalctl.mechanism.kinematics import Joints
from gimbalctl.motion.keyframes import Keyframe, arrivals, plan_keyframes
from gimbalctl.motion.planning import JoinedMove, PathMove, SmoothPathMove, plan_move
from gimbalctl.motion.trajectory import JointState, Plan, rest_to_rest_time

from .strategies import INTRINSIC

R = math.radians
SPEED, ACCEL, JERK = R(180), R(720), R(7200)
HOLD = R(0.05)


def rig(sequence: str = "ZYX", jerk: float = JERK, turn: float = 180.0) -> GimbalModel:
    """Joints about ``sequence``'s axes, each ±``turn``°, at the built-in rig's limits."""
    return GimbalModel([Joint(f"j{n}", axis.lower(), -R(turn), R(turn), SPEED, ACCEL, jerk)
                        for n, axis in enumerate(sequence)])


def assert_within_limits(model: GimbalModel, plan: Plan, start: JointState | None = None,
                         margin: float = 1.02) -> None:
    """Every goal inside the limits; speed, acceleration and jerk within them everywhere.

    Measured 1 ms apart from what the control loop streams: speeds and accelerations by
    finite differences of the goals, jerk by those of the plan's accelerations (from
    ``start``'s motion, when given, so a jump out of it would show).
    """
    dt = 1e-3
    states = [plan.state(k * dt) for k in range(round(plan.duration / dt) + 2)]
    for j, joint in enumerate(model.joints):
        path = [s.position[j] for s in states]
        assert min(path) >= joint.min_rad - 1e-9 and max(path) <= joint.max_rad + 1e-9
        rates = [(b - a) / dt for a, b in itertools.pairwise(path)]
        accels = [s.acceleration[j] for s in states]
        if start is not None:
            rates.insert(0, start.velocity[j])
            accels.insert(0, start.acceleration[j])
        jerks = [(b - a) / dt for a, b in itertools.pairwise(accels)]
        changes = [(b - a) / dt for a, b in itertools.pairwise(rates)]
        assert max(abs(r) for r in rates) <= joint.max_speed * 1.01
        assert max(abs(c) for c in changes) <= joint.max_accel * margin
        assert max(abs(x) for x in jerks) <= joint.max_jerk * margin
    assert plan.sample(plan.duration) == plan.final


def jerk_bound(model: GimbalModel, start: Sequence[float], end: Sequence[float]) -> float:
    """Per joint ruckig's jerk-limited rest-to-rest time; the slowest joint's."""
    return max(rest_to_rest_time(b - a, j) for a, b, j in zip(start, end, model.joints,
                                                              strict=True))


def moves(sequence: str, seed: int) -> list[tuple[Joints, Joints]]:
    """Seeded (start, goal) joints: clear of the lock, next to it and through it."""
    rng = random.Random(seed)
    lock = rig(sequence).sequence.lock_middle[0]
    cases = []
    for low, high, across in ((30, 80, 1.0), (2, 10, 1.0), (10, 40, -1.0)):
        start = (R(rng.uniform(-150, 150)), lock + R(rng.uniform(low, high)),
                 R(rng.uniform(-150, 150)))
        goal = (R(rng.uniform(-150, 150)), lock + across * R(rng.uniform(low, high)),
                R(rng.uniform(-150, 150)))
        cases.append((start, goal))
    return cases


@pytest.mark.parametrize("sequence", INTRINSIC)
def test_orientation_paths_keep_every_limit_on_every_sequence(sequence: str) -> None:
    model = rig(sequence)
    planned = 0
    for seed in range(3):
        for start, goal in moves(sequence, seed):
            target = model.forward(goal)
            try:
                plan = plan_move(model, start, target, mode="orientation", hold_tolerance=HOLD)
            except UnreachableError:
                continue  # the geodesic leaves the limits
            planned += 1
            assert isinstance(plan, SmoothPathMove)
            assert plan.sample(0.0) == pytest.approx(start, abs=1e-12)
            assert model.forward(plan.final).angle_to(target) <= 1e-9
            assert_within_limits(model, plan)
            for joints, meant in zip(plan.curve.points, plan.curve.quats, strict=True):
                assert model.forward(joints).angle_to(meant) <= HOLD + 1e-9
    assert planned >= 4


@pytest.mark.parametrize("sequence", INTRINSIC)
def test_a_move_straight_through_the_lock_takes_the_jerk_bound(sequence: str) -> None:
    """The middle joint alone from 30° before the lock to 29° past it: a line in joint
    space, so the joint move's time-optimal time is the bound, and the path takes it."""
    model = rig(sequence)
    lock = model.sequence.lock_middle[0]
    start, goal = (0.3, lock - R(30), 0.1), (0.3, lock + R(29), 0.1)
    plan = plan_move(model, start, model.forward(goal), mode="orientation",
                     hold_tolerance=HOLD)
    assert_within_limits(model, plan)
    assert plan.final == pytest.approx(goal, abs=1e-9)
    assert plan.duration <= 1.03 * jerk_bound(model, start, goal)


@pytest.mark.parametrize("tilt", [0.0, 30.0, -60.0])
@pytest.mark.parametrize("pan", [5.0, 12.0, 29.0, 90.0, 170.0])
def test_pure_pans_take_the_jerk_bound(pan: float, tilt: float) -> None:
    model = rig()
    start = (R(-10), R(tilt), 0.0)
    q = Quaternion.from_axis_angle((0, 0, 1), R(pan)) * model.forward(start)
    plan = plan_move(model, start, q, mode="orientation", hold_tolerance=HOLD)
    assert_within_limits(model, plan)
    assert plan.duration <= 1.05 * jerk_bound(model, start, plan.final)
    assert plan.duration >= jerk_bound(model, start, plan.final) * (1 - 1e-9)


def test_without_a_jerk_limit_paths_are_as_they_were() -> None:
    """No jerk limit: a plain PathMove, and a moving start still blends on the joint path."""
    model = rig(jerk=math.inf)
    q = model.forward((R(60), R(-20), R(10)))
    plan = plan_move(model, (0.0, 0.0, 0.0), q, mode="orientation", hold_tolerance=HOLD)
    assert type(plan) is PathMove
    moving = JointState((0.0, 0.0, 0.0), (0.5, 0.0, 0.0))
    assert plan_move(model, moving, q, mode="orientation", hold_tolerance=HOLD).mode == "joint"


@pytest.mark.parametrize("velocity", [(30, 0, 0), (0, 60, 0), (-90, 40, 20), (170, -170, 100),
                                      (-170, 0, 0)])
def test_a_moving_start_joins_the_orientation_path(velocity: tuple[float, float, float]) -> None:
    model = rig(turn=360)  # room to turn back whatever the start
    start = JointState((0.1, 0.2, 0.0), (R(velocity[0]), R(velocity[1]), R(velocity[2])),
                       (1.0, -2.0, 0.5))
    q = model.forward((R(60), R(-20), R(10)))
    plan = plan_move(model, start, q, mode="orientation", hold_tolerance=HOLD)
    assert isinstance(plan, JoinedMove) and plan.mode == "orientation"
    begin = plan.state(0.0)
    assert begin.position == pytest.approx(start.position, abs=1e-9)
    assert begin.velocity == pytest.approx(start.velocity, abs=1e-9)
    assert begin.acceleration == pytest.approx(start.acceleration, abs=1e-9)
    assert_within_limits(model, plan, start=start)
    assert model.forward(plan.final).angle_to(q) <= 1e-9
    # After the lead, the camera is on the geodesic's samples, on the path's own timing.
    after = plan.lead.duration
    assert plan.orientation(after + 0.01) == plan.path.orientation(plan.join + 0.01)
    assert plan.duration >= plan.path.duration - 1e-9


@pytest.mark.parametrize("sequence", INTRINSIC)
def test_a_moving_start_joins_on_every_sequence(sequence: str) -> None:
    """Moving at up to half the speed limit, accelerating, next to the lock and clear of it."""
    model = rig(sequence, turn=360)
    rng = random.Random(sequence)
    for start, goal in moves(sequence, 1)[:2]:
        state = JointState(start, (R(rng.uniform(-90, 90)), R(rng.uniform(-90, 90)),
                                   R(rng.uniform(-90, 90))), (R(rng.uniform(-300, 300)), 0.0, 0.0))
        try:
            plan = plan_move(model, state, model.forward(goal), mode="orientation",
                             hold_tolerance=HOLD)
        except UnreachableError:
            continue
        assert isinstance(plan, JoinedMove)
        assert plan.state(0.0).velocity == pytest.approx(state.velocity, abs=1e-9)
        assert_within_limits(model, plan, start=state)
        assert model.forward(plan.final).angle_to(model.forward(goal)) <= 1e-9


def test_a_moving_start_that_can_join_in_time_keeps_the_asked_duration() -> None:
    model = rig(turn=360)
    start = JointState((0.1, 0.2, 0.0), (R(20), R(-10), 0.0))
    q = model.forward((R(60), R(-20), R(10)))
    plan = plan_move(model, start, q, mode="orientation", hold_tolerance=HOLD, duration=3.0)
    assert isinstance(plan, JoinedMove)
    assert plan.duration == pytest.approx(3.0, rel=1e-9)
    assert_within_limits(model, plan, start=start)


def test_a_stretched_path_stays_smooth_and_takes_the_asked_time() -> None:
    model = rig()
    q = model.forward((R(60), R(-20), R(10)))
    plan = plan_move(model, (0.0, 0.0, 0.0), q, mode="orientation", hold_tolerance=HOLD,
                     duration=2.5)
    assert isinstance(plan, SmoothPathMove)
    assert plan.duration == pytest.approx(2.5, rel=1e-9)
    assert_within_limits(model, plan)


def test_jerk_limited_moves_pickle_as_they_are() -> None:
    model = rig(turn=360)
    q = model.forward((R(60), R(-20), R(10)))
    for start in (JointState((0.0, 0.0, 0.0)), JointState((0.1, 0.2, 0.0), (0.5, 0.0, 0.0))):
        plan = plan_move(model, start, q, mode="orientation", hold_tolerance=HOLD)
        copy = pickle.loads(pickle.dumps(plan))
        for t in (0.0, 0.1, plan.duration / 2, plan.duration):
            assert copy.state(t) == plan.state(t)


def test_keyframes_keep_the_jerk_limit_and_rest_their_dwells() -> None:
    model = rig()
    frames = [Keyframe(model.forward((0.0, 0.0, 0.0)), dwell=0.5),
              Keyframe(model.forward((R(45), R(-20), 0.0)), time=2.0),
              Keyframe(model.forward((R(90), R(10), 0.0)), time=2.0, dwell=1.0),
              Keyframe(model.forward((R(30), R(30), 0.0)), speed=R(30))]
    plan = plan_keyframes(model, (0.0, 0.0, 0.0), frames, HOLD)
    assert isinstance(plan, SmoothPathMove)
    assert_within_limits(model, plan)
    assert plan.duration >= 0.5 + 2.0 + 2.0 + 1.0 - 1e-9
    times = arrivals(plan, frames)
    assert list(times) == sorted(times)
    for frame, arrival in zip(frames, times, strict=True):
        assert model.forward(plan.sample(arrival)).angle_to(frame.orientation) <= 1e-6
        for k in range(11):  # at rest for the whole dwell
            assert plan.state(arrival + frame.dwell * k / 10).velocity == pytest.approx(
                (0.0, 0.0, 0.0), abs=1e-9) or frame.dwell == 0.0
    assert plan.final == pytest.approx((R(30), R(30), 0.0), abs=1e-9)
