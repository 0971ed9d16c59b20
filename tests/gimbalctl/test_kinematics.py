"""GimbalModel: forward kinematics and the gimbal-lock-aware solver.

The oracle for "nearest solution inside the limits" is a brute-force search
over scipy's Euler angles, both branches and every 2π copy.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gimbalctl import GimbalModel, Joint, Quaternion, UnreachableError, default_config
from gimbalctl.mechanism.kinematics import HOLD_BAND
from gimbalctl.orientation.quaternion import AXES, cross
from tests.gimbalctl.strategies import INTRINSIC, scipy_xyzw, unit_quaternions

TAU = 2 * math.pi
EXACT = 1e-9 + 1e-15  # rad: the solver's promise for forward(solve(q)), plus rounding


def model(seq: str, lo: Sequence[float] = (-TAU,) * 3, hi: Sequence[float] = (TAU,) * 3,
          speeds: Sequence[float] = (1.0, 1.0, 1.0)) -> GimbalModel:
    return GimbalModel([Joint(f"j{n}", axis.lower(), lo[n], hi[n], speeds[n])
                        for n, axis in enumerate(seq)])


def pan_tilt_roll(tilt_deg: float = 120.0) -> GimbalModel:
    t = math.radians(tilt_deg)
    return GimbalModel([Joint("pan", "z", -math.pi, math.pi, math.pi),
                        Joint("tilt", "y", -t, t, math.pi),
                        Joint("roll", "x", -math.pi, math.pi, math.pi)])


def move_time(a: Sequence[float], b: Sequence[float], m: GimbalModel) -> float:
    return max(abs(x - y) / j.max_speed for x, y, j in zip(a, b, m.joints, strict=True))


def oracle_best_time(m: GimbalModel, q: Quaternion, current: Sequence[float]) -> float:
    """The fastest move to any exact solution inside the limits (inf if none).

    scipy zeroes the third angle within 1e-7 rad of the lock, so its answers
    there count only when they are exact.
    """
    seq = m.sequence.text
    a1, a2, a3 = Rotation.from_quat(scipy_xyzw(q)).as_euler(seq, suppress_warnings=True)
    other = (a1 + math.pi, -a2 if m.sequence.proper else math.pi - a2, a3 + math.pi)
    best = math.inf
    for branch in ((a1, a2, a3), other):
        copies = [[v + k * TAU for k in range(-3, 4) if j.min_rad <= v + k * TAU <= j.max_rad]
                  for v, j in zip(branch, m.joints, strict=True)]
        for combo in itertools.product(*copies):
            if m.forward(combo).angle_to(q) <= EXACT:
                best = min(best, move_time(combo, current, m))
    return best


joint_values = st.floats(-3.0, 3.0)


@pytest.mark.parametrize("seq", INTRINSIC)
@given(a=joint_values, b=joint_values, c=joint_values)
def test_forward_is_the_intrinsic_sequence(seq: str, a: float, b: float, c: float) -> None:
    ref = Quaternion.from_xyzw(Rotation.from_euler(seq, [a, b, c]).as_quat())
    assert model(seq).forward((a, b, c)).same_rotation(ref, 1e-12)


@pytest.mark.parametrize("seq", INTRINSIC)
@given(q=unit_quaternions(), current=st.tuples(joint_values, joint_values, joint_values))
def test_solve_is_exact_and_nearest(seq: str, q: Quaternion,
                                    current: tuple[float, float, float]) -> None:
    m = model(seq, speeds=(0.5, 2.0, 1.0))
    joints = m.solve(q, current)
    assert m.forward(joints).angle_to(q) <= EXACT
    assert m.within_limits(joints)
    assert move_time(joints, current, m) <= oracle_best_time(m, q, current) + 1e-9


@pytest.mark.parametrize("seq", INTRINSIC)
@given(q=unit_quaternions(), current=st.tuples(joint_values, joint_values, joint_values),
       lo=st.tuples(*[st.floats(-TAU, 0.0)] * 3), hi=st.tuples(*[st.floats(0.0, TAU)] * 3),
       speeds=st.tuples(*[st.floats(0.2, 5.0)] * 3))
def test_solve_respects_any_limits(seq: str, q: Quaternion, current: tuple[float, float, float],
                                   lo: tuple[float, float, float], hi: tuple[float, float, float],
                                   speeds: tuple[float, float, float]) -> None:
    m = model(seq, lo, hi, speeds)
    best = oracle_best_time(m, q, current)
    try:
        joints = m.solve(q, current)
    except UnreachableError:
        assert best == math.inf
        return
    assert m.within_limits(joints)
    assert m.forward(joints).angle_to(q) <= EXACT
    assert move_time(joints, current, m) <= best + 1e-9


def speed_weighted(m: GimbalModel, joints: Sequence[float],
                   current: Sequence[float]) -> tuple[float, float]:
    """The solver's measure of a move: the slowest joint's time, then the sum of squares."""
    times = [abs(j - c) / joint.max_speed for j, c, joint in zip(joints, current, m.joints,
                                                                   strict=True)]
    return max(times), sum(t * t for t in times)


@st.composite
def targets_near_and_far(draw: st.DrawFn, m: GimbalModel) -> Quaternion:
    """Any orientation, or one whose middle joint is at, next to, or at the edge of the hold
    band around the lock (the places where the solver changes its way of working)."""
    if draw(st.booleans()):
        return draw(unit_quaternions())
    lock = draw(st.sampled_from(m.sequence.lock_middle))
    offset = draw(st.sampled_from([0.0, 1e-12, 1e-7, 1e-3, HOLD_BAND - 1e-9, HOLD_BAND,
                                   HOLD_BAND + 1e-9, 0.3]))
    side = draw(st.sampled_from([-1.0, 1.0]))
    a, c = draw(joint_values), draw(joint_values)
    scale = draw(st.sampled_from([1.0, 1e-3, 7.0]))  # solve needs no unit quaternion
    q = m.forward((a, lock + side * offset, c))
    return Quaternion(q.w * scale, q.x * scale, q.y * scale, q.z * scale)


@pytest.mark.parametrize("seq", INTRINSIC)
@given(data=st.data(), current=st.tuples(joint_values, joint_values, joint_values),
       lo=st.tuples(*[st.floats(-TAU, 0.0)] * 3), hi=st.tuples(*[st.floats(0.0, TAU)] * 3),
       speeds=st.tuples(*[st.floats(0.2, 5.0)] * 3),
       tolerance=st.sampled_from([1e-9, math.radians(0.05), 0.0]))
def test_the_common_case_answers_as_the_search_over_every_candidate(
        seq: str, data: st.DataObject, current: tuple[float, float, float],
        lo: tuple[float, float, float], hi: tuple[float, float, float],
        speeds: tuple[float, float, float], tolerance: float) -> None:
    """solve's written-out path (two branches, the faster one's limits) picks what the
    general search picks among every candidate, or refuses where it refuses."""
    m = model(seq, lo, hi, speeds)
    q = data.draw(targets_near_and_far(m))
    try:
        expected = m._solve_among_all(*m.sequence.angles_of(q.w, q.x, q.y, q.z), *current,
                                      tolerance)
    except UnreachableError:
        with pytest.raises(UnreachableError):
            m.solve(q, current, tolerance)
        return
    got = m.solve(q, current, tolerance)
    if max(abs(g - e) for g, e in zip(got, expected, strict=True)) > 1e-12:
        # Only a tie may be broken either way: both moves equally fast.
        assert speed_weighted(m, got, current) == pytest.approx(
            speed_weighted(m, expected, current), abs=1e-12)
    assert m.within_limits(got)


@pytest.mark.parametrize("seq", INTRINSIC)
@pytest.mark.parametrize("delta", [0.0, 1e-12, 1e-10, 1e-8, 1e-6, 1e-5])
@given(a=joint_values, c=joint_values,
       current=st.tuples(joint_values, joint_values, joint_values), side=st.sampled_from([-1, 1]))
def test_solve_is_exact_at_and_near_the_lock(seq: str, delta: float, a: float, c: float,
                                            current: tuple[float, float, float],
                                            side: int) -> None:
    m = model(seq)
    lock = m.sequence.lock_middle[0 if side > 0 else 1]
    q = m.forward((a, lock + side * delta, c))
    joints = m.solve(q, current)
    assert m.forward(joints).angle_to(q) <= EXACT
    assert m.lock_distance(joints) == pytest.approx(delta, abs=1e-7)


@pytest.mark.parametrize("seq", INTRINSIC)
def test_at_the_lock_the_coupled_turn_is_shared_by_speed(seq: str) -> None:
    """Only a1 ± a3 is defined at the lock: the outer joints share a small turn by speed.

    The library answer (scipy) instead snaps the third angle to zero, a jump.
    """
    m = model(seq, speeds=(1.0, 1.0, 3.0))
    lock = m.sequence.lock_middle[0]
    current = (0.7, lock, -0.4)
    q = m.forward((0.7 + 0.01, lock, -0.4))  # a small turn about the coupled axis
    joints = m.solve(q, current)
    assert m.forward(joints).angle_to(q) <= EXACT
    moved = [j - c for j, c in zip(joints, current, strict=True)]
    assert moved[1] == 0.0
    assert abs(moved[0]) == pytest.approx(0.0025, abs=1e-12)  # speed 1 of 1 + 3
    assert abs(moved[2]) == pytest.approx(0.0075, abs=1e-12)  # speed 3 of 1 + 3
    scipy_angles = Rotation.from_quat(scipy_xyzw(q)).as_euler(seq, suppress_warnings=True)
    assert scipy_angles[2] == 0.0


def test_at_the_lock_a_joint_at_its_limit_holds() -> None:
    """Roll pinned at its limit: pan takes the whole coupled turn."""
    m = GimbalModel([Joint("pan", "z", -math.pi, math.pi), Joint("tilt", "y", -2, 2),
                     Joint("roll", "x", -0.4, 0.4)])
    current = (0.7, math.pi / 2, 0.4)
    q = m.forward((0.7, math.pi / 2, 0.45))  # needs roll past its limit, or pan instead
    joints = m.solve(q, current)
    assert m.forward(joints).angle_to(q) <= EXACT
    assert joints[2] == 0.4 and joints[1] == current[1]
    assert joints[0] == pytest.approx(0.7 - 0.05, abs=1e-12)


@pytest.mark.parametrize("seq", INTRINSIC)
def test_path_through_the_lock_moves_continuously(seq: str) -> None:
    """A fine sweep of the middle joint across the lock, every joint moving a little."""
    m = pan_tilt_roll() if seq == "ZYX" else model(seq)
    lock = m.sequence.lock_middle[0]
    n = 4000
    span = math.radians(30)
    path = [(0.5 + 0.2 * i / n, lock - span + 2 * span * i / n, -0.3 + 0.1 * i / n)
            for i in range(n + 1)]
    assert any(abs(p[1] - lock) < 1e-15 for p in path)  # one sample exactly at the lock
    current = path[0]
    largest = [0.0, 0.0, 0.0]
    for pose in path[1:]:
        joints = m.solve(m.forward(pose), current)
        assert m.forward(joints).angle_to(m.forward(pose)) <= EXACT
        largest = [max(big, abs(j - c)) for big, j, c in zip(largest, joints, current,
                                                               strict=True)]
        current = joints
    # No joint steps by more than the whole mechanism moves along the path per
    # sample; a branch flip or a snapping roll would step by degrees.
    path_step = 0.2 / n + 2 * span / n + 0.1 / n
    assert max(largest) <= path_step, largest
    assert current == pytest.approx(path[-1], abs=1e-9)


def test_tilt_past_ninety_keeps_the_branch() -> None:
    """Tilting over the top (tilt beyond 90°) must not flip pan and roll by 180°."""
    m = pan_tilt_roll(tilt_deg=150)
    current = (math.radians(30), math.radians(60), math.radians(10))
    for tilt in range(61, 121):
        target = m.forward((math.radians(30), math.radians(tilt), math.radians(10)))
        current = m.solve(target, current)
    assert [math.degrees(v) for v in current] == pytest.approx([30, 120, 10], abs=1e-9)


def test_a_target_in_the_rounding_slack_of_a_limit_is_clamped_not_reached_the_other_way(
        ) -> None:
    """A target a hair past roll's limit (inside the limits' rounding slack): the roll
    stops at its limit, as the general search has it, rather than pan and roll turning
    half a turn to the other exact solution."""
    m = GimbalModel([Joint("pan", "z", -TAU, TAU), Joint("tilt", "y", -math.pi, math.pi),
                     Joint("roll", "x", -math.pi, 0.2)])
    target = m.forward((0.5, 1.0, 0.2 + 5e-10))
    current = (0.4, 0.9, 0.1)
    expected = m._solve_among_all(*m.sequence.angles_of(*target), *current, 1e-9)
    assert m.solve(target, current) == pytest.approx(expected, abs=1e-12)
    assert m.solve(target, current) == pytest.approx((0.5, 1.0, 0.2), abs=1e-12)


def test_nearest_copy_for_multi_turn_pan() -> None:
    m = GimbalModel([Joint("pan", "z", -3 * math.pi, 3 * math.pi),
                     Joint("tilt", "y", -2, 2), Joint("roll", "x", -2, 2)])
    target = m.forward((0.1, 0.2, 0.3))
    assert m.solve(target, (TAU + 0.05, 0.2, 0.3))[0] == pytest.approx(TAU + 0.1)
    assert m.solve(target, (-TAU, 0.2, 0.3))[0] == pytest.approx(-TAU + 0.1)


def test_speed_weighting_prefers_the_fast_joints() -> None:
    """Home from (150°, 60°, 0°): pan 150° directly, or pan 30° with tilt 120° and roll 180°."""
    def build(pan_speed: float) -> GimbalModel:
        return GimbalModel([Joint("pan", "z", -math.pi, math.pi, pan_speed),
                            Joint("tilt", "y", -math.pi, math.pi, 1.0),
                            Joint("roll", "x", -math.pi, math.pi, 1.0)])
    target = Quaternion.identity()
    current = (math.radians(150), math.radians(60), 0.0)
    slow_pan = [math.degrees(a) for a in build(0.1).solve(target, current)]
    fast_pan = [math.degrees(a) for a in build(10.0).solve(target, current)]
    assert fast_pan == pytest.approx([0, 0, 0], abs=1e-9)
    assert slow_pan[0] == pytest.approx(180) and slow_pan[1] == pytest.approx(180)
    assert abs(slow_pan[2]) == pytest.approx(180)


def test_unreachable_names_axis_angle_and_limit() -> None:
    m = GimbalModel([Joint("pan", "z", -math.pi, math.pi),
                     Joint("tilt", "y", math.radians(-30), math.radians(30)),
                     Joint("roll", "x", math.radians(-20), math.radians(20))])
    target = m.forward((0.0, math.radians(60), 0.0))
    with pytest.raises(UnreachableError) as info:
        m.solve(target)
    err = info.value
    assert err.axis == "tilt"
    assert err.angle_deg == pytest.approx(60.0)
    assert err.limit_deg == pytest.approx(30.0)
    assert "tilt" in str(err) and "60.0°" in str(err) and "30.0°" in str(err)
    assert isinstance(err, ValueError)


def test_solve_normalises_and_refuses_bad_input() -> None:
    m = pan_tilt_roll()
    q = m.forward((0.2, 0.3, 0.4))
    assert m.solve(q * 5.0) == pytest.approx(m.solve(q), abs=1e-12)
    with pytest.raises(ValueError, match="zero quaternion"):
        m.solve(Quaternion(0, 0, 0, 0))
    with pytest.raises(ValueError, match="finite"):
        m.solve(q, (0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match="3 joint angles"):
        m.forward((0.0, 0.0))


def test_model_refuses_bad_mechanisms() -> None:
    with pytest.raises(ValueError, match="adjacent"):
        GimbalModel([Joint("a", "z", -1, 1), Joint("b", "z", -1, 1), Joint("c", "x", -1, 1)])
    with pytest.raises(ValueError, match="three joints"):
        GimbalModel([Joint("a", "z", -1, 1)])
    with pytest.raises(ValueError, match="optical axis"):  # a head whose camera joint rolls
        GimbalModel([Joint("a", "z", -1, 1), Joint("b", "x", -1, 1)])
    with pytest.raises(ValueError, match="one circle"):
        GimbalModel([Joint("a", "y", -1, 1), Joint("b", "y", -1, 1)])
    with pytest.raises(ValueError, match="not a range"):
        GimbalModel([Joint("a", "z", 1, -1), Joint("b", "y", -1, 1), Joint("c", "x", -1, 1)])


def test_loose_tolerance_holds_the_outer_joint_near_the_lock() -> None:
    """With an orientation allowance (as a motion planner uses), pan stays put at 89.99°."""
    m = pan_tilt_roll()
    current = (0.5, math.radians(89.99), 0.0)
    # Same pan - roll as now (the camera barely moved), a different split.
    target = m.forward((0.5 + math.pi / 2, math.radians(89.99), math.pi / 2))
    exact = m.solve(target, current)
    loose = m.solve(target, current, tolerance=math.radians(0.05))
    assert abs(exact[0] - current[0]) > 1.0  # exactness needs a big pan swing
    assert loose[0] == current[0] and loose[2] == pytest.approx(0.0, abs=1e-12)
    assert m.forward(loose).angle_to(target) <= math.radians(0.05)


def test_model_from_config_uses_the_axes_in_order() -> None:
    config = default_config()
    model = GimbalModel.from_config(config)
    assert model.sequence.text == config.sequence
    assert model.names == tuple(a.name for a in config.axes)



def test_with_an_allowance_a_path_skimming_the_lock_never_steps() -> None:
    """Passing 0.02° from the lock with 0.05° allowed: the joints move without a jump.

    Next to the lock the allowed family of solutions shrinks fast, so the
    joints may have to turn much faster than the camera; but every step
    shrinks below a degree when the camera step is made small enough.  (Pan
    turns past 180° on the way, so it gets a multi-turn range.)
    """
    m = GimbalModel([Joint("pan", "z", -1.5 * math.pi, 1.5 * math.pi, math.pi),
                     Joint("tilt", "y", math.radians(-120), math.radians(120), math.pi),
                     Joint("roll", "x", -1.5 * math.pi, 1.5 * math.pi, math.pi)])
    start = m.forward((math.radians(20.04), math.radians(60.03), math.radians(10.02)))
    target = m.forward((math.radians(20), math.radians(119), math.radians(10)))
    allowance = math.radians(0.05)

    def solve(f: float, near: tuple[float, float, float]) -> tuple[float, float, float]:
        q = start.slerp(target, f)
        joints = m.solve(q, near, tolerance=allowance)
        assert m.forward(joints).angle_to(q) <= allowance + 1e-12
        return joints

    def step(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
        return max(abs(x - y) for x, y in zip(a, b, strict=True))

    f, current, h = 0.0, m.solve(start), 1e-3
    while f < 1.0:
        nxt = min(1.0, f + h)
        joints = solve(nxt, current)
        if step(joints, current) > math.radians(1.0):
            assert h > 1e-12, f"a jump of {math.degrees(step(joints, current)):.1f}° at {f}"
            h /= 2
            continue
        f, current, h = nxt, joints, min(1e-3, 2 * h)
    # Skimming the lock swung the outer joints round, onto the other branch: the
    # exact solution there is a hair away, not a flip.
    exact = m.solve(target, current)
    assert step(exact, current) < math.radians(0.5)
    assert m.forward(exact).angle_to(target) <= 1e-9


@pytest.mark.parametrize("seq", INTRINSIC)
@given(a=joint_values, b=joint_values, c=joint_values, near=joint_values)
def test_held_is_exact_where_the_held_first_joint_can_reach(seq: str, a: float, b: float,
                                                            c: float, near: float) -> None:
    # Whatever the middle and third joints are now, with the first held where it puts
    # the target in reach, the other two get it there exactly.
    m = model(seq)
    target = m.forward((a, b, c))
    held = m.held(target, (a, near, -near))
    assert held is not None and held[0] == a
    assert m.forward(held).angle_to(target) <= 1e-9


@pytest.mark.parametrize("seq", INTRINSIC)
@given(a=joint_values, b=joint_values, c=joint_values, off=st.floats(-0.3, 0.3))
def test_held_is_no_worse_than_any_middle_and_third(seq: str, a: float, b: float, c: float,
                                                    off: float) -> None:
    # The first joint held off where the target needs it: no other middle or third angle
    # does better than held's (it takes the best turn of the last axis, then its twist).
    m = model(seq)
    target = m.forward((a, b, c))
    held = m.held(target, (a + off, b, c))
    assert held is not None
    error = m.forward(held).angle_to(target)
    for db, dc in itertools.product((-0.05, 0.0, 0.05), repeat=2):
        assert error <= m.forward((a + off, held[1] + db, held[2] + dc)).angle_to(target) + 1e-9


@pytest.mark.parametrize("seq", INTRINSIC)
@given(first=st.floats(-3.0, 3.0), miss=st.floats(-0.02, 0.02))
def test_across_a_path_by_the_lock_held_misses_it_by_its_distance(seq: str, first: float,
                                                                  miss: float) -> None:
    # The camera turning about the middle joint's axis (as set by the first joint at
    # `first`) passes through the lock; tipped by `miss` towards the first joint's axis, it
    # passes about that far from it.  Across that turn, held follows it all along, off by
    # no more than the miss.
    m = model(seq)
    e1, e2, _ = (AXES[i] for i in m.sequence.axes)
    start = m.forward((first, m.sequence.lock_middle[0] - 0.3, 0.0))
    middle_axis = m.forward((first, 0.0, 0.0)).rotate(e2)
    spin = Quaternion.from_axis_angle(cross(middle_axis, e1), miss).rotate(middle_axis)
    pan = m.across(spin, first + 0.2)
    assert pan is not None
    for k in range(13):
        q = Quaternion.from_axis_angle(spin, 0.05 * k) * start
        held = m.held(q, (pan, 0.0, 0.0))
        assert held is not None
        assert m.forward(held).angle_to(q) <= 2.0 * abs(miss) + 1e-7
