"""The clamped cubic spline that joins a move's samples."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gimbalctl import spline


def smoothstep(t: float) -> float:
    """3t² - 2t³: a cubic at rest at t = 0 and t = 1, so the spline must reproduce it."""
    return 3 * t * t - 2 * t ** 3


@given(st.lists(st.floats(0.01, 1.0), min_size=1, max_size=12))
def test_a_cubic_at_rest_at_both_ends_is_reproduced_exactly(gaps: list[float]) -> None:
    total = sum(gaps)
    times = [0.0]
    for g in gaps:
        times.append(times[-1] + g / total)
    values = [smoothstep(t) for t in times]
    accels = spline.rest_accelerations(times, values)
    assert accels == pytest.approx([6 - 12 * t for t in times], abs=1e-7)
    for i in range(len(gaps)):
        h = times[i + 1] - times[i]
        for f in (0.25, 0.5, 0.9):
            t = times[i] + f * h
            args = (values[i], values[i + 1], accels[i], accels[i + 1], h)
            assert spline.position(*args, f * h) == pytest.approx(smoothstep(t), abs=1e-9)
            assert spline.velocity(*args, f * h) == pytest.approx(6 * t - 6 * t * t, abs=1e-7)
        assert spline.peak_speed(*args) <= 1.5 + 1e-9  # smoothstep's top speed, at t = 0.5


def test_peak_speed_finds_the_top_inside_a_segment() -> None:
    # One segment of smoothstep: the top speed 1.5 is in the middle, not at an end.
    assert spline.peak_speed(0.0, 1.0, 6.0, -6.0, 1.0) == pytest.approx(1.5)
