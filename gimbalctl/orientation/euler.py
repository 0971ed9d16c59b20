"""Euler sequences: parsing, quaternion <-> angles, and where each sequence locks.

A sequence is three letters of ``xyz`` (scipy's rule): UPPERCASE is intrinsic
(rotations about the moving axes, as a stack of servos turns), lowercase is
extrinsic (about the fixed base axes).  Adjacent letters must differ; the first
and last may be equal (proper Euler, ``ZYZ``) or not (Tait-Bryan, ``ZYX``).

Quaternion to angles uses the direct method of Bernardes & Viollet (2022),
"Quaternion to Euler angles conversion: a direct, general and computationally
efficient method", PLoS ONE 17(11): e0276302, in the atan2(hypot, hypot) form
scipy adopted: no detour through the rotation matrix, and accurate right up to
the singularity.  Everything here works on plain floats so the joint solver can
call it without allocating quaternion objects.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache
from typing import Any, NamedTuple

_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
_AnglesOf = Callable[[float, float, float, float], tuple[float, float, float]]
_PI = math.pi
_TWO_PI = 2.0 * math.pi


def _levi_civita(i: int, j: int, k: int) -> int:
    """+1 for a cyclic permutation of (0, 1, 2), -1 for an anticyclic one."""
    return (i - j) * (j - k) * (k - i) // 2


class EulerSequence(NamedTuple):
    """A validated Euler sequence with the constants its conversions need.

    ``axes`` are the axis indices (0 = x, 1 = y, 2 = z) in the order the angles
    are given.  ``lock_middle`` holds the two middle-angle values where the
    sequence is singular (±90° for Tait-Bryan, 0° and 180° for proper Euler),
    and ``coupling`` the sign s for each: at that lock only ``a1 + s*a3`` is
    defined.
    """

    text: str
    axes: tuple[int, int, int]
    intrinsic: bool
    proper: bool
    lock_middle: tuple[float, float]
    coupling: tuple[int, int]
    #: ``to_angles`` before its last step: the first and third angles not yet
    #: wrapped (they lie within ±2π).
    angles_of: _AnglesOf

    @staticmethod
    def parse(text: str) -> EulerSequence:
        """Validate ``text`` and return its sequence; ValueError names the problem."""
        return _parse(text)

    def __reduce__(self) -> tuple[Callable[[str], EulerSequence], tuple[str]]:
        """Pickled as its text (its conversion function is made, not stored)."""
        return (_parse, (self.text,))

    @property
    def name(self) -> str:
        """Words for the sequence, e.g. 'intrinsic Z-Y-X (Tait-Bryan)'."""
        kind = "intrinsic" if self.intrinsic else "extrinsic"
        family = "proper Euler" if self.proper else "Tait-Bryan"
        return f"{kind} {'-'.join(self.text.upper())} ({family})"

    def to_angles(self, w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
        """Angles of the quaternion (w, x, y, z), in sequence order.

        Any non-zero scale gives the same angles: every step is an atan2.  The
        zero quaternion is no orientation: ValueError.

        First and third angles lie in (-pi, pi]; the middle one in [-pi/2, pi/2]
        (Tait-Bryan) or [0, pi] (proper Euler).  At the singularity itself the
        first angle takes the whole coupled sum, as scipy does (but scipy zeroes
        the third angle inside a 1e-7 band; here only an exact zero does).
        """
        first, middle, third = self.angles_of(w, x, y, z)
        return _half_turn_wrapped(first), middle, _half_turn_wrapped(third)

    def to_quaternion(self, a1: float, a2: float, a3: float) -> tuple[float, float, float, float]:
        """The quaternion (w, x, y, z) of angles (a1, a2, a3) in sequence order."""
        q = _elementary(self.axes[0], a1)
        q = _product(q, _elementary(self.axes[1], a2)) if self.intrinsic else \
            _product(_elementary(self.axes[1], a2), q)
        if self.intrinsic:
            return _product(q, _elementary(self.axes[2], a3))
        return _product(_elementary(self.axes[2], a3), q)

    def lock_distance(self, middle: float) -> float:
        """Angle in radians from the middle angle to the nearest singular value."""
        if self.proper:
            return abs(math.asin(max(-1.0, min(1.0, math.sin(middle)))))
        return abs(math.asin(max(-1.0, min(1.0, math.cos(middle)))))


def _half_turn_wrapped(angle: float) -> float:
    """An angle within ±2π brought to (-π, π] in one step."""
    if angle > _PI:
        return angle - _TWO_PI
    if angle <= -_PI:
        return angle + _TWO_PI
    return angle


def _elementary(axis: int, angle: float) -> tuple[float, float, float, float]:
    half = 0.5 * angle
    s = math.sin(half)
    if axis == 0:
        return math.cos(half), s, 0.0, 0.0
    if axis == 1:
        return math.cos(half), 0.0, s, 0.0
    return math.cos(half), 0.0, 0.0, s


def _product(p: tuple[float, float, float, float],
             q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    """Hamilton product p q of two (w, x, y, z) tuples."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


@lru_cache(maxsize=64)
def _parse(text: str) -> EulerSequence:
    if not isinstance(text, str):
        raise ValueError(f"an Euler sequence is a string like 'ZYX', got {text!r}")
    if len(text) != 3 or any(ch not in "xyzXYZ" for ch in text):
        raise ValueError(
            f"Euler sequence {text!r} must be three letters of x, y, z "
            "(UPPERCASE intrinsic, lowercase extrinsic)")
    if not (text.isupper() or text.islower()):
        raise ValueError(
            f"Euler sequence {text!r} mixes cases: use all UPPERCASE (intrinsic) "
            "or all lowercase (extrinsic)")
    axes = (_AXIS_INDEX[text[0].lower()], _AXIS_INDEX[text[1].lower()],
            _AXIS_INDEX[text[2].lower()])
    if axes[0] == axes[1] or axes[1] == axes[2]:
        raise ValueError(f"Euler sequence {text!r} repeats an axis in adjacent places")
    intrinsic = text.isupper()
    proper = axes[0] == axes[2]
    # Bernardes-Viollet works in extrinsic order; an intrinsic sequence is the
    # extrinsic one reversed.
    i, j, k = axes if not intrinsic else (axes[2], axes[1], axes[0])
    if proper:
        k = 3 - i - j
    sign = _levi_civita(i, j, k)
    # Composition order: R = R(c0) R(c1) R(c2) with angles (b0, b1, b2).
    c0, c1, c2 = axes if intrinsic else (axes[2], axes[1], axes[0])
    if proper:
        lock_middle = (0.0, _PI)
        coupling_comp = (1, -1)
    else:
        lock_middle = (_PI / 2.0, -_PI / 2.0)
        eps = _levi_civita(c0, c1, c2)
        coupling_comp = (eps, -eps)
    # The relation b0 + s*b2 = const holds for the composition-order angles; the
    # same s relates a1 and a3 whichever of them comes first.
    return EulerSequence(text, axes, intrinsic, proper, lock_middle, coupling_comp,
                         _bernardes_viollet(i, j, k, sign, proper, intrinsic))


# The conversion of each kind, its components named in place for a sequence: q_i, q_j and
# q_k (the last negated for an odd permutation) are x, y or z, and {first} and {third}
# the outer angles in sequence order.
_PROPER_EULER = """\
def angles_of(w, x, y, z):
    if w == 0.0 and x == 0.0 and y == 0.0 and z == 0.0:
        raise ValueError("the zero quaternion is not an orientation")
    b, c, d = {q_i}, {q_j}, {q_k}
    middle = 2.0 * atan2(hypot(c, d), hypot(w, b))
    half_sum = atan2(b, w)
    half_diff = atan2(d, c)
    return {first}, middle, {third}
"""
_TAIT_BRYAN = """\
def angles_of(w, x, y, z):
    if w == 0.0 and x == 0.0 and y == 0.0 and z == 0.0:
        raise ValueError("the zero quaternion is not an orientation")
    # The quaternion turned so the sequence reads as a proper Euler one; the middle
    # angle is then the proper-Euler formula's less a quarter turn.
    a = w - {q_j}
    b = {q_i} + {q_k}
    c = {q_j} + w
    d = {q_k} - {q_i}
    middle = 2.0 * atan2(hypot(c, d), hypot(a, b)) - quarter_turn
    half_sum = atan2(b, a)
    half_diff = atan2(d, c)
    return {first}, middle, {third}
"""


def _bernardes_viollet(i: int, j: int, k: int, sign: int, proper: bool,
                       intrinsic: bool) -> _AnglesOf:
    """The quaternion-to-angles function of one sequence, written out for it.

    (i, j, k) is the extrinsic order (reversed for an intrinsic sequence), with
    k = 3 - i - j for proper Euler, and ``sign`` the permutation's parity.  The angles
    come in sequence order, the first and third not yet wrapped to (-π, π].  Its kind's
    conversion is compiled once per sequence with the components in place, so that a
    call (the joint solver makes one per target) is a handful of float operations and
    atan2s: no indexing, no multiplying by a sign, no branch on the order.
    """
    names = ("x", "y", "z")
    q_k = names[k] if sign > 0 else f"-{names[k]}"
    summed, differed = "half_sum + half_diff", "half_sum - half_diff"
    if not proper and sign < 0:
        summed = f"-({summed})"
    first, third = (summed, differed) if intrinsic else (differed, summed)
    source = (_PROPER_EULER if proper else _TAIT_BRYAN).format(
        q_i=names[i], q_j=names[j], q_k=q_k, first=first, third=third)
    namespace: dict[str, Any] = {"atan2": math.atan2, "hypot": math.hypot,
                                 "quarter_turn": 0.5 * _PI}
    exec(compile(source, "<euler angles_of>", "exec"), namespace)
    angles_of: _AnglesOf = namespace["angles_of"]
    return angles_of


OPTICAL_AXIS = "x"
"""The camera looks along its own x axis (REP-103)."""


def pointing_problem(first: str, second: str) -> str | None:
    """Why a two-axis head with these joint axes (base, then camera; letters of ``xyz``)
    cannot point the optical axis, or None when it can.

    A head points the camera's x axis; the roll about it is left free, so the head is the
    three-axis sequence ``first, second, x`` with that roll free.  The camera joint about
    x only rolls the image, and two joints about one axis only sweep a circle.
    """
    if second == OPTICAL_AXIS:
        return ("the camera joint turns about the optical axis (x): it rolls the image, "
                "and the base joint alone sweeps the view round one circle")
    if first == second:
        return f"both joints turn about {first}: the view only sweeps one circle"
    return None
