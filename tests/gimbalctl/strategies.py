"""Shared hypothesis strategies and helpers for the orientation tests."""

from __future__ import annotations

import itertools
import math

from hypothesis import strategies as st

from gimbalctl import Quaternion

#: Every valid Euler sequence: 12 intrinsic (UPPERCASE) and 12 extrinsic.
INTRINSIC = ["".join(p).upper() for p in itertools.product("xyz", repeat=3)
             if p[0] != p[1] and p[1] != p[2]]
SEQUENCES = INTRINSIC + [s.lower() for s in INTRINSIC]

components = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def unit_quaternions(draw: st.DrawFn) -> Quaternion:
    """Unit quaternions spread over the whole sphere (both signs)."""
    w, x, y, z = draw(st.tuples(components, components, components, components).filter(
        lambda c: math.fsum(v * v for v in c) > 1e-3))
    return Quaternion(w, x, y, z).normalized()


angles = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)
vectors = st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10))


def scipy_xyzw(q: Quaternion) -> list[float]:
    """Scalar-last components for scipy."""
    return list(q.as_xyzw())
