"""Streamed-target tracking on the simulated gimbal, against the physical bound.

A target turns at 30°/s and is streamed at 20 Hz (``Gimbal.follow`` with its
angular velocity as feed-forward) to the built-in rig (pan ±180°, tilt ±120°,
roll ±90°; 180°/s, 720°/s²) on the simulator in stepped time:

- far from the lock: a pan about the vertical at tilt 30°;
- next to it: the optical axis passing 1° and 0.1° from straight down.

For each it prints the worst orientation error (commanded and measured, after
the first second) beside:

- the physical bound: the smallest worst error that any controller, even one
  that knows the path ahead, can keep.  Computed as a lower bound: the camera
  within e of the target needs its optical axis within e of the target's, so
  pan (the optical axis's azimuth, or that plus 180° on the other branch, where
  tilt and roll can take it) must stay within asin(sin e / sin r) of the
  target's at lock distance r; the smallest e for which a pan moving at most
  180°/s stays inside that corridor the whole way (bisection) is the bound;
- naive Euler decomposition: the same limits, the joints tracking
  ``as_euler`` of the target (no nearest solution, no hold), in pure simulation.

Run: ``python bench/bench_track.py``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

from firmware_sim import state
from gimbalctl import Quaternion, default_config
from gimbalctl.gimbal import Gimbal
from gimbalctl.kinematics import GimbalModel
from gimbalctl.trajectory import JointState, track

R = math.radians
RATE = R(30.0)
SETPOINT_HZ = 20.0
DT = 0.01
_names = itertools.count()

Path = Callable[[float], Quaternion]


def scenarios() -> list[tuple[str, Path, tuple[float, float, float], float]]:
    """(name, target path, its angular velocity, seconds)."""
    far_start = Quaternion.from_euler("ZYX", (0, 30, 0), degrees=True)
    out: list[tuple[str, Path, tuple[float, float, float], float]] = [
        ("30°/s far (pan at tilt 30°)",
         lambda t: Quaternion.from_axis_angle((0, 0, 1), RATE * t) * far_start,
         (0.0, 0.0, RATE), 4.0)]
    start = Quaternion.from_euler("ZYX", (0, 15, 0), degrees=True)
    for d in (1.0, 0.1):
        axis = (math.sin(R(d)), math.cos(R(d)), 0.0)

        def path(t: float, axis: tuple[float, float, float] = axis) -> Quaternion:
            return Quaternion.from_axis_angle(axis, RATE * t) * start

        out.append((f"30°/s passing {d:g}° from the lock", path,
                    (RATE * axis[0], RATE * axis[1], RATE * axis[2]), 3.4))
    return out


def ours(path: Path, omega: tuple[float, float, float], seconds: float) -> tuple[float, float]:
    """Worst (commanded, measured) error in degrees, after the first second."""
    name = f"bench-track{next(_names)}"
    config = default_config().with_port(f"sim://{name}?state=none&clock=manual")
    with Gimbal.open(config) as gimbal:
        gimbal.clock = state.open_link(name).clock
        gimbal.goto(path(0.0))
        t0 = gimbal.clock.monotonic()
        last, worst_c, worst_m = -math.inf, 0.0, 0.0
        while (t := gimbal.clock.monotonic() - t0) < seconds:
            if t >= last + 1 / SETPOINT_HZ - 1e-9:
                gimbal.follow(path(t), omega, "base")
                last = t
            gimbal.run_for(DT)
            t = gimbal.clock.monotonic() - t0
            if t > 1.0:
                target = path(t)
                commanded = gimbal.model.forward(gimbal.commanded.position)
                worst_c = max(worst_c, commanded.angle_to(target))
                worst_m = max(worst_m, gimbal.orientation.angle_to(target))
    return math.degrees(worst_c), math.degrees(worst_m)


def naive(model: GimbalModel, path: Path, seconds: float) -> float:
    """Worst error (degrees, after the first second) tracking as_euler of the target."""
    seq = model.sequence.text

    def goal(t: float) -> tuple[float, float, float]:
        a = path(t).as_euler(seq)
        return tuple(min(max(v, j.min_rad), j.max_rad)  # type: ignore[return-value]
                     for v, j in zip(a, model.joints, strict=True))

    current = JointState(goal(0.0))
    worst = 0.0
    for k in range(1, round(seconds / DT) + 1):
        t = k * DT
        held = math.floor(t * SETPOINT_HZ) / SETPOINT_HZ  # the latest setpoint
        p, ahead = goal(held), goal(held + DT)
        v = tuple((b - a) / DT for a, b in zip(p, ahead, strict=True))
        p_now = tuple(a + w * (t - held) for a, w in zip(p, v, strict=True))
        current = track(model, current, p_now, v, DT)
        if t > 1.0:
            worst = max(worst, model.forward(current.position).angle_to(path(t)))
    return math.degrees(worst)


def bound(model: GimbalModel, path: Path, seconds: float) -> float:
    """The lower bound on the worst error (degrees) described in the module docstring."""
    seq = model.sequence
    pan, tilt, roll = model.joints
    steps = round(seconds / DT)
    samples = []
    for k in range(steps + 1):
        q = path(k * DT)
        a1, a2, a3 = seq.angles_of(q.w, q.x, q.y, q.z)
        branches = [(a1, a2, a3), (a1 + math.pi, math.pi - a2, a3 + math.pi)]
        r = seq.lock_distance(a2)
        samples.append((r, branches))
    start_pan = model.solve(path(0.0))[0]

    def feasible(e: float) -> bool:
        reach = [(start_pan, start_pan)]
        for r, branches in samples[1:]:
            reach = [(lo - pan.max_speed * DT, hi + pan.max_speed * DT) for lo, hi in reach]
            if r <= e:
                corridor = [(pan.min_rad, pan.max_rad)]
            else:
                w = math.asin(min(1.0, math.sin(e) / math.sin(r)))
                corridor = []
                for b1, b2, b3 in branches:
                    if not (_within(b2, tilt.min_rad - e, tilt.max_rad + e)
                            and _within(b3, roll.min_rad - e, roll.max_rad + e)):
                        continue
                    for turns in (-2, -1, 0, 1, 2):
                        c = b1 + turns * 2 * math.pi
                        corridor.append((max(c - w, pan.min_rad), min(c + w, pan.max_rad)))
            reach = [(max(lo, a), min(hi, b)) for lo, hi in reach for a, b in corridor
                     if max(lo, a) <= min(hi, b)]
            if not reach:
                return False
        return True

    lo, hi = 0.0, R(45.0)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return math.degrees(hi)


def _within(angle: float, lo: float, hi: float) -> bool:
    """True when a 2π copy of ``angle`` lies in [lo, hi]."""
    return any(lo <= angle + k * 2 * math.pi <= hi for k in (-2, -1, 0, 1, 2))


def main() -> None:
    model = GimbalModel.from_config(default_config())
    print(f"target turning 30°/s, streamed at {SETPOINT_HZ:g} Hz with feed-forward; worst "
          "orientation error after the first second, degrees")
    print(f"{'case':36} {'commanded':>10} {'measured':>9} {'bound':>7} {'naive':>7} "
          f"{'meas/bound':>11}")
    for name, path, omega, seconds in scenarios():
        commanded, measured = ours(path, omega, seconds)
        limit = bound(model, path, seconds)
        ratio = f"{measured / limit:11.2f}" if limit > 1e-6 else f"{'-':>11}"
        print(f"{name:36} {commanded:10.3f} {measured:9.3f} {limit:7.3f} "
              f"{naive(model, path, seconds):7.2f} {ratio}")


if __name__ == "__main__":
    main()
