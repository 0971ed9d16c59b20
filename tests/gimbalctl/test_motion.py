"""Motion planning: paths in quaternion and joint space, timed to the limits."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalctl import GimbalModel, Joint, MotionError, Quaternion, UnreachableError
from gimbalctl.motion.keyframes import Keyframe, plan_keyframes, squad, squad_controls
from gimbalctl.motion.planning import PathMove, plan_joint_move, plan_move, time_path
from gimbalctl.motion.trajectory import JointState, Plan, camera_speed, rest_to_rest_time

R = math.radians
SPEED, ACCEL = R(180), R(720)
HOLD = R(0.05)


def ptr(pan: float = 180, tilt: float = 120, roll: float = 90) -> GimbalModel:
    return GimbalModel([Joint("pan", "z", -R(pan), R(pan), SPEED, ACCEL),
                        Joint("tilt", "y", -R(tilt), R(tilt), SPEED, ACCEL),
                        Joint("roll", "x", -R(roll), R(roll), SPEED, ACCEL)])


def assert_within_limits(model: GimbalModel, plan: Plan, start: JointState | None = None,
                         margin: float = 1.02) -> None:
    """Every goal inside the limits; speed and acceleration within bounds everywhere.

    Measured independently of the plan's own formulas: finite differences of
    the goals the control loop would stream, 1 ms apart (from ``start``'s motion).
    """
    dt = 1e-3
    goals = [plan.sample(k * dt) for k in range(round(plan.duration / dt) + 2)]
    for j, joint in enumerate(model.joints):
        path = [g[j] for g in goals]
        assert min(path) >= joint.min_rad - 1e-9 and max(path) <= joint.max_rad + 1e-9
        rates = [(b - a) / dt for a, b in itertools.pairwise(path)]
        if start is not None:
            rates.insert(0, start.velocity[j])
        accels = [(b - a) / dt for a, b in itertools.pairwise(rates)]
        assert all(abs(r) <= joint.max_speed * 1.01 for r in rates)
        assert all(abs(a) <= joint.max_accel * margin for a in accels)
    assert plan.sample(plan.duration) == plan.final


def bound(model: GimbalModel, start: Sequence[float], end: Sequence[float]) -> float:
    """The time-optimal bound: per joint the rest-to-rest profile, the slowest joint's."""
    return max(rest_to_rest_time(b - a, j) for a, b, j in zip(start, end, model.joints,
                                                              strict=True))


targets = st.tuples(st.floats(-170, 170), st.floats(-115, 115), st.floats(-85, 85))


@settings(max_examples=40)
@given(start=targets, goal=targets, mode=st.sampled_from(["auto", "orientation", "joint"]))
def test_plans_end_exactly_and_obey_every_limit(start: tuple[float, float, float],
                                                goal: tuple[float, float, float],
                                                mode: str) -> None:
    m = ptr()
    s = tuple(R(v) for v in start)
    q = m.forward(tuple(R(v) for v in goal))
    try:
        plan = plan_move(m, s, q, mode=mode, hold_tolerance=HOLD)
    except UnreachableError:
        assert mode == "orientation"  # only a geodesic can leave the limits here
        return
    assert plan.sample(0.0) == pytest.approx(s, abs=1e-12)
    assert m.forward(plan.final).angle_to(q) <= 1e-9
    assert_within_limits(m, plan)
    if isinstance(plan, PathMove):
        for joints, meant in zip(plan.joints, plan.quats, strict=True):
            assert m.forward(joints).angle_to(meant) <= HOLD + 1e-9
    else:  # the joint move is time-optimal: exactly the bound to the goal it was given
        goal_joints = m.solve(q, s)
        assert plan.duration == pytest.approx(bound(m, s, goal_joints), rel=1e-6, abs=1e-9)


def test_a_path_with_vanishing_joint_components_is_timed() -> None:
    """A roll of 1e-166 rad along a tilt: the speed bound is huge, not an overflow."""
    m = ptr()
    joints = [(0.0, 0.0, 0.0), (-6e-169, R(0.5), 1.5e-166), (0.0, R(1.0), 3e-166)]
    plan = time_path(m, "orientation", joints, [m.forward(j) for j in joints])
    assert plan.final == joints[-1]
    assert plan.duration == pytest.approx(rest_to_rest_time(R(1.0), m.joints[1]), rel=0.2)


def test_auto_is_the_time_optimal_joint_move() -> None:
    m = ptr()
    start = (0.0, R(80), 0.0)
    q = m.forward((R(120), R(85), R(10)))
    geodesic = plan_move(m, start, q, mode="orientation", hold_tolerance=HOLD)
    auto = plan_move(m, start, q, mode="auto", hold_tolerance=HOLD)
    assert auto.mode == "joint" and auto.duration <= geodesic.duration
    assert auto.duration == pytest.approx(bound(m, start, auto.final), rel=1e-6)


def test_a_pure_pan_takes_the_trapezoid_time() -> None:
    """90° at 180°/s and 720°/s²: the trapezoid takes 0.75 s."""
    m = ptr()
    plan = plan_joint_move(m, (0.0, 0.0, 0.0), (R(90), 0.0, 0.0))
    assert plan.duration == pytest.approx(0.75, rel=1e-6)
    assert plan.peak_accels[0] == pytest.approx(ACCEL, rel=1e-3)  # it uses the limit
    assert_within_limits(m, plan)


@pytest.mark.parametrize("tilt", [0.0, 30.0, -60.0, 80.0])
@pytest.mark.parametrize("pan", [5.0, 12.0, 25.0, 29.0, 90.0])
def test_pure_pans_on_the_orientation_path_take_the_bound(pan: float, tilt: float) -> None:
    """A base-frame pan is a pure pan of the joints: the geodesic is timed at the bound
    (no zero-length end segment, no uniform slow-down)."""
    m = ptr()
    start = (R(10), R(tilt), 0.0)
    q = Quaternion.from_axis_angle((0, 0, 1), R(pan)) * m.forward(start)
    plan = plan_move(m, start, q, mode="orientation", hold_tolerance=HOLD)
    assert plan.mode == "orientation"
    assert plan.duration <= 1.02 * bound(m, start, plan.final)
    assert_within_limits(m, plan)
    # The camera stays on the geodesic: the roll never moves, nor does the tilt.
    for k in range(50):
        joints = plan.sample(plan.duration * k / 49)
        assert joints[1] == pytest.approx(R(tilt), abs=1e-9)
        assert joints[2] == pytest.approx(0.0, abs=1e-9)


@settings(max_examples=30)
@given(start=targets, velocity=st.tuples(*[st.floats(-170, 170)] * 3), goal=targets)
def test_a_move_from_a_moving_start_blends_within_the_limits(
        start: tuple[float, float, float], velocity: tuple[float, float, float],
        goal: tuple[float, float, float]) -> None:
    m = ptr(pan=360, tilt=360, roll=360)  # room to brake whatever the start
    state = JointState(tuple(R(v) for v in start), tuple(R(v) for v in velocity))  # type: ignore[arg-type]
    plan = plan_joint_move(m, state, tuple(R(v) for v in goal))
    begin = plan.state(0.0)
    assert begin.position == pytest.approx(state.position, abs=1e-9)
    assert begin.velocity == pytest.approx(state.velocity, abs=1e-9)  # no reversal jump
    assert_within_limits(m, plan, start=state, margin=1.03)
    assert plan.final == pytest.approx(tuple(R(v) for v in goal), abs=1e-9)


def test_the_reversal_of_the_issue_stays_within_the_acceleration_limit() -> None:
    """Moving at full speed towards 170°, a new goal of -100°: slow down, then go back."""
    m = ptr()
    state = JointState((R(60), 0.0, 0.0), (SPEED, 0.0, 0.0))
    plan = plan_joint_move(m, state, (R(-100), 0.0, 0.0))
    assert_within_limits(m, plan, start=state)
    peak = max(plan.sample(k * 1e-3)[0] for k in range(round(plan.duration * 1000)))
    assert peak == pytest.approx(R(60) + SPEED ** 2 / (2 * ACCEL), abs=R(0.2))  # v²/2a


def test_a_jerk_limit_smooths_the_start_and_is_respected() -> None:
    jerk = R(7200)
    m = GimbalModel([Joint("pan", "z", -math.pi, math.pi, SPEED, ACCEL, jerk),
                     Joint("tilt", "y", -R(120), R(120), SPEED, ACCEL, jerk),
                     Joint("roll", "x", -R(90), R(90), SPEED, ACCEL, jerk)])
    plan = plan_joint_move(m, (0.0, 0.0, 0.0), (R(90), R(30), 0.0))
    dt = 1e-3
    accels = [plan.state(k * dt).acceleration[0] for k in range(round(plan.duration / dt))]
    jerks = [(b - a) / dt for a, b in itertools.pairwise(accels)]
    assert max(abs(j) for j in jerks) <= jerk * 1.01
    assert plan.duration == pytest.approx(bound(m, (0, 0, 0), plan.final), rel=1e-6)
    assert plan.duration > plan_joint_move(ptr(), (0.0, 0.0, 0.0), (R(90), R(30), 0.0)).duration


def test_path_through_the_lock_is_continuous_and_exact() -> None:
    """Tilt from 60° to 119° passes straight through gimbal lock (90°)."""
    m = ptr()
    start = (0.3, R(60), 0.1)
    q = m.forward((0.3, R(119), 0.1))
    plan = plan_move(m, start, q, mode="orientation", hold_tolerance=HOLD)
    assert isinstance(plan, PathMove)
    assert_within_limits(m, plan)
    steps = [max(abs(a - b) for a, b in zip(p, n, strict=True))
             for p, n in itertools.pairwise(plan.joints)]
    assert max(steps) <= R(1.0) + 1e-12  # no branch flip, no snapping roll
    assert plan.final == pytest.approx((0.3, R(119), 0.1), abs=1e-9)


def test_passing_near_the_lock_slows_instead_of_jumping() -> None:
    """A roll of the camera next to the lock needs fast outer joints: the plan slows down."""
    m = ptr(roll=180)
    near = (0.0, R(87), 0.0)
    far = (0.0, R(20), 0.0)
    turn = Quaternion.from_axis_angle((1, 0, 0), R(40))  # a base-frame roll of the camera
    slow = plan_move(m, near, turn * m.forward(near), mode="orientation", hold_tolerance=HOLD)
    quick = plan_move(m, far, turn * m.forward(far), mode="orientation", hold_tolerance=HOLD)
    assert_within_limits(m, slow)
    assert slow.duration > quick.duration


def test_orientation_mode_refuses_a_geodesic_outside_the_limits() -> None:
    m = ptr(pan=100)
    start = (R(95), 0.0, 0.0)
    q = m.forward((R(-95), 0.0, 0.0))  # the short way round crosses pan ±180°
    with pytest.raises(UnreachableError, match="path joint"):
        plan_move(m, start, q, mode="orientation")
    plan = plan_move(m, start, q, mode="auto")
    assert plan.mode == "joint" and plan.final == pytest.approx((R(-95), 0.0, 0.0))


def test_speed_caps_the_camera_and_duration_stretches() -> None:
    m = ptr()
    q = m.forward((R(60), R(-30), 0.0))
    for mode in ("orientation", "joint"):
        capped = plan_move(m, (0.0, 0.0, 0.0), q, mode=mode, speed=R(20))
        assert camera_speed(m, capped) <= R(20) * 1.01
        assert capped.duration > plan_move(m, (0.0, 0.0, 0.0), q, mode=mode).duration
        long = plan_move(m, (0.0, 0.0, 0.0), q, mode=mode, duration=capped.duration * 2)
        assert long.duration == pytest.approx(capped.duration * 2, rel=1e-6)
        with pytest.raises(MotionError, match="at least"):
            plan_move(m, (0.0, 0.0, 0.0), q, mode=mode, duration=0.01)


def test_unreachable_targets_and_goals_raise_before_planning() -> None:
    m = ptr(tilt=30)
    with pytest.raises(UnreachableError, match="tilt"):
        plan_move(m, (0.0, 0.0, 0.0), m.forward((0.0, R(60), 0.0)))
    with pytest.raises(UnreachableError, match=r"tilt 40\.0° is beyond its limit of 30\.0°"):
        plan_joint_move(m, (0.0, 0.0, 0.0), (0.0, R(40), 0.0))
    with pytest.raises(ValueError, match="path mode"):
        plan_move(m, (0.0, 0.0, 0.0), Quaternion.identity(), mode="fast")


def test_squad_passes_through_keyframes_with_continuous_angular_velocity() -> None:
    quats = [Quaternion.from_euler("ZYX", e, degrees=True)
             for e in [(0, 0, 0), (40, -20, 0), (80, 10, 5), (120, -30, 0)]]
    controls = squad_controls(quats)
    for i in range(3):
        assert squad(quats[i], quats[i + 1], controls[i], controls[i + 1], 0.0).same_rotation(
            quats[i], 1e-12)
        assert squad(quats[i], quats[i + 1], controls[i], controls[i + 1], 1.0).same_rotation(
            quats[i + 1], 1e-12)

    def omega(q0: Quaternion, q1: Quaternion, h: float) -> tuple[float, float, float]:
        axis, angle = (q0.conjugate() * q1).as_axis_angle()
        return axis[0] * angle / h, axis[1] * angle / h, axis[2] * angle / h

    h = 1e-5
    at = quats[1]
    before = omega(squad(quats[0], quats[1], controls[0], controls[1], 1 - h), at, h)
    after = omega(at, squad(quats[1], quats[2], controls[1], controls[2], h), h)
    jump = math.dist(before, after) / math.hypot(*before)
    # A chain of slerps turns about a new axis at once at the keyframe.
    slerp_before = omega(quats[0].slerp(quats[1], 1 - h), at, h)
    slerp_after = omega(at, quats[1].slerp(quats[2], h), h)
    assert jump < 1e-3 < math.dist(slerp_before, slerp_after) / math.hypot(*slerp_before)


def test_keyframe_plan_keeps_the_timing_and_the_limits() -> None:
    m = ptr()
    frames = [Keyframe(m.forward((0.0, 0.0, 0.0)), dwell=0.5),
              Keyframe(m.forward((R(45), R(-20), 0.0)), time=2.0),
              Keyframe(m.forward((R(90), R(10), 0.0)), time=2.0, dwell=1.0),
              Keyframe(m.forward((R(30), R(30), 0.0)), speed=R(30))]
    plan = plan_keyframes(m, (0.0, 0.0, 0.0), frames, HOLD)
    assert_within_limits(m, plan)
    angle_last = frames[2].orientation.angle_to(frames[3].orientation)
    assert plan.duration >= 0.5 + 2.0 + 2.0 + 1.0 + angle_last / R(30) - 1e-9
    for frame in frames:
        assert min(m.forward(j).angle_to(frame.orientation) for j in plan.joints) <= 1e-9
    assert plan.final == pytest.approx((R(30), R(30), 0.0), abs=1e-9)


def test_dwells_add_their_time_and_do_not_slow_the_moves() -> None:
    """A dwell is a pause at its keyframe: the plan takes the dwells longer than without
    them, plus only the stop and start at the dwelt keyframe."""
    m = ptr()
    frames = [Keyframe(m.forward((0.0, 0.0, 0.0)), dwell=0.5),
              Keyframe(m.forward((R(60), R(10), 0.0)), time=2.0),
              Keyframe(m.forward((R(20), R(-30), 0.0)), time=2.0, dwell=1.0),
              Keyframe(m.forward((0.0, 0.0, 0.0)), speed=R(40))]
    with_dwells = plan_keyframes(m, (0.0, 0.0, 0.0), frames, HOLD).duration
    without = plan_keyframes(m, (0.0, 0.0, 0.0),
                             [Keyframe(f.orientation, f.time, f.speed) for f in frames],
                             HOLD).duration
    assert 1.5 + without <= with_dwells <= 1.5 + without * 1.1


def test_keyframe_values_are_checked() -> None:
    with pytest.raises(ValueError, match="time"):
        Keyframe(Quaternion.identity(), time=-1.0)
    with pytest.raises(ValueError, match="dwell"):
        Keyframe(Quaternion.identity(), dwell=math.nan)
