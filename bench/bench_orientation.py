"""Single-call cost of the joint solver and Euler conversion, against scipy.

Times, in one process and on the same random unit quaternions, the calls in batches
of ``BATCH`` (perf_counter_ns around each batch: one clock read costs about a tenth of
a solve, so around every call it would be counted in the figure):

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

``--against TREE`` compares ``solve`` with another checkout's gimbalctl (a git worktree of
an older commit, say): the solve table alone, in child processes taking turns, this
tree's (PYTHONPATH set to it) and TREE's, ``--rounds`` times each; per sequence the median
of each side's medians, and the median ratio of the two sides' scipy/solve figures, each
measured against scipy in its own run (above 1: this tree's solve is the faster).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

from gimbalctl import GimbalModel, Joint, Quaternion, UnreachableError
from gimbalctl.motion.keyframe_file import load_keyframes
from gimbalctl.motion.keyframes import Keyframe, plan_keyframes
from gimbalctl.motion.planning import plan_move
from gimbalctl.motion.trajectory import rest_to_rest_time

T = TypeVar("T")


BATCH = 20  # calls per timed sample
TREE = Path(__file__).resolve().parent.parent  # this checkout
SEQUENCES = ("ZYX", "ZXY", "ZYZ", "ZYX rig")


def interleaved_us(calls: Sequence[tuple[Callable[[T], object], Sequence[T]]],
                   ) -> tuple[list[float], list[float]]:
    """Per call, the median time (µs) over batches of ``BATCH`` consecutive inputs; and per
    call after the first, the median ratio of the first's batch time to its own.

    The calls take their batches in turn (ours, then the reference, on the same inputs),
    so the ratio of each pair is measured at the same moment: on a shared machine whose
    speed drifts, the medians of separate runs would compare different machines.
    """
    clock = time.perf_counter_ns
    times: list[list[float]] = [[] for _ in calls]
    count = min(len(inputs) for _, inputs in calls)
    for first in range(0, count - BATCH + 1, BATCH):
        for (call, inputs), samples in zip(calls, times, strict=True):
            batch = inputs[first:first + BATCH]
            start = clock()
            for item in batch:
                call(item)
            samples.append((clock() - start) / BATCH / 1000.0)
    ratios = [statistics.median(ref / ours for ref, ours in zip(times[0], mine, strict=True))
              for mine in times[1:]]
    return [statistics.median(samples) for samples in times], ratios


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20000, help="calls per figure")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--moves", type=int, default=200, help="random moves per ratio")
    parser.add_argument("--against", metavar="TREE", type=Path,
                        help="compare solve with the gimbalctl of this checkout")
    parser.add_argument("--rounds", type=int, default=5, help="runs per side (--against)")
    parser.add_argument("--solve-json", action="store_true",
                        help="print the solve table alone, as JSON (what --against runs)")
    args = parser.parse_args()
    if args.against is not None:
        compare(args.against, args.n, args.seed, args.rounds)
        return
    core_is_light = "numpy" not in sys.modules and "scipy" not in sys.modules
    table = solve_table(args.n, args.seed)
    if args.solve_json:
        import gimbalctl
        print(json.dumps({"tree": str(Path(gimbalctl.__file__).parent.parent),
                          "table": table}))
        return
    print(f"{args.n} random unit quaternions, timed in batches of {BATCH}, ours and scipy's "
          "in turn; medians per call in µs, "
          "ratios pair by pair")
    print(f"gimbalctl imported without numpy or scipy: {core_is_light}")
    print(f"{'sequence':8} {'solve':>8} {'as_euler':>9} {'scipy':>8} {'scipy/solve':>12} "
          f"{'scipy/as_euler':>15}")
    for seq in SEQUENCES:
        solve, euler, ref, over_solve, over_euler = table[seq]
        print(f"{seq:8} {solve:8.2f} {euler:9.2f} {ref:8.2f} {over_solve:12.1f} "
              f"{over_euler:15.1f}")
    plan_ratios(args.moves, args.seed)


def solve_table(n: int, seed: int) -> dict[str, tuple[float, float, float, float, float]]:
    """Per sequence (``SEQUENCES``) what ``bench_sequence`` measures, on ``n`` random unit
    quaternions (the rig's: drawn inside its limits)."""
    from scipy.spatial.transform import Rotation

    rng = random.Random(seed)
    quats = [Quaternion(*(rng.gauss(0, 1) for _ in range(4))).normalized() for _ in range(n)]
    model = rig()
    reachable = [model.forward([rng.uniform(j.min_rad, j.max_rad) for j in model.joints])
                 for _ in range(n)]
    table = {}
    for seq in SEQUENCES:
        targets, on = (reachable, model) if seq.endswith("rig") else (quats, None)
        table[seq] = bench_sequence(seq[:3], targets, [q.as_xyzw() for q in targets],
                                    Rotation, on)
    return table


def compare(other: Path, n: int, seed: int, rounds: int) -> None:
    """solve here and in the checkout ``other``, in child processes taking turns."""
    sides: dict[Path, list[dict[str, list[float]]]] = {TREE: [], other.resolve(): []}
    for _ in range(rounds):
        for tree, runs in sides.items():
            env = {**os.environ, "PYTHONPATH": str(tree)}
            out = subprocess.run([sys.executable, __file__, "--solve-json", "--n", str(n),
                                  "--seed", str(seed)], env=env, capture_output=True,
                                 text=True, check=True).stdout
            answer = json.loads(out)
            if Path(answer["tree"]).resolve() != tree:
                sys.exit(f"the child imported gimbalctl from {answer['tree']}, not {tree}")
            runs.append(answer["table"])
    mine, theirs = sides[TREE], sides[other.resolve()]
    print(f"solve, {n} random unit quaternions, {rounds} runs each taking turns; medians "
          f"per call in µs (of each run's median), scipy/solve as measured in each run")
    print(f"  this tree: {TREE}\n  against:   {other}")
    print(f"{'sequence':8} {'solve':>8} {'against':>8} {'scipy/solve':>12} {'against':>8} "
          f"{'ratio':>7}")
    for seq in SEQUENCES:
        here = statistics.median(run[seq][0] for run in mine)
        there = statistics.median(run[seq][0] for run in theirs)
        over_here = statistics.median(run[seq][3] for run in mine)
        over_there = statistics.median(run[seq][3] for run in theirs)
        ratio = statistics.median(a[seq][3] / b[seq][3] for a, b in zip(mine, theirs,
                                                                        strict=True))
        print(f"{seq:8} {here:8.3f} {there:8.3f} {over_here:12.2f} {over_there:8.2f} "
              f"{ratio:7.3f}")
    print("ratio: this tree's scipy/solve over the other's, run by run (above 1: faster here)")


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
                   ) -> tuple[float, float, float, float, float]:
    """Medians (µs) of solve, as_euler and scipy's conversion for one sequence, on
    ``model`` (by default every joint free to turn ±180°), and the median ratios of
    scipy's to solve's and to as_euler's, pair by pair."""
    if model is None:
        model = GimbalModel([Joint(f"j{n}", axis.lower(), -math.pi, math.pi)
                             for n, axis in enumerate(seq)])
    current = (0.1, 0.2, 0.3)
    interleaved_us([(lambda q: model.solve(q, current), quats[:1000])])  # warm up
    (ref, solve, euler), (over_solve, over_euler) = interleaved_us([
        (lambda v: rotation.from_quat(v).as_euler(seq), xyzw),
        (lambda q: model.solve(q, current), quats),
        (lambda q: q.as_euler(seq), quats)])
    return solve, euler, ref, over_solve, over_euler


if __name__ == "__main__":
    main()
