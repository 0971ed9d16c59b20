"""Motion planning: paths in quaternion and joint space, timed to the limits."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalctl import GimbalModel, Joint, MotionError, Quaternion, UnreachableError
from gimbalctl.keyframes import Keyframe, plan_keyframes, squad, squad_controls
from gimbalctl.motion import Trajectory, plan_joint_move, plan_move

R = math.radians
SPEED, ACCEL = R(180), R(720)
HOLD = R(0.05)


def ptr(pan: float = 180, tilt: float = 120, roll: float = 90) -> GimbalModel:
    return GimbalModel([Joint("pan", "z", -R(pan), R(pan), SPEED, ACCEL),
                        Joint("tilt", "y", -R(tilt), R(tilt), SPEED, ACCEL),
                        Joint("roll", "x", -R(roll), R(roll), SPEED, ACCEL)])


def assert_within_limits(model: GimbalModel, plan: Trajectory) -> None:
    """Every sample inside the limits; speed and acceleration within bounds everywhere.

    Measured independently of the spline's own formulas: finite differences of
    the goals the control loop would stream, 1 ms apart.
    """
    for joints in plan.joints:
        assert model.within_limits(joints)
    dt = 1e-3
    goals = [plan.sample(k * dt) for k in range(round(plan.duration / dt) + 2)]
    for j, joint in enumerate(model.joints):
        path = [g[j] for g in goals]
        assert min(path) >= joint.min_rad - 1e-9 and max(path) <= joint.max_rad + 1e-9
        rates = [(b - a) / dt for a, b in itertools.pairwise(path)]
        accels = [(b - a) / dt for a, b in itertools.pairwise(rates)]
        assert all(abs(r) <= joint.max_speed * 1.01 for r in rates)
        assert all(abs(a) <= joint.max_accel * 1.02 for a in accels)
    assert plan.sample(plan.duration) == plan.final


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
    assert plan.joints[0] == pytest.approx(s)
    assert m.forward(plan.final).angle_to(q) <= 1e-9
    assert plan.sample(plan.duration) == plan.final and plan.sample(0.0) == plan.joints[0]
    assert_within_limits(m, plan)
    if plan.mode == "orientation":
        for joints, meant in zip(plan.joints, plan.quats, strict=True):
            assert m.forward(joints).angle_to(meant) <= HOLD + 1e-9


def test_auto_is_the_faster_of_the_two() -> None:
    m = ptr()
    start = (0.0, R(80), 0.0)
    q = m.forward((R(120), R(85), R(10)))
    durations = {mode: plan_move(m, start, q, mode=mode, hold_tolerance=HOLD).duration
                 for mode in ("orientation", "joint")}
    auto = plan_move(m, start, q, mode="auto", hold_tolerance=HOLD)
    assert auto.duration == min(durations.values())
    assert auto.mode == min(durations, key=lambda k: durations[k])


def test_a_pure_pan_takes_about_the_trapezoid_time() -> None:
    """90° at 180°/s and 720°/s²: a trapezoid takes 0.75 s; the smooth spline a little more."""
    m = ptr()
    plan = plan_joint_move(m, (0.0, 0.0, 0.0), (R(90), 0.0, 0.0))
    assert 0.75 <= plan.duration <= 0.75 * 1.1
    assert plan.peak_accels[0] == pytest.approx(ACCEL, rel=0.05)  # it uses the limit
    assert_within_limits(m, plan)


def test_path_through_the_lock_is_continuous_and_exact() -> None:
    """Tilt from 60° to 119° passes straight through gimbal lock (90°)."""
    m = ptr()
    start = (0.3, R(60), 0.1)
    q = m.forward((0.3, R(119), 0.1))
    plan = plan_move(m, start, q, mode="orientation", hold_tolerance=HOLD)
    assert_within_limits(m, plan)
    steps = [max(abs(a - b) for a, b in zip(p, n, strict=True))
             for p, n in zip(plan.joints, plan.joints[1:], strict=False)]
    assert max(steps) <= R(1.0) + 1e-12  # no branch flip, no snapping roll
    assert plan.final == pytest.approx((0.3, R(119), 0.1), abs=1e-9)


def test_passing_near_the_lock_slows_instead_of_jumping() -> None:
    """A roll of the camera next to the lock needs fast outer joints: the plan slows down."""
    m = ptr(roll=180)
    near = (0.0, R(87), 0.0)
    far = (0.0, R(20), 0.0)
    turn = Quaternion.from_axis_angle((0, 0, 1), R(40))  # base-frame pan of the camera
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
    capped = plan_move(m, (0.0, 0.0, 0.0), q, mode="orientation", speed=R(20))
    for a, b, t0, t1 in zip(capped.quats, capped.quats[1:], capped.times, capped.times[1:],
                            strict=False):
        assert a.angle_to(b) / (t1 - t0) <= R(20) * (1 + 1e-9)
    long = plan_move(m, (0.0, 0.0, 0.0), q, duration=capped.duration * 2)
    assert long.duration == pytest.approx(capped.duration * 2)
    with pytest.raises(MotionError, match="at least"):
        plan_move(m, (0.0, 0.0, 0.0), q, duration=0.01)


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


def test_keyframe_values_are_checked() -> None:
    with pytest.raises(ValueError, match="time"):
        Keyframe(Quaternion.identity(), time=-1.0)
    with pytest.raises(ValueError, match="dwell"):
        Keyframe(Quaternion.identity(), dwell=math.nan)
