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

import argparse
import itertools
import math
import random
import statistics
from collections.abc import Callable
from typing import NamedTuple

from firmware_sim import state
from gimbalctl import Quaternion, default_config
from gimbalctl.gimbal import Gimbal
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.motion.trajectory import JointState, track

R = math.radians
RATE = R(30.0)
SETPOINT_HZ = 20.0
DT = 0.01
_names = itertools.count()
LEAD_S = 0.5  # a passage's lead-in, before its errors count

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


def ours(path: Path, omega: tuple[float, float, float] | None, seconds: float,
         setpoint_hz: float = SETPOINT_HZ, settle: float = 1.0) -> tuple[float, float]:
    """Worst (commanded, measured) error in degrees, after ``settle`` seconds."""
    name = f"bench-track{next(_names)}"
    config = default_config().with_port(f"sim://{name}?state=none&clock=manual")
    with Gimbal.open(config) as gimbal:
        gimbal.clock = state.open_link(name).clock
        gimbal.goto(path(0.0))
        t0 = gimbal.clock.monotonic()
        last, worst_c, worst_m = -math.inf, 0.0, 0.0
        while (t := gimbal.clock.monotonic() - t0) < seconds:
            if t >= last + 1 / setpoint_hz - 1e-9:
                gimbal.follow(path(t), omega, "base")
                last = t
            gimbal.step(DT)
            t = gimbal.clock.monotonic() - t0
            if t > settle:
                target = path(t)
                commanded = gimbal.model.forward(gimbal.commanded.position)
                worst_c = max(worst_c, commanded.angle_to(target))
                worst_m = max(worst_m, gimbal.orientation.angle_to(target))
    return math.degrees(worst_c), math.degrees(worst_m)


def naive(model: GimbalModel, path: Path, seconds: float, setpoint_hz: float = SETPOINT_HZ,
          settle: float = 1.0) -> float:
    """Worst error (degrees, after ``settle`` s) tracking as_euler of the target."""
    seq = model.sequence.text

    def goal(t: float) -> tuple[float, float, float]:
        a = path(t).as_euler(seq)
        return tuple(min(max(v, j.min_rad), j.max_rad)  # type: ignore[return-value]
                     for v, j in zip(a, model.joints, strict=True))

    current = JointState(goal(0.0))
    worst = 0.0
    for k in range(1, round(seconds / DT) + 1):
        t = k * DT
        held = math.floor(t * setpoint_hz) / setpoint_hz  # the latest setpoint
        p, ahead = goal(held), goal(held + DT)
        v = tuple(max(-j.max_speed, min(j.max_speed, (b - a) / DT))  # a flip: at most
                  for a, b, j in zip(p, ahead, model.joints, strict=True))  # full speed
        p_now = tuple(a + w * (t - held) for a, w in zip(p, v, strict=True))
        current = track(model, current, p_now, v, DT)
        if t > settle:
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


class Passage(NamedTuple):
    """A target whose optical axis crosses the lock's neighbourhood along a great circle."""

    miss_deg: float  # closest approach to the lock
    speed_dps: float
    heading_deg: float  # the direction of travel (the pan that would follow it)
    roll_deg: float  # the camera's roll about its optical axis
    feed_forward: bool
    setpoint_hz: float

    def path(self) -> tuple[Path, tuple[float, float, float], float]:
        """The target over time, its angular velocity, and how long it runs.

        Seen along its heading, the optical axis turns about the horizontal axis square
        to it from 25° before straight down to 25° after (tilt 65° to 115°), offset
        sideways by the miss, after a lead-in of LEAD_S at the same speed (the gimbal is
        under way when the passage begins; the errors count from then)."""
        half = R(25.0) + R(self.speed_dps) * LEAD_S
        omega = R(self.speed_dps)
        turn = Quaternion.from_axis_angle((0, 0, 1), R(self.heading_deg))
        across = turn.rotate((0.0, 1.0, 0.0))
        mid = turn * Quaternion.from_axis_angle((1, 0, 0), R(self.miss_deg)) * \
            Quaternion.from_euler("ZYX", (0.0, 90.0, self.roll_deg), degrees=True)

        def path(t: float) -> Quaternion:
            return Quaternion.from_axis_angle(across, omega * t - half) * mid
        return (path, (omega * across[0], omega * across[1], omega * across[2]),
                LEAD_S + 2 * R(25.0) / omega)


def family(n: int, seed: int) -> list[Passage]:
    """``n`` seeded passages: misses 0.05°-10° (log-uniform), 5-90°/s, any heading and
    roll, with and without feed-forward, setpoints at 10, 20 or 50 Hz."""
    rng = random.Random(seed)
    return [Passage(math.exp(rng.uniform(math.log(0.05), math.log(10.0))),
                    rng.uniform(5.0, 90.0), rng.uniform(-180.0, 180.0), rng.uniform(-80.0, 80.0),
                    rng.random() < 0.5, rng.choice((10.0, 20.0, 50.0)))
            for _ in range(n)]


def run_family(n: int, seed: int) -> None:
    """Our worst errors against the lower bound and naive decomposition, passage by
    passage, then their distribution."""
    model = GimbalModel.from_config(default_config())
    rows = []
    for passage in family(n, seed):
        path, omega, seconds = passage.path()
        commanded, measured = ours(path, omega if passage.feed_forward else None, seconds,
                                   passage.setpoint_hz, settle=LEAD_S)
        rows.append((passage, commanded, measured, bound(model, path, seconds),
                     naive(model, path, seconds, passage.setpoint_hz, settle=LEAD_S)))
    print(f"{n} passages (seed {seed}); worst orientation error over each, degrees")
    ratios = sorted((c / max(b, 0.02), m / max(b, 0.02), p, c, m, b, nv)
                    for p, c, m, b, nv in rows)
    for name, k in (("commanded / bound", 0), ("measured / bound", 1)):
        values = sorted(r[k] for r in ratios)
        print(f"  {name:18} median {statistics.median(values):5.2f}  p90 "
              f"{values[int(0.9 * (len(values) - 1))]:5.2f}  max {values[-1]:6.2f}")
    for ff in (True, False):
        some = sorted(c / max(b, 0.02) for p, c, _, b, _ in rows if p.feed_forward == ff)
        within = sum(1 for p, c, _, b, _ in rows if p.feed_forward == ff and c <= 1.25 * b + 0.02)
        if some:
            print(f"  {'with' if ff else 'without'} feed-forward ({len(some)}): commanded / "
                  f"bound median {statistics.median(some):5.2f}, within 1.25x + 0.02°: "
                  f"{within} of {len(some)}")
    worse = sum(1 for _, c, _, _, nv in rows if c > nv + 0.05)
    print(f"  commanded worse than naive decomposition by > 0.05°: {worse} of {n}")
    print("  the worst five:")
    for cr, _, p, c, m, b, nv in ratios[-5:]:
        print(f"    miss {p.miss_deg:5.2f}° {p.speed_dps:4.0f}°/s heading {p.heading_deg:6.1f}° "
              f"roll {p.roll_deg:5.1f}° ff {'y' if p.feed_forward else 'n'} "
              f"{p.setpoint_hz:2.0f} Hz: commanded {c:6.2f}  measured {m:6.2f}  bound {b:5.2f}"
              f"  naive {nv:6.2f}  ({cr:.1f}x)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--family", type=int, default=0,
                        help="also run a seeded family of this many passages")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    if args.family:
        run_family(args.family, args.seed)
        return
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
