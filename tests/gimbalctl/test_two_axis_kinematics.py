"""GimbalModel of a two-axis head: the solver points the optical axis, scipy as the oracle.

A head is the three-axis mechanism with a free roll about the optical axis (camera x):
``solve`` gives the two driven joints and that free roll, which is the roll residual.
Checked for every accepted pair, pan-tilt (z, y), tilt-pan (y, z) and the x-first pairs,
against scipy's rotations: the optical axis of ``camera(solve(q))`` is q's, the residual
is the signed twist about it from the achieved orientation to q, both branches are found,
the nearest is taken, and the joint limits hold.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gimbalctl import GimbalModel, Joint, Quaternion, UnreachableError, load_config
from gimbalctl.mechanism.kinematics import FREE_ROLL
from tests.gimbalctl.strategies import scipy_xyzw, unit_quaternions
from tests.gimbalctl.test_kinematics import EXACT, move_time, oracle_best_time

TAU = 2 * math.pi
PAIRS = ["zy", "yz", "xy", "xz"]
CONFIGS = ["configs/pan-tilt-xl430.toml", "configs/pan-tilt-sts3215.toml"]
joint_values = st.floats(-3.0, 3.0)
currents = st.tuples(joint_values, joint_values, joint_values)


def head(pair: str, lo: Sequence[float] = (-TAU, -TAU), hi: Sequence[float] = (TAU, TAU),
         speeds: Sequence[float] = (1.0, 1.0)) -> GimbalModel:
    return GimbalModel([Joint(f"j{n}", axis, lo[n], hi[n], speeds[n])
                        for n, axis in enumerate(pair)])


def optical_axis(q: Quaternion) -> np.ndarray:
    """The target's optical axis in the base frame, by scipy."""
    return Rotation.from_quat(scipy_xyzw(q)).apply([1.0, 0.0, 0.0])


def camera_rotation(pair: str, joints: Sequence[float]) -> Rotation:
    """The camera's own orientation at the driven joints, by scipy (intrinsic)."""
    return Rotation.from_euler(pair.upper(), joints[:2])


def residual_of(pair: str, joints: Sequence[float], q: Quaternion) -> float:
    """The signed twist about the optical axis from the camera at ``joints`` to ``q``
    (radians within ±π), by scipy; the two must share their optical axis."""
    twist = (camera_rotation(pair, joints).inv() * Rotation.from_quat(scipy_xyzw(q))).as_rotvec()
    assert math.hypot(twist[1], twist[2]) < 1e-7  # a turn about camera x alone
    return float(twist[0])


def angle_between(u: Sequence[float], v: Sequence[float]) -> float:
    """The angle between two directions (atan2: exact near 0, where acos is not)."""
    return math.atan2(float(np.linalg.norm(np.cross(u, v))), float(np.dot(u, v)))


def wrapped(angle: float) -> float:
    return (angle + math.pi) % TAU - math.pi


def test_a_head_is_the_pair_with_a_free_roll_about_the_optical_axis() -> None:
    m = head("zy", speeds=(1.0, 2.0))
    assert m.two_axis and m.driven == 2 and m.names == ("j0", "j1")
    assert m.sequence.text == "ZYX"
    free = m.joints[2]
    assert free.name == FREE_ROLL and free.axis == "x"
    assert free.max_speed == pytest.approx(20 * 2.0)  # never sets a move's pace
    assert head("xy").sequence.text == "XYX"  # the x-first pairs are proper Euler


@pytest.mark.parametrize("pair", PAIRS)
@given(a=joint_values, b=joint_values, c=joint_values)
def test_forward_with_two_joints_is_the_camera_and_with_three_the_target(
        pair: str, a: float, b: float, c: float) -> None:
    m = head(pair)
    camera = Quaternion.from_xyzw(camera_rotation(pair, (a, b)).as_quat())
    assert m.forward((a, b)).same_rotation(camera, 1e-12)
    assert m.camera((a, b, c)).same_rotation(camera, 1e-12)
    target = Rotation.from_euler(pair.upper() + "X", [a, b, c])
    assert m.forward((a, b, c)).same_rotation(Quaternion.from_xyzw(target.as_quat()), 1e-12)
    assert m.roll_residual((a, b, c)) == pytest.approx(wrapped(c), abs=1e-15)


@pytest.mark.parametrize("pair", PAIRS)
@given(q=unit_quaternions(), current=currents)
def test_solve_points_the_optical_axis_exactly_and_reports_the_twist(
        pair: str, q: Quaternion, current: tuple[float, float, float]) -> None:
    m = head(pair, speeds=(0.5, 2.0))
    joints = m.solve(q, current)
    assert angle_between(m.pointing(joints), optical_axis(q)) <= EXACT
    assert angle_between(camera_rotation(pair, joints).apply([1.0, 0.0, 0.0]),
                         optical_axis(q)) <= EXACT
    # The twist the head cannot give, signed: the target is the camera rolled by it.
    assert wrapped(m.roll_residual(joints) - residual_of(pair, joints, q)) == pytest.approx(
        0.0, abs=1e-7)
    assert abs(m.roll_residual(joints)) <= math.pi
    assert m.within_limits(joints)


@pytest.mark.parametrize("pair", PAIRS)
@given(q=unit_quaternions(), current=currents)
def test_solve_takes_the_fastest_of_every_exact_solution(
        pair: str, q: Quaternion, current: tuple[float, float, float]) -> None:
    """Nearest by the head's own joints: the free roll, twenty times as fast, costs
    little, so a branch is not taken for the roll's sake."""
    m = head(pair, speeds=(0.5, 2.0))
    joints = m.solve(q, current)
    assert m.forward(joints).angle_to(q) <= EXACT
    assert move_time(joints, current, m) <= oracle_best_time(m, q, current) + 1e-9


@pytest.mark.parametrize("pair", PAIRS)
@given(q=unit_quaternions(), current=st.tuples(joint_values, joint_values))
def test_a_current_of_the_two_driven_joints_is_taken_with_no_roll(
        pair: str, q: Quaternion, current: tuple[float, float]) -> None:
    m = head(pair)
    assert m.solve(q, current) == m.solve(q, (*current, 0.0))


@pytest.mark.parametrize("pair", PAIRS)
@given(a=st.floats(-3.0, 3.0), b=st.floats(-3.0, 3.0), c=st.floats(-3.0, 3.0),
       off=st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)))
def test_both_branches_point_the_same_way_half_a_turn_of_roll_apart(
        pair: str, a: float, b: float, c: float, off: tuple[float, float]) -> None:
    """Every direction has two ways to point at it, (a, b) and (a + π, mirror - b): from
    near either, the solver keeps to it, and their residuals differ by half a turn."""
    m = head(pair, speeds=(1.0, 1.0))
    mirror = 0.0 if m.sequence.proper else math.pi
    other = (a + math.pi, mirror - b, c + math.pi)
    if min(m.lock_distance((a, b, c)), m.lock_distance(other)) < 0.05:
        return  # by the lock the branches meet: there the solver shares the coupled turn
    q = m.forward((a, b, c))
    for branch in ((a, b, c), other):
        near = (branch[0] + off[0], branch[1] + off[1], branch[2])
        joints = m.solve(q, near)
        assert joints[:2] == pytest.approx(branch[:2], abs=1e-9)
        assert angle_between(m.pointing(joints), optical_axis(q)) <= EXACT
    first, second = m.solve(q, (a, b)), m.solve(q, other[:2])
    assert abs(wrapped(m.roll_residual(first) - m.roll_residual(second))) == pytest.approx(
        math.pi, abs=1e-9)


@pytest.mark.parametrize("pair", PAIRS)
@given(q=unit_quaternions(), current=st.tuples(joint_values, joint_values),
       lo=st.tuples(st.floats(-TAU, 0.0), st.floats(-TAU, 0.0)),
       hi=st.tuples(st.floats(0.0, TAU), st.floats(0.0, TAU)),
       speeds=st.tuples(st.floats(0.2, 5.0), st.floats(0.2, 5.0)))
def test_solve_respects_any_limits_of_the_driven_joints(
        pair: str, q: Quaternion, current: tuple[float, float],
        lo: tuple[float, float], hi: tuple[float, float],
        speeds: tuple[float, float]) -> None:
    m = head(pair, lo, hi, speeds)
    start = (*current, 0.0)
    best = oracle_best_time(m, q, start)
    try:
        joints = m.solve(q, start)
    except UnreachableError as exc:
        assert best == math.inf
        assert exc.axis in m.names  # the free roll is never what blocks
        return
    assert m.within_limits(joints)
    assert angle_between(m.pointing(joints), optical_axis(q)) <= EXACT
    assert move_time(joints, start, m) <= best + 1e-9


@pytest.mark.parametrize("pair", PAIRS)
def test_a_path_through_the_keyhole_moves_the_joints_continuously(pair: str) -> None:
    """The pointing swept straight across the keyhole (the optical axis along the base
    joint's axis), the target's roll turning a little: no joint steps by more than the
    whole mechanism moves per sample, though the pan is undefined at the keyhole."""
    m = head(pair)
    lock = m.sequence.lock_middle[0]
    n, span = 4000, math.radians(30)
    path = [(0.5 + 0.2 * i / n, lock - span + 2 * span * i / n, -0.3 + 0.1 * i / n)
            for i in range(n + 1)]
    current = path[0]
    largest = 0.0
    for pose in path[1:]:
        q = m.forward(pose)
        joints = m.solve(q, current)
        assert angle_between(m.pointing(joints), optical_axis(q)) <= EXACT
        largest = max(largest, *(abs(j - c) for j, c in zip(joints, current, strict=True)))
        current = joints
    assert largest <= 0.2 / n + 2 * span / n + 0.1 / n
    assert current == pytest.approx(path[-1], abs=1e-9)


@pytest.mark.parametrize("path", CONFIGS)
def test_the_shipped_heads_reach_the_zenith_and_refuse_past_their_limits(path: str) -> None:
    """Both shipped heads look straight up (tilt -90°) within their limits, from any pan;
    below the tilt's lower stop they refuse, naming the tilt."""
    m = GimbalModel.from_config(load_config(path))
    tilt = m.joints[1]
    for pan in (-170.0, -30.0, 0.0, 45.0, 170.0):
        look_up = Quaternion.from_euler("ZYX", (pan, -90.0, 0.0), degrees=True)
        joints = m.solve(look_up, (math.radians(pan), 0.0, 0.0))
        assert m.within_limits(joints)
        assert m.pointing(joints) == pytest.approx((0.0, 0.0, 1.0), abs=1e-9)
    below = Quaternion.from_euler("ZYX", (0.0, math.degrees(tilt.max_rad) + 5.0, 0.0),
                                  degrees=True)
    if math.degrees(tilt.max_rad) + 5.0 < 90.0:  # else the other branch reaches it
        with pytest.raises(UnreachableError) as info:
            m.solve(below)
        assert info.value.axis == "tilt"


def test_next_to_the_keyhole_an_allowance_holds_the_pan() -> None:
    """0.01° from the zenith, a target a quarter turn round in azimuth: pointing it exactly
    swings the pan 90°; with an allowance (as the planner and tracker give) the pan stays
    and the tilt and the free roll take it, the optical axis within the allowance."""
    m = GimbalModel.from_config(load_config(CONFIGS[0]))
    current = (0.5, math.radians(-89.99), 0.0)
    target = m.forward((0.5 + math.pi / 2, math.radians(-89.99), 0.3))
    exact = m.solve(target, current)
    loose = m.solve(target, current, tolerance=math.radians(0.05))
    assert abs(exact[0] - current[0]) > 1.0
    assert loose[0] == current[0]
    assert angle_between(m.pointing(loose), target.rotate((1.0, 0.0, 0.0))) <= math.radians(0.05)
