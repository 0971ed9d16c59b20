"""Single-call cost of the joint solver and Euler conversion, against scipy.

Times, in one process and on the same random unit quaternions, each call on
its own (perf_counter_ns around one call):

- ``GimbalModel.solve`` (both branches, 2π copies, limits, speed weighting),
- ``Quaternion.as_euler``,
- scipy's ``Rotation.from_quat(q).as_euler(seq)`` (the reference),

and prints the medians and the ratio scipy / ours: for three sequences with every joint
free to turn ±180°, and for ZYX on the built-in rig's narrower limits (targets drawn
inside them, so that the limits pick the branch more often).  Then the planner against
the time-optimal bound (per joint the rest-to-rest profile from start to end
joints under its speed, acceleration and, where set, jerk limits; the slowest
joint's): planned / bound, median and worst, for random moves far from the
lock and next to it, on the auto (joint) path and the orientation path, with
and without a jerk limit; pure pans on the orientation path; and the keyframe
move configs/moves/orbit.toml with and without its dwells.  Run:
``python bench/bench_orientation.py [--n 20000] [--moves 200]``.
"""

from __future__ import annotations

import argparse
import math
import random
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from typing import TypeVar

from gimbalctl import GimbalModel, Joint, Quaternion, UnreachableError
from gimbalctl.keyframe_file import load_keyframes
from gimbalctl.keyframes import Keyframe, plan_keyframes
from gimbalctl.motion import plan_move
from gimbalctl.trajectory import rest_to_rest_time

T = TypeVar("T")


def median_us(call: Callable[[T], object], inputs: Sequence[T]) -> float:
    clock = time.perf_counter_ns
    samples = []
    for item in inputs:
        start = clock()
        call(item)
        samples.append(clock() - start)
    return statistics.median(samples) / 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20000, help="calls per figure")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--moves", type=int, default=200, help="random moves per ratio")
    args = parser.parse_args()
    core_is_light = "numpy" not in sys.modules and "scipy" not in sys.modules
    from scipy.spatial.transform import Rotation

    rng = random.Random(args.seed)
    quats = [Quaternion(*(rng.gauss(0, 1) for _ in range(4))).normalized() for _ in range(args.n)]
    print(f"{args.n} random unit quaternions, one call timed at a time; medians in µs")
    print(f"gimbalctl imported without numpy or scipy: {core_is_light}")
    print(f"{'sequence':8} {'solve':>8} {'as_euler':>9} {'scipy':>8} {'scipy/solve':>12} "
          f"{'scipy/as_euler':>15}")
    model = rig()
    reachable = [model.forward([rng.uniform(j.min_rad, j.max_rad) for j in model.joints])
                 for _ in range(args.n)]
    for seq, targets, on in (("ZYX", quats, None), ("ZXY", quats, None), ("ZYZ", quats, None),
                             ("ZYX rig", reachable, model)):
        solve, euler, ref = bench_sequence(seq[:3], targets, [q.as_xyzw() for q in targets],
                                           Rotation, on)
        print(f"{seq:8} {solve:8.2f} {euler:9.2f} {ref:8.2f} {ref / solve:12.1f} "
              f"{ref / euler:15.1f}")
    plan_ratios(args.moves, args.seed)


R = math.radians


def rig(jerk: float = math.inf) -> GimbalModel:
    """The built-in rig's joints: pan ±180°, tilt ±120°, roll ±90°; 180°/s, 720°/s²."""
    return GimbalModel([Joint("pan", "z", -math.pi, math.pi, R(180), R(720), jerk),
                        Joint("tilt", "y", -R(120), R(120), R(180), R(720), jerk),
                        Joint("roll", "x", -R(90), R(90), R(180), R(720), jerk)])


def ratio(model: GimbalModel, start: Sequence[float], target: Quaternion, mode: str) -> float:
    """Planned duration / the time-optimal bound between the same end joints."""
    plan = plan_move(model, start, target, mode=mode, hold_tolerance=R(0.05))
    limit = max(rest_to_rest_time(b - a, j)
                for a, b, j in zip(start, plan.final, model.joints, strict=True))
    return plan.duration / limit if limit > 0 else 1.0


def plan_ratios(moves: int, seed: int) -> None:
    """Print planned/bound medians and worst cases (see the module docstring)."""
    rng = random.Random(seed)
    print(f"\nplanned / time-optimal bound, {moves} random moves each: median, worst")
    print(f"{'where':24} {'path':12} {'jerk':>6} {'median':>8} {'worst':>8}")
    for where, tilt in (("far from the lock", (-60.0, 60.0)), ("near it (tilt 80-100°)",
                                                                 (80.0, 100.0))):
        cases = []
        for _ in range(moves):
            start = (R(rng.uniform(-150, 150)), R(rng.uniform(*tilt)), R(rng.uniform(-60, 60)))
            goal = (R(rng.uniform(-150, 150)), R(rng.uniform(*tilt)), R(rng.uniform(-60, 60)))
            cases.append((start, goal))
        for mode in ("auto", "orientation"):
            for jerk in (math.inf, R(7200)):
                model = rig(jerk)
                found = []
                for start, goal in cases:
                    try:
                        found.append(ratio(model, start, model.forward(goal), mode))
                    except UnreachableError:
                        continue  # the geodesic leaves the limits: auto takes the joint path
                if mode == "orientation" and jerk != math.inf:
                    continue  # the geodesic is timed to speed and acceleration only
                label = "none" if jerk == math.inf else "7200"
                print(f"{where:24} {mode:12} {label:>6} {statistics.median(found):8.3f} "
                      f"{max(found):8.3f}")
    model = rig()
    pans = []
    for pan in (5.0, 12.0, 25.0, 29.0, 60.0, 120.0):
        for tilt in (0.0, 30.0, 60.0):
            start = (0.0, R(tilt), 0.0)
            q = Quaternion.from_axis_angle((0, 0, 1), R(pan)) * model.forward(start)
            pans.append(ratio(model, start, q, "orientation"))
    print(f"pure pans (5-120° at tilt 0-60°) on the orientation path: median "
          f"{statistics.median(pans):.3f}, worst {max(pans):.3f}")
    script = load_keyframes("configs/moves/orbit.toml", model)
    start = model.solve(script.keyframes[0].orientation)
    with_dwells = plan_keyframes(model, start, script.keyframes, R(0.05)).duration
    bare = [Keyframe(k.orientation, k.time, k.speed) for k in script.keyframes]
    without = plan_keyframes(model, start, bare, R(0.05)).duration
    dwells = sum(k.dwell for k in script.keyframes)
    print(f"orbit.toml: {with_dwells:.2f} s planned, {without:.2f} s without its dwells "
          f"({dwells:.2f} s of dwells; moves {with_dwells - dwells:.2f} s)")


def bench_sequence(seq: str, quats: Sequence[Quaternion],
                   xyzw: Sequence[tuple[float, float, float, float]],
                   rotation: type, model: GimbalModel | None = None,
                   ) -> tuple[float, float, float]:
    """Medians (µs) of solve, as_euler and scipy's conversion for one sequence, on
    ``model`` (by default every joint free to turn ±180°)."""
    if model is None:
        model = GimbalModel([Joint(f"j{n}", axis.lower(), -math.pi, math.pi)
                             for n, axis in enumerate(seq)])
    current = (0.1, 0.2, 0.3)
    median_us(lambda q: model.solve(q, current), quats[:1000])  # warm up
    solve = median_us(lambda q: model.solve(q, current), quats)
    euler = median_us(lambda q: q.as_euler(seq), quats)
    ref = median_us(lambda v: rotation.from_quat(v).as_euler(seq), xyzw)
    return solve, euler, ref

if __name__ == "__main__":
    main()
