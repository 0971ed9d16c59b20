"""Jerk-limited orientation paths against a proven lower bound on their duration.

On joints with the built-in rig's limits (180°/s, 720°/s²) and a jerk limit of
7200°/s³, about the axes of each of the 12 Euler sequences (every joint ±180°),
random orientation moves are planned (``plan_move``, path orientation) and their
duration compared with a lower bound that no jerk-limited motion along the same
path can beat (``bound``), for short and long moves clear of the lock, moves next
to it, and moves through it.  Printed: planned / bound (median, worst), planned /
the same path's plan without the jerk limit (what the limit costs), that plan /
its own bound (the same bound without the jerk limit: how far the path's bends,
which the bound does not count, keep any plan from it), and the planning time.
Then the keyframe move configs/moves/orbit.toml with and without the jerk limit.

The bound is the larger of two, each a bound for any motion within the limits
that starts and ends at rest and passes the path's samples in order:

- per joint, ruckig's time-optimal jerk-limited rest-to-rest time over the
  joint's displacement (``rest_to_rest_time``): no motion of that joint between
  the same two rest states is faster, whatever the path;
- along the path: the time to the sample where it is split in two, at least
  each joint's shortest time to get that far from rest (full jerk, then full
  acceleration, then full speed: ``reach_time``); from a later split to the end,
  the same backwards; and between, each segment at least the time its joints'
  speed limits need for their displacement over it.  The best pair of splits is
  taken.  This is what the lock costs: next to it the outer joints turn far for
  a small turn of the camera, and their speed limits say how long that takes.

Neither counts the path's bends (the acceleration they ask of the joints), so
a path that bends hard is measured against a bound below what it allows.  Run
from the repository root: ``.venv/bin/python bench/bench_jerk.py [--moves 10]``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import random
import statistics
import time
from collections.abc import Sequence

from gimbalctl import GimbalModel, Joint, UnreachableError
from gimbalctl.mechanism.kinematics import Joints
from gimbalctl.motion.keyframe_file import load_keyframes
from gimbalctl.motion.keyframes import plan_keyframes
from gimbalctl.motion.planning import PathMove, SmoothPathMove, plan_move
from gimbalctl.motion.trajectory import rest_to_rest_time

R = math.radians
JERK = R(7200)
HOLD = R(0.05)
SEQUENCES = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX",
             "XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ")
SPLITS = 64  # split points tried along a path for the bound


def rig(sequence: str, jerk: float = JERK) -> GimbalModel:
    """Joints about ``sequence``'s axes, each ±180°, at 180°/s, 720°/s² and ``jerk``."""
    return GimbalModel([Joint(f"j{n}", axis.lower(), -math.pi, math.pi, R(180), R(720), jerk)
                        for n, axis in enumerate(sequence)])


def _ramp(joint: Joint) -> list[tuple[float, float]]:
    """(seconds, jerk) of the hardest start from rest to full speed."""
    v, a, j = joint.max_speed, joint.max_accel, joint.max_jerk
    if math.isinf(j):
        return [(v / a, 0.0)]  # a step to full acceleration, held
    if a * a / j >= v:  # full speed before full acceleration
        tau = math.sqrt(v / j)
        return [(tau, j), (tau, -j)]
    tau = a / j
    return [(tau, j), ((v - a * tau) / a, 0.0), (tau, -j)]


def farthest(t: float, joint: Joint) -> float:
    """How far a joint at rest gets in ``t`` seconds at the most."""
    x = v = 0.0
    a = 0.0 if math.isfinite(joint.max_jerk) else joint.max_accel
    for seconds, jerk in _ramp(joint):
        d = min(seconds, t)
        x += v * d + a * d * d / 2 + jerk * d ** 3 / 6
        v += a * d + jerk * d * d / 2
        a += jerk * d
        t -= d
        if t <= 0.0:
            return x
    return x + joint.max_speed * t


def reach_time(distance: float, joint: Joint) -> float:
    """The shortest time a joint at rest takes to get ``distance`` away (ending at any
    speed): ``farthest`` inverted by bisection."""
    lo, hi = 0.0, sum(s for s, _ in _ramp(joint)) + abs(distance) / joint.max_speed
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if farthest(mid, joint) < abs(distance) else (lo, mid)
    return lo


def bound(model: GimbalModel, samples: Sequence[Joints]) -> float:
    """The larger of the two lower bounds of the module docstring, for the path through
    ``samples`` from rest to rest."""
    joints = model.joints
    start, end = samples[0], samples[-1]
    per_joint = max(rest_to_rest_time(b - a, j) for a, b, j in zip(start, end, joints,
                                                                    strict=True))
    cruise = [max(abs(q[k] - p[k]) / joints[k].max_speed for k in range(3))
              for p, q in itertools.pairwise(samples)]
    before = [0.0]
    for c in cruise:
        before.append(before[-1] + c)
    splits = sorted({round(i * (len(samples) - 1) / SPLITS) for i in range(SPLITS + 1)})
    into = [max(reach_time(samples[m][k] - start[k], joints[k]) for k in range(3)) - before[m]
            for m in splits]
    out = [max(reach_time(end[k] - samples[m][k], joints[k]) for k in range(3))
           - (before[-1] - before[m]) for m in splits]
    best_into = [max(into[:i + 1]) for i in range(len(splits))]
    best_out = [max(out[i:]) for i in range(len(splits))]
    along = before[-1] + max(a + b for a, b in zip(best_into, best_out, strict=True))
    return max(per_joint, along)


def through(plan: PathMove) -> Sequence[Joints]:
    """The samples ``plan`` passes in order (a jerk-limited plan's curve passes them all)."""
    return plan.curve.points if isinstance(plan, SmoothPathMove) else plan.joints


def cases(kind: str, lock: float, rng: random.Random) -> tuple[Joints, Joints]:
    """A random (start, goal) of ``kind``, the middle joint placed from ``lock``."""
    side = rng.choice((-1.0, 1.0))

    def outer() -> float:
        return R(rng.uniform(-150, 150))

    if kind == "through the lock":
        start = (outer(), lock - side * R(rng.uniform(10, 40)), outer())
        return start, (outer(), lock + side * R(rng.uniform(10, 40)), outer())
    low, high = (2, 10) if kind == "next to the lock" else (30, 80)
    start = (outer(), lock + side * R(rng.uniform(low, high)), outer())
    goal = (outer(), lock + side * R(rng.uniform(low, high)), outer())
    if kind == "short, clear of it":
        size = R(rng.uniform(3, 25))
        goal = tuple(s + size * rng.uniform(-1, 1) for s in start)  # type: ignore[assignment]
        goal = (goal[0], lock + side * max(R(low), min(R(high), side * (goal[1] - lock))),
                goal[2])
    return start, goal


def measure(kind: str, moves: int, rng: random.Random) -> list[list[float]]:
    """For ``moves`` moves of ``kind`` on every sequence (a geodesic that leaves the limits
    is drawn again): planned/bound, planned/the jerk-free plan, the jerk-free plan/its own
    bound (the same without the jerk limit), and the planning ms."""
    to_bound, to_free, free_to_its, ms = [], [], [], []
    for sequence in SEQUENCES:
        model, free = rig(sequence), rig(sequence, math.inf)
        lock = model.sequence.lock_middle[0]
        done = 0
        while done < moves:
            start, goal = cases(kind, lock, rng)
            target = model.forward(goal)
            try:
                began = time.perf_counter()
                plan = plan_move(model, start, target, mode="orientation",
                                 hold_tolerance=HOLD)
                ms.append(1000 * (time.perf_counter() - began))
                plain = plan_move(free, start, target, mode="orientation",
                                  hold_tolerance=HOLD)
            except UnreachableError:
                continue
            assert isinstance(plan, PathMove)
            to_bound.append(plan.duration / bound(model, through(plan)))
            to_free.append(plan.duration / plain.duration)
            free_to_its.append(plain.duration / bound(free, through(plain)))
            done += 1
    return [to_bound, to_free, free_to_its, ms]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=10, help="moves per sequence and kind")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    print(f"orientation paths, jerk 7200°/s³, {args.moves} moves on each of the 12 sequences")
    print("median and worst of: planned / bound; planned / the plan without the jerk limit;"
          " that plan / its own bound; planning ms")
    print(f"{'moves':22} {'/bound':>15} {'/no jerk':>15} {'no jerk/bound':>15} {'ms':>7}")
    for kind in ("short, clear of it", "long, clear of it", "next to the lock",
                 "through the lock"):
        *ratios, ms = measure(kind, args.moves, rng)
        shown = " ".join(f"{statistics.median(r):7.3f} {max(r):7.3f}" for r in ratios)
        print(f"{kind:22} {shown} {statistics.median(ms):7.1f}")
    for jerk in (math.inf, JERK):
        model = rig("ZYX", jerk)
        script = load_keyframes("configs/moves/orbit.toml", model)
        start = model.solve(script.keyframes[0].orientation)
        plan = plan_keyframes(model, start, script.keyframes, HOLD)
        label = "no jerk limit" if math.isinf(jerk) else "jerk 7200°/s³"
        print(f"orbit.toml, {label}: {plan.duration:.2f} s")


if __name__ == "__main__":
    main()
