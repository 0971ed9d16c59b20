"""Quaternion algebra and conversions, with scipy's Rotation as the oracle."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from gimbalctl import EulerSequence, Quaternion
from tests.gimbalctl.strategies import (
    SEQUENCES,
    angles,
    scipy_xyzw,
    unit_quaternions,
    vectors,
)

QI, QJ, QK = Quaternion(0, 1, 0, 0), Quaternion(0, 0, 1, 0), Quaternion(0, 0, 0, 1)
ONE = Quaternion.identity()


def close(a: Quaternion, b: Quaternion, tol: float = 1e-12) -> bool:
    return max(abs(p - q) for p, q in zip(a.as_wxyz(), b.as_wxyz(), strict=True)) <= tol


# -- algebra ------------------------------------------------------------------

def test_hamilton_units() -> None:
    assert QI * QJ == QK and QJ * QK == QI and QK * QI == QJ
    assert QJ * QI == -QK
    assert QI * QI == QJ * QJ == QK * QK == QI * QJ * QK == -ONE


@given(unit_quaternions(), unit_quaternions())
def test_product_composes_rotations_like_scipy(p: Quaternion, q: Quaternion) -> None:
    ours = p * q
    ref = Rotation.from_quat(scipy_xyzw(p)) * Rotation.from_quat(scipy_xyzw(q))
    assert ours.same_rotation(Quaternion.from_xyzw(ref.as_quat()), 1e-12)


@given(unit_quaternions(), unit_quaternions(), unit_quaternions(), st.floats(0.1, 5))
def test_algebra_laws(p: Quaternion, q: Quaternion, r: Quaternion, k: float) -> None:
    p = p * k  # the laws hold for any quaternion, not only unit ones
    assert close((p * q) * r, p * (q * r), 1e-12)
    assert math.isclose((p * q).norm(), p.norm() * q.norm(), rel_tol=1e-12)
    assert close((p * q).conjugate(), q.conjugate() * p.conjugate(), 1e-12)
    assert close(p * p.inverse(), ONE, 1e-12) and close(p.inverse() * p, ONE, 1e-12)
    assert close(p + q - q, p, 1e-12) and close(2 * p, p + p, 1e-12) and close(p / 2, 0.5 * p)
    assert close(p * (q + r), p * q + p * r, 1e-12)


def test_conjugate_norm_inverse_values() -> None:
    q = Quaternion(1, 2, 3, 4)
    assert q.conjugate() == Quaternion(1, -2, -3, -4)
    assert q.norm() == math.sqrt(30)
    assert close(q.inverse(), Quaternion(1 / 30, -2 / 30, -3 / 30, -4 / 30), 1e-15)


# -- rotation of vectors ------------------------------------------------------

@given(unit_quaternions(), vectors)
def test_rotate_matches_scipy_apply(q: Quaternion, v: tuple[float, float, float]) -> None:
    ref = Rotation.from_quat(scipy_xyzw(q)).apply(v)
    assert max(abs(a - b) for a, b in zip(q.rotate(v), ref, strict=True)) <= 1e-12 * (1 + max(
        abs(c) for c in v))


@given(unit_quaternions(), vectors, st.floats(0.01, 100))
def test_rotate_is_q_p_q_inverse_for_any_norm(q: Quaternion, v: tuple[float, float, float],
                                              scale: float) -> None:
    q = q * scale
    sandwich = q * Quaternion(0, *v) * q.inverse()
    rotated = q.rotate(v)
    tol = 1e-11 * (1 + max(abs(c) for c in v))
    assert abs(sandwich.w) <= tol
    assert max(abs(a - b) for a, b in zip(rotated, (sandwich.x, sandwich.y, sandwich.z),
                                          strict=True)) <= tol


# -- conversions --------------------------------------------------------------

@given(unit_quaternions())
def test_matrix_round_trip_and_scipy(q: Quaternion) -> None:
    m = q.as_matrix()
    ref = Rotation.from_quat(scipy_xyzw(q)).as_matrix()
    assert max(abs(m[r][c] - ref[r][c]) for r in range(3) for c in range(3)) <= 1e-14
    assert Quaternion.from_matrix(m).same_rotation(q, 1e-12)


@given(vectors.filter(lambda v: math.hypot(*v) > 1e-3), st.floats(-1e-6, 1e-6))
def test_from_matrix_near_half_turn(axis: tuple[float, float, float], eps: float) -> None:
    q = Quaternion.from_axis_angle(axis, math.pi - abs(eps))
    assert Quaternion.from_matrix(q.as_matrix()).same_rotation(q, 1e-12)


@given(vectors.filter(lambda v: math.hypot(*v) > 1e-3), angles)
def test_axis_angle_against_rotvec(axis: tuple[float, float, float], angle: float) -> None:
    n = math.hypot(*axis)
    ref = Rotation.from_rotvec([a / n * angle for a in axis])
    q = Quaternion.from_axis_angle(axis, angle)
    assert q.same_rotation(Quaternion.from_xyzw(ref.as_quat()), 1e-12)
    back_axis, back_angle = q.as_axis_angle()
    assert math.isclose(back_angle, abs(angle), abs_tol=1e-12)
    assert Quaternion.from_axis_angle(back_axis, back_angle).same_rotation(q, 1e-12)


def test_axis_angle_degrees() -> None:
    q = Quaternion.from_axis_angle((0, 0, 2), 90, degrees=True)
    assert max(abs(a - b) for a, b in zip(q.rotate((1, 0, 0)), (0, 1, 0), strict=True)) < 1e-15
    assert math.isclose(q.as_axis_angle(degrees=True)[1], 90.0)


@pytest.mark.parametrize("seq", SEQUENCES)
@given(q=unit_quaternions())
def test_as_euler_matches_scipy(seq: str, q: Quaternion) -> None:
    ours = q.as_euler(seq)
    ref = Rotation.from_quat(scipy_xyzw(q)).as_euler(seq, suppress_warnings=True)
    # Away from the lock (scipy's 1e-7 band) the angles themselves agree.
    if Quaternion.from_euler(seq, ours).same_rotation(q) and min(
            abs(ref[1] - lock) for lock in (-math.pi / 2, 0, math.pi / 2, math.pi)) > 1e-6:
        for a, b in zip(ours, ref, strict=True):
            assert abs(math.remainder(a - b, 2 * math.pi)) <= 1e-9
    assert Quaternion.from_euler(seq, ours).same_rotation(q, 1e-12)


@pytest.mark.parametrize("seq", SEQUENCES)
@given(a=angles, b=angles, c=angles)
def test_from_euler_matches_scipy(seq: str, a: float, b: float, c: float) -> None:
    ref = Quaternion.from_xyzw(Rotation.from_euler(seq, [a, b, c]).as_quat())
    assert Quaternion.from_euler(seq, (a, b, c)).same_rotation(ref, 1e-12)
    deg = Quaternion.from_euler(seq, [math.degrees(v) for v in (a, b, c)], degrees=True)
    assert deg.same_rotation(ref, 1e-12)


@pytest.mark.parametrize("seq", SEQUENCES)
@pytest.mark.parametrize("delta", [0.0, 1e-12, 1e-9, 1e-7, 1e-5])
def test_as_euler_exact_at_and_near_lock(seq: str, delta: float) -> None:
    lock = math.pi / 2 if seq[0].lower() != seq[2].lower() else 0.0
    for a, c in [(0.3, 0.2), (-2.9, 1.4), (3.0, -3.0)]:
        q = Quaternion.from_euler(seq, (a, lock - delta, c))
        assert Quaternion.from_euler(seq, q.as_euler(seq)).same_rotation(q, 1e-12)


@pytest.mark.parametrize("seq", SEQUENCES)
@given(q=unit_quaternions(), lock_joints=st.tuples(angles, angles),
       at_lock=st.booleans(), scale=st.sampled_from([1.0, 1e-3, 7.0]))
def test_the_solvers_conversion_is_as_euler_before_the_wrap(
        seq: str, q: Quaternion, lock_joints: tuple[float, float], at_lock: bool,
        scale: float) -> None:
    """EulerSequence.angles_of (what the joint solver calls) gives the same middle angle as
    as_euler and outer angles that differ by whole turns at most, for any orientation,
    exactly singular ones included, and any scale."""
    sequence = EulerSequence.parse(seq)
    if at_lock:
        q = Quaternion.from_euler(seq, (lock_joints[0], sequence.lock_middle[0],
                                        lock_joints[1]))
    scaled = q * scale
    raw = sequence.angles_of(scaled.w, scaled.x, scaled.y, scaled.z)
    wrapped = scaled.as_euler(seq)
    assert raw[1] == wrapped[1]
    for r, w in ((raw[0], wrapped[0]), (raw[2], wrapped[2])):
        assert -2 * math.pi <= r <= 2 * math.pi
        assert min(abs(r - w - k * 2 * math.pi) for k in (-1, 0, 1)) <= 1e-15
    assert Quaternion.from_euler(seq, raw).same_rotation(q, 1e-12)


def test_as_euler_ranges_and_degrees() -> None:
    q = Quaternion.from_euler("ZYX", (170, 80, -170), degrees=True)
    assert all(math.isclose(a, b, abs_tol=1e-9) for a, b in zip(
        q.as_euler("ZYX", degrees=True), (170, 80, -170), strict=True))
    assert q.as_euler("ZYZ")[1] >= 0.0


def test_orientation_inputs_are_normalised() -> None:
    q = Quaternion.from_euler("ZYX", (0.4, -0.3, 0.2))
    assert (q * 3.0).as_euler("ZYX") == pytest.approx(q.as_euler("ZYX"), abs=1e-14)
    flat = [v for row in q.as_matrix() for v in row]
    assert [v for row in (q * 0.2).as_matrix() for v in row] == pytest.approx(flat, abs=1e-14)


def test_xyzw_round_trip() -> None:
    q = Quaternion(0.1, 0.2, 0.3, 0.4)
    assert q.as_xyzw() == (0.2, 0.3, 0.4, 0.1)
    assert Quaternion.from_xyzw(q.as_xyzw()) == q
    assert tuple(q) == (0.1, 0.2, 0.3, 0.4)


# -- slerp and angles between orientations -----------------------------------

@given(unit_quaternions(), unit_quaternions(), st.floats(0, 1))
def test_slerp_matches_scipy(p: Quaternion, q: Quaternion, t: float) -> None:
    ref = Slerp([0, 1], Rotation.from_quat([scipy_xyzw(p), scipy_xyzw(q)]))([t])[0]
    assert p.slerp(q, t).same_rotation(Quaternion.from_xyzw(ref.as_quat()), 1e-9)


@given(unit_quaternions(), unit_quaternions())
def test_slerp_takes_the_short_arc(p: Quaternion, q: Quaternion) -> None:
    mid = p.slerp(-q, 0.5)
    assert math.isclose(p.angle_to(mid), 0.5 * p.angle_to(q), abs_tol=1e-9)
    assert p.slerp(q, 0).same_rotation(p) and p.slerp(q, 1).same_rotation(q)


@pytest.mark.parametrize("angle", [0.0, 1e-15, 1e-12, 1e-8])
def test_slerp_nearly_equal(angle: float) -> None:
    p = Quaternion.from_euler("ZYX", (0.3, 0.2, 0.1))
    q = p * Quaternion.from_axis_angle((1, 2, 3), angle)
    mid = p.slerp(q, 0.5)
    assert all(math.isfinite(v) for v in mid.as_wxyz())
    assert math.isclose(mid.norm(), 1.0, abs_tol=1e-15)
    assert p.angle_to(mid) <= angle / 2 + 1e-15


@given(unit_quaternions(), unit_quaternions())
def test_angle_to_matches_scipy(p: Quaternion, q: Quaternion) -> None:
    ref = (Rotation.from_quat(scipy_xyzw(p)).inv() * Rotation.from_quat(scipy_xyzw(q)))
    assert math.isclose(p.angle_to(q), ref.magnitude(), abs_tol=1e-9)
    assert p.angle_to(-p) <= 1e-15


def test_angle_to_small_angles_are_accurate() -> None:
    p = Quaternion.from_euler("ZYX", (1.0, 0.5, -0.5))
    assert math.isclose(p.angle_to(p * Quaternion.from_axis_angle((0, 1, 0), 1e-10)), 1e-10,
                        rel_tol=1e-6)


# -- bad input ------------------------------------------------------------------

@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_components_are_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="finite"):
        Quaternion(1, 0, bad, 0)
    with pytest.raises(ValueError, match="finite"):
        Quaternion.from_euler("ZYX", (0, bad, 0))
    with pytest.raises(ValueError, match="finite"):
        Quaternion.identity().rotate((bad, 0, 0))


def test_zero_quaternion_is_not_an_orientation() -> None:
    zero = Quaternion(0, 0, 0, 0)
    for call in (zero.inverse, zero.normalized, lambda: zero.as_euler("ZYX"),
                 lambda: zero.rotate((1, 0, 0)), zero.as_matrix):
        with pytest.raises(ValueError, match="zero quaternion"):
            call()


@pytest.mark.parametrize(("seq", "words"), [
    ("XXY", "adjacent"), ("ZYXW", "three letters"), ("ZY", "three letters"),
    ("XyZ", "mixes cases"), ("abc", "three letters"), ("", "three letters"),
])
def test_bad_sequences_are_named(seq: str, words: str) -> None:
    with pytest.raises(ValueError, match=words) as info:
        Quaternion.identity().as_euler(seq)
    assert repr(seq) in str(info.value)


def test_wrong_number_of_angles() -> None:
    with pytest.raises(ValueError, match="takes 3 angles, got 2"):
        Quaternion.from_euler("ZYX", (1.0, 2.0))


def test_bad_matrices_and_axes() -> None:
    with pytest.raises(ValueError, match="determinant"):
        Quaternion.from_matrix([[1, 0, 0], [0, 1, 0], [0, 0, -1]])
    with pytest.raises(ValueError, match="3x3"):
        Quaternion.from_matrix([[1, 0], [0, 1]])
    with pytest.raises(ValueError, match="zero vector"):
        Quaternion.from_axis_angle((0, 0, 0), 1.0)


def test_immutable() -> None:
    q = Quaternion.identity()
    with pytest.raises(AttributeError):
        q.w = 2.0  # type: ignore[misc]
