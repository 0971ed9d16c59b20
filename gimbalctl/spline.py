"""Cubic splines through timed samples: positions, velocity and acceleration all continuous.

A move's joint samples are joined by a clamped cubic spline in time (at rest
at both ends), so the goals the control loop streams never step in velocity.
A spline's acceleration is linear within each segment, so its largest value is
at a sample: checking the samples bounds it everywhere.
"""

from __future__ import annotations

from collections.abc import Sequence


def rest_accelerations(times: Sequence[float], values: Sequence[float]) -> list[float]:
    """The second derivatives at ``times`` of the spline through ``values``, at rest at the ends.

    Solves the tridiagonal system of a clamped cubic spline (end slopes zero)
    with the Thomas algorithm.
    """
    n = len(times) - 1
    h = [times[i + 1] - times[i] for i in range(n)]
    slope = [(values[i + 1] - values[i]) / h[i] for i in range(n)]
    lower = [0.0] * (n + 1)
    diag = [0.0] * (n + 1)
    upper = [0.0] * (n + 1)
    rhs = [0.0] * (n + 1)
    diag[0], upper[0], rhs[0] = 2.0 * h[0], h[0], 6.0 * slope[0]
    for i in range(1, n):
        lower[i], diag[i], upper[i] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        rhs[i] = 6.0 * (slope[i] - slope[i - 1])
    lower[n], diag[n], rhs[n] = h[n - 1], 2.0 * h[n - 1], -6.0 * slope[n - 1]
    for i in range(1, n + 1):  # forward sweep
        w = lower[i] / diag[i - 1]
        diag[i] -= w * upper[i - 1]
        rhs[i] -= w * rhs[i - 1]
    accel = [0.0] * (n + 1)
    accel[n] = rhs[n] / diag[n]
    for i in range(n - 1, -1, -1):  # back substitution
        accel[i] = (rhs[i] - upper[i] * accel[i + 1]) / diag[i]
    return accel


def position(p0: float, p1: float, a0: float, a1: float, h: float, tau: float) -> float:
    """The spline's value ``tau`` into a segment of length ``h`` (ends p0, p1; accels a0, a1)."""
    rest = h - tau
    return (a0 * rest ** 3 + a1 * tau ** 3) / (6.0 * h) + (p0 / h - a0 * h / 6.0) * rest \
        + (p1 / h - a1 * h / 6.0) * tau


def velocity(p0: float, p1: float, a0: float, a1: float, h: float, tau: float) -> float:
    """The spline's slope ``tau`` into a segment (see ``position``)."""
    rest = h - tau
    return (a1 * tau * tau - a0 * rest * rest) / (2.0 * h) + (p1 - p0) / h - (a1 - a0) * h / 6.0


def peak_speed(p0: float, p1: float, a0: float, a1: float, h: float) -> float:
    """The largest |slope| within a segment: at an end, or where the acceleration is zero."""
    peak = max(abs(velocity(p0, p1, a0, a1, h, 0.0)), abs(velocity(p0, p1, a0, a1, h, h)))
    if a0 * a1 < 0.0:
        tau = a0 * h / (a0 - a1)
        peak = max(peak, abs(velocity(p0, p1, a0, a1, h, tau)))
    return peak
