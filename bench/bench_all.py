"""Every hot-path figure in one table, each beside its reference measured in the same run.

- the control cycle (``JointBus.cycle``) on sim:// per protocol, against the wire-time limit
  from the bus log (``bench_bus``);
- the highest sustained fixed-rate loop, asked for the highest rate the built-in rig's config
  allows, against the wire limit of its cycle (``bench_loop``): the median of its rate over
  half-second windows, and the mean over the whole run beside it;
- the cycle beside LeRobot's FeetechMotorsBus on one simulator pty (``bench_lerobot``;
  skipped, with the reason, where LeRobot is not installed);
- ``GimbalModel.solve`` per call against scipy's ``from_quat().as_euler()``
  (``bench_orientation``);
- ``gimbalctl --help`` and a one-shot ``gimbalctl status`` on sim:// against a bare Python
  start (``bench_cli``).

Each row prints our median, the reference's, how they compare, and the target: a ratio
(higher is better for us) for the speeds, the extra milliseconds for ``--help`` and the
multiple of a bare start for ``status`` (lower is better for both).  Run from the
repository root: ``.venv/bin/python bench/bench_all.py [--quick]``.
"""

from __future__ import annotations

import argparse
import random
import statistics

import bench_bus
import bench_cli
import bench_lerobot
import bench_loop
import bench_orientation


def row(what: str, ours: str, reference: str, ratio: float | str, target: str) -> None:
    """One line of the table; ``ratio`` a number, or already written out (``+22 ms``)."""
    shown = f"{ratio:.2f}" if isinstance(ratio, float) else ratio
    print(f"{what:36} {ours:>12} {reference:>14} {shown:>9} {target:>10}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples of each")
    args = parser.parse_args()
    n = 500 if args.quick else 2000
    print(f"{'figure':36} {'ours':>12} {'reference':>14} {'ratio':>9} {'target':>10}")
    for name, (protocol, model, fast) in bench_bus.RIGS.items():
        limit = bench_bus.wire_limit_ms(protocol, model, fast)
        p50 = statistics.median(bench_bus.measure(protocol, model, fast, n))
        row(f"cycle, {name}", f"{p50:.3f} ms", f"wire {limit:.3f} ms", limit / p50, ">= 0.95")

    wire = bench_loop.wire_time_s()
    asked = bench_loop.highest_rate_hz()
    run = bench_loop.loop_at(asked, 1.0 if args.quick else 3.0)
    row(f"sustained loop (asked {asked:.0f} Hz)", f"{run.rate_hz:.0f} Hz",
        f"limit {1 / wire:.0f} Hz", run.rate_hz * wire, ">= 0.95")
    row("  the same, over the whole run", f"{run.mean_hz:.0f} Hz", f"limit {1 / wire:.0f} Hz",
        run.mean_hz * wire, "")

    if reason := bench_lerobot.lerobot_missing():
        print(f"{'cycle beside LeRobot':36} skipped: {reason}")
    else:
        medians = bench_lerobot.compare(n)
        row("cycle beside LeRobot (STS3215 pty)", f"{medians['gimbalctl']:.3f} ms",
            f"{medians['lerobot']:.3f} ms", medians["lerobot"] / medians["gimbalctl"],
            ">= 1.05")

    from scipy.spatial.transform import Rotation

    from gimbalctl import Quaternion

    rng = random.Random(1)
    quats = [Quaternion(*(rng.gauss(0, 1) for _ in range(4))).normalized()
             for _ in range(5 * n)]
    xyzw = [q.as_xyzw() for q in quats]
    for seq in ("ZYX", "ZYZ"):
        solve, _, ref = bench_orientation.bench_sequence(seq, quats, xyzw, Rotation)
        row(f"solve {seq} vs scipy", f"{solve:.2f} µs", f"{ref:.2f} µs", ref / solve, ">= 10")

    times = bench_cli.run_all(10 if args.quick else 20)
    bare = times[bench_cli.REFERENCE]
    help_ms = times["gimbalctl --help"]
    row("gimbalctl --help", f"{help_ms:.1f} ms", f"python {bare:.1f} ms",
        f"{help_ms - bare:+.1f} ms", "<= +30 ms")
    status_ms = times["gimbalctl status (sim://)"]
    row("gimbalctl status on sim://", f"{status_ms:.1f} ms", f"python {bare:.1f} ms",
        f"{status_ms / bare:.2f}x", "<= 3.5x")


if __name__ == "__main__":
    main()
