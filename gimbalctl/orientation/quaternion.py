"""Quaternions: the algebra, and the conversions an orientation needs.

A quaternion q = (s, v) is held scalar-first, ``Quaternion(w, x, y, z)``, as in
MAVLink; ``as_xyzw``/``from_xyzw`` convert for scipy and ROS.  The algebra
(``+``, ``-``, scalar multiples, the Hamilton product
``(s1 s2 - v1.v2, s1 v2 + s2 v1 + v1 x v2)``, conjugate, norm, inverse) works on
any quaternion.  Wherever a quaternion stands for an orientation (rotate, the
``as_*`` conversions, slerp, angle_to) it is normalised first, so a slightly
non-unit input still means the rotation it is closest to; the zero quaternion
means no rotation at all and is refused.

Frames follow ROS REP-103 and every angle is a right-hand rotation.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence

from gimbalctl.orientation.euler import EulerSequence

Vector = tuple[float, float, float]
AXES: tuple[Vector, Vector, Vector] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
"""The unit vectors x, y, z, by axis index (as ``EulerSequence.axes`` counts them)."""


def dot(a: Sequence[float], b: Sequence[float]) -> float:
    """The dot product of two 3-vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Sequence[float], b: Sequence[float]) -> Vector:
    """The cross product a × b of two 3-vectors."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _finite(values: Iterable[float], what: str) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f"{what} must be finite, got {v!r}")


class Quaternion:
    """An immutable quaternion ``w + x i + y j + z k`` (scalar first)."""

    __slots__ = ("w", "x", "y", "z")

    w: float
    x: float
    y: float
    z: float

    def __init__(self, w: float = 1.0, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> None:
        w, x, y, z = float(w), float(x), float(y), float(z)
        if not (math.isfinite(w) and math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            raise ValueError(f"quaternion components must be finite, got ({w}, {x}, {y}, {z})")
        object.__setattr__(self, "w", w)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "z", z)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("Quaternion is immutable")

    def __reduce__(self) -> tuple[type[Quaternion], tuple[float, float, float, float]]:
        """Pickled as its components (it cannot be filled in after it is made)."""
        return Quaternion, (self.w, self.x, self.y, self.z)

    # -- construction -------------------------------------------------------

    @classmethod
    def identity(cls) -> Quaternion:
        """The identity rotation (1, 0, 0, 0)."""
        return cls(1.0, 0.0, 0.0, 0.0)

    @classmethod
    def from_xyzw(cls, xyzw: Sequence[float]) -> Quaternion:
        """From scalar-last components (x, y, z, w), as scipy and ROS store them."""
        if len(xyzw) != 4:
            raise ValueError(f"a quaternion has 4 components, got {len(xyzw)}")
        x, y, z, w = xyzw
        return cls(w, x, y, z)

    @classmethod
    def from_axis_angle(cls, axis: Sequence[float], angle: float,
                        degrees: bool = False) -> Quaternion:
        """Rotation by ``angle`` (right-hand) about ``axis``, any non-zero 3-vector."""
        if len(axis) != 3:
            raise ValueError(f"a rotation axis has 3 components, got {len(axis)}")
        _finite([*axis, angle], "axis and angle")
        n = math.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
        if n == 0.0:
            raise ValueError("the rotation axis must not be the zero vector")
        if degrees:
            angle = math.radians(angle)
        s = math.sin(0.5 * angle) / n
        return cls(math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s)

    @classmethod
    def from_matrix(cls, m: Sequence[Sequence[float]]) -> Quaternion:
        """From a 3x3 rotation matrix (rows), robust at and near 180° (Shepperd)."""
        if len(m) != 3 or any(len(row) != 3 for row in m):
            raise ValueError("a rotation matrix is 3x3")
        _finite([v for row in m for v in row], "matrix entries")
        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
        det = (m00 * (m11 * m22 - m12 * m21) - m01 * (m10 * m22 - m12 * m20)
               + m02 * (m10 * m21 - m11 * m20))
        if det <= 0.0:
            raise ValueError(f"not a rotation matrix: determinant {det:.3g} is not positive")
        trace = m00 + m11 + m22
        # Use the largest of 4w², 4x², 4y², 4z² as the divisor: never near zero.
        if trace >= m00 and trace >= m11 and trace >= m22:
            r = math.sqrt(1.0 + trace)
            q = (0.5 * r, (m21 - m12) / (2 * r), (m02 - m20) / (2 * r), (m10 - m01) / (2 * r))
        elif m00 >= m11 and m00 >= m22:
            r = math.sqrt(1.0 + m00 - m11 - m22)
            q = ((m21 - m12) / (2 * r), 0.5 * r, (m01 + m10) / (2 * r), (m02 + m20) / (2 * r))
        elif m11 >= m22:
            r = math.sqrt(1.0 + m11 - m00 - m22)
            q = ((m02 - m20) / (2 * r), (m01 + m10) / (2 * r), 0.5 * r, (m12 + m21) / (2 * r))
        else:
            r = math.sqrt(1.0 + m22 - m00 - m11)
            q = ((m10 - m01) / (2 * r), (m02 + m20) / (2 * r), (m12 + m21) / (2 * r), 0.5 * r)
        return cls(*q).normalized()

    @classmethod
    def from_euler(cls, seq: str, angles: Sequence[float], degrees: bool = False) -> Quaternion:
        """From three Euler angles in the order of ``seq`` (e.g. 'ZYX', 'xyz', 'ZYZ')."""
        sequence = EulerSequence.parse(seq)
        if len(angles) != 3:
            raise ValueError(f"Euler sequence {seq!r} takes 3 angles, got {len(angles)}")
        _finite(angles, "Euler angles")
        a1, a2, a3 = (math.radians(a) for a in angles) if degrees else angles
        return cls(*sequence.to_quaternion(a1, a2, a3))

    # -- algebra ------------------------------------------------------------

    def __add__(self, other: Quaternion) -> Quaternion:
        if not isinstance(other, Quaternion):
            return NotImplemented
        return Quaternion(self.w + other.w, self.x + other.x, self.y + other.y, self.z + other.z)

    def __sub__(self, other: Quaternion) -> Quaternion:
        if not isinstance(other, Quaternion):
            return NotImplemented
        return Quaternion(self.w - other.w, self.x - other.x, self.y - other.y, self.z - other.z)

    def __neg__(self) -> Quaternion:
        return Quaternion(-self.w, -self.x, -self.y, -self.z)

    def __mul__(self, other: Quaternion | float) -> Quaternion:
        """Hamilton product with a quaternion, or a scalar multiple."""
        if isinstance(other, Quaternion):
            s1, x1, y1, z1 = self.w, self.x, self.y, self.z
            s2, x2, y2, z2 = other.w, other.x, other.y, other.z
            return Quaternion(
                s1 * s2 - x1 * x2 - y1 * y2 - z1 * z2,
                s1 * x2 + s2 * x1 + y1 * z2 - z1 * y2,
                s1 * y2 + s2 * y1 + z1 * x2 - x1 * z2,
                s1 * z2 + s2 * z1 + x1 * y2 - y1 * x2,
            )
        if isinstance(other, int | float) and not isinstance(other, bool):
            return Quaternion(self.w * other, self.x * other, self.y * other, self.z * other)
        return NotImplemented

    def __rmul__(self, other: float) -> Quaternion:
        if isinstance(other, int | float) and not isinstance(other, bool):
            return self * other
        return NotImplemented

    def __truediv__(self, other: float) -> Quaternion:
        if isinstance(other, int | float) and not isinstance(other, bool):
            if other == 0:
                raise ValueError("cannot divide a quaternion by zero")
            return self * (1.0 / other)
        return NotImplemented

    def __eq__(self, other: object) -> bool:
        """Component-wise equality; see ``same_rotation`` for equality up to sign."""
        if not isinstance(other, Quaternion):
            return NotImplemented
        return (self.w, self.x, self.y, self.z) == (other.w, other.x, other.y, other.z)

    def __hash__(self) -> int:
        return hash((self.w, self.x, self.y, self.z))

    def __iter__(self) -> Iterator[float]:
        """Iterate scalar first: ``w, x, y, z = q``."""
        return iter((self.w, self.x, self.y, self.z))

    def __repr__(self) -> str:
        return f"Quaternion({self.w!r}, {self.x!r}, {self.y!r}, {self.z!r})"

    def conjugate(self) -> Quaternion:
        """(s, -v): the inverse rotation for a unit quaternion."""
        return Quaternion(self.w, -self.x, -self.y, -self.z)

    def norm(self) -> float:
        """The Euclidean length |q| (without overflow for huge components)."""
        return math.hypot(self.w, self.x, self.y, self.z)

    def inverse(self) -> Quaternion:
        """conjugate / |q|², so that q * q.inverse() is the identity."""
        n2 = self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z
        if n2 == 0.0:
            raise ValueError("the zero quaternion has no inverse")
        return Quaternion(self.w / n2, -self.x / n2, -self.y / n2, -self.z / n2)

    def normalized(self) -> Quaternion:
        """The unit quaternion in the same direction; ValueError for zero."""
        n = self.norm()
        if n == 0.0:
            raise ValueError("the zero quaternion is not an orientation")
        return Quaternion(self.w / n, self.x / n, self.y / n, self.z / n)

    def dot(self, other: Quaternion) -> float:
        """The 4-D dot product."""
        return self.w * other.w + self.x * other.x + self.y * other.y + self.z * other.z

    # -- as an orientation ----------------------------------------------------

    def rotate(self, vector: Sequence[float]) -> Vector:
        """The vector p rotated by this orientation, p' = q p q⁻¹.

        Computed with the expanded form s²p + v(p·v) + 2s(v×p) + v×(v×p),
        divided by |q|² so that a non-unit q still rotates without scaling.
        """
        if len(vector) != 3:
            raise ValueError(f"a vector has 3 components, got {len(vector)}")
        _finite(vector, "vector components")
        s, vx, vy, vz = self.w, self.x, self.y, self.z
        n2 = s * s + vx * vx + vy * vy + vz * vz
        if n2 == 0.0 or not math.isfinite(n2):  # zero, or so large its square overflows
            q = self.normalized()
            s, vx, vy, vz = q.w, q.x, q.y, q.z
            n2 = 1.0
        px, py, pz = vector
        pv = px * vx + py * vy + pz * vz
        cx, cy, cz = vy * pz - vz * py, vz * px - vx * pz, vx * py - vy * px  # v x p
        ccx, ccy, ccz = vy * cz - vz * cy, vz * cx - vx * cz, vx * cy - vy * cx  # v x (v x p)
        s2 = s * s
        return (
            (s2 * px + vx * pv + 2 * s * cx + ccx) / n2,
            (s2 * py + vy * pv + 2 * s * cy + ccy) / n2,
            (s2 * pz + vz * pv + 2 * s * cz + ccz) / n2,
        )

    def as_xyzw(self) -> tuple[float, float, float, float]:
        """Scalar-last components (x, y, z, w), for scipy and ROS."""
        return self.x, self.y, self.z, self.w

    def as_wxyz(self) -> tuple[float, float, float, float]:
        """Scalar-first components (w, x, y, z)."""
        return self.w, self.x, self.y, self.z

    def as_axis_angle(self, degrees: bool = False) -> tuple[Vector, float]:
        """(unit axis, angle in [0, pi]); the identity gives axis (1, 0, 0), angle 0."""
        q = self.normalized()
        w, x, y, z = (q.w, q.x, q.y, q.z) if q.w >= 0 else (-q.w, -q.x, -q.y, -q.z)
        s = math.sqrt(x * x + y * y + z * z)
        angle = 2.0 * math.atan2(s, w)
        axis = (1.0, 0.0, 0.0) if s == 0.0 else (x / s, y / s, z / s)
        return axis, math.degrees(angle) if degrees else angle

    def as_matrix(self) -> tuple[Vector, Vector, Vector]:
        """The 3x3 rotation matrix, as rows."""
        q = self.normalized()
        w, x, y, z = q.w, q.x, q.y, q.z
        return (
            (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
        )

    def as_euler(self, seq: str, degrees: bool = False) -> tuple[float, float, float]:
        """Euler angles in the order of ``seq``; the ranges of EulerSequence.to_angles.

        Near gimbal lock the angles are exact but their split is arbitrary; a
        mechanism should use GimbalModel.solve, which picks the split nearest
        its current joints.
        """
        sequence = EulerSequence.parse(seq)
        # Scale-invariant (the zero quaternion refused): no normalising needed.
        angles = sequence.to_angles(self.w, self.x, self.y, self.z)
        if degrees:
            return math.degrees(angles[0]), math.degrees(angles[1]), math.degrees(angles[2])
        return angles

    def same_rotation(self, other: Quaternion, tolerance: float = 1e-9) -> bool:
        """True when both stand for the same orientation (q and -q do), within ``tolerance`` rad."""
        return self.angle_to(other) <= tolerance

    def angle_to(self, other: Quaternion) -> float:
        """The geodesic angle in [0, pi] between two orientations."""
        a = self.normalized()
        b = other.normalized()
        # Relative rotation a* b; atan2 keeps small angles accurate.
        w = a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z
        x = a.w * b.x - a.x * b.w - a.y * b.z + a.z * b.y
        y = a.w * b.y + a.x * b.z - a.y * b.w - a.z * b.x
        z = a.w * b.z - a.x * b.y + a.y * b.x - a.z * b.w
        return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))

    def slerp(self, other: Quaternion, t: float) -> Quaternion:
        """Spherical linear interpolation along the shorter arc; t=0 self, t=1 other."""
        if not math.isfinite(t):
            raise ValueError(f"slerp fraction must be finite, got {t!r}")
        a = self.normalized()
        b = other.normalized()
        if a.dot(b) < 0.0:
            b = -b
        # Angle between the two 4-vectors, accurate for nearly equal inputs.
        dw, dx, dy, dz = b.w - a.w, b.x - a.x, b.y - a.y, b.z - a.z
        sw, sx, sy, sz = b.w + a.w, b.x + a.x, b.y + a.y, b.z + a.z
        omega = 2.0 * math.atan2(math.sqrt(dw * dw + dx * dx + dy * dy + dz * dz),
                                 math.sqrt(sw * sw + sx * sx + sy * sy + sz * sz))
        if omega < 1e-9:
            ka, kb = 1.0 - t, t
        else:
            sin_omega = math.sin(omega)
            ka = math.sin((1.0 - t) * omega) / sin_omega
            kb = math.sin(t * omega) / sin_omega
        return Quaternion(ka * a.w + kb * b.w, ka * a.x + kb * b.x,
                          ka * a.y + kb * b.y, ka * a.z + kb * b.z).normalized()
