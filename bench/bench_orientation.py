"""Single-call cost of the joint solver and Euler conversion, against scipy.

Times, in one process and on the same random unit quaternions, each call on
its own (perf_counter_ns around one call):

- ``GimbalModel.solve`` (both branches, 2π copies, limits, speed weighting),
- ``Quaternion.as_euler``,
- scipy's ``Rotation.from_quat(q).as_euler(seq)`` (the reference),

and prints the medians and the ratio scipy / ours.  Run:
``python bench/bench_orientation.py [--n 20000]``.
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

from gimbalctl import GimbalModel, Joint, Quaternion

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
    args = parser.parse_args()
    core_is_light = "numpy" not in sys.modules and "scipy" not in sys.modules
    from scipy.spatial.transform import Rotation

    rng = random.Random(args.seed)
    quats = [Quaternion(*(rng.gauss(0, 1) for _ in range(4))).normalized() for _ in range(args.n)]
    xyzw = [q.as_xyzw() for q in quats]
    print(f"{args.n} random unit quaternions, one call timed at a time; medians in µs")
    print(f"gimbalctl imported without numpy or scipy: {core_is_light}")
    print(f"{'sequence':8} {'solve':>8} {'as_euler':>9} {'scipy':>8} {'scipy/solve':>12} "
          f"{'scipy/as_euler':>15}")
    for seq in ("ZYX", "ZXY", "ZYZ"):
        solve, euler, ref = bench_sequence(seq, quats, xyzw, Rotation)
        print(f"{seq:8} {solve:8.2f} {euler:9.2f} {ref:8.2f} {ref / solve:12.1f} "
              f"{ref / euler:15.1f}")


def bench_sequence(seq: str, quats: Sequence[Quaternion],
                   xyzw: Sequence[tuple[float, float, float, float]],
                   rotation: type) -> tuple[float, float, float]:
    """Medians (µs) of solve, as_euler and scipy's conversion for one sequence."""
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
