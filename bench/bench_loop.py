"""The control loop on the simulated 1 Mbps bus, in real time.

Prints, for the Gimbal's fixed-rate loop (one sync write and one sync read of
three XM430-W350 per cycle, wire timing on, Return Delay Time 0):

- at 100 Hz and at rates up to the highest the config allows at the bus's
  baud (``config.max_rate_hz``, more than the wire carries, so the last row
  is the highest rate the loop sustains): the rate achieved (the median of
  its rate over half-second windows, and the mean over the whole run) and
  the period's p50, p99 and max, with the ratio of the achieved rate to the
  wire-time limit of a cycle (78 bytes with Fast Sync Read at 1 Mbps = 0.78 ms,
  measured from the bus log);
- along a move straight through gimbal lock (tilt 60° -> 119°): the
  orientation error between the planned path and what the servos did
  (median and max), and of the goals themselves (the solver's allowance);
- a rate jog, 20°/s about the base's z for 5 s at tilt 30°, renewed every
  0.1 s as a client would: how far the camera ends from the ideal turn and
  how far its horizon tilts;
- the cost of one online trajectory update (a tracking step with ruckig),
  median over many, against the wire time of a cycle.

Run: ``python bench/bench_loop.py [--seconds 3]``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

from gimbalctl import Gimbal, GimbalModel, JointAngles, Quaternion, Rate, default_config
from gimbalctl.config.rig import max_rate_hz
from gimbalctl.control.telemetry import axis_column
from gimbalctl.motion.trajectory import JointState, track


def cycle_wire_time(log: Path, baud: int) -> float:
    """Seconds on the wire of one control cycle, from the frames of the bus log."""
    frames = [json.loads(line) for line in log.read_text().splitlines()]
    sync_writes = [i for i, f in enumerate(frames)
                   if f["dir"] == "tx" and f["hex"].split()[7] == "83"]
    a, b = sync_writes[-2], sync_writes[-1]  # one whole cycle: write, read, 3 replies
    nbytes = sum(len(f["hex"].split()) for f in frames[a:b])
    return nbytes * 10 / baud


WINDOW_S = 0.5  # the sustained rate is measured over windows this long


class LoopRun(NamedTuple):
    """How a fixed-rate loop ran: the rate over each window and over the whole run."""

    rate_hz: float  # the median of the windows' rates: a pause the machine takes sways it little
    mean_hz: float  # cycles over the whole run: every such pause counts
    p50: float  # period, seconds
    p99: float
    max: float
    cycles: int


def loop_at(rate_hz: float, seconds: float) -> LoopRun:
    """The loop asked for ``rate_hz`` during a rate jog of ``seconds``, window by window."""
    base = default_config()
    config = replace(base, control=replace(base.control, rate_hz=rate_hz)).with_port(
        "sim://bench-loop?state=none")
    with Gimbal.open(config) as gimbal:
        gimbal.goto(JointAngles((0.0, 0.0, 0.0)))
        gimbal.follow(Rate((0.0, 0.0, math.radians(20)), timeout=seconds + 1))
        first = gimbal.status().loop.cycles
        rates, elapsed = [], 0.0
        for _ in range(max(1, round(seconds / WINDOW_S))):
            before, start = gimbal.status().loop.cycles, gimbal.clock.monotonic()
            gimbal.step(WINDOW_S)
            took = gimbal.clock.monotonic() - start
            rates.append((gimbal.status().loop.cycles - before) / took)
            elapsed += took
        stats = gimbal.status().loop
    cycles = stats.cycles - first
    return LoopRun(statistics.median(rates), cycles / elapsed, stats.p50, stats.p99, stats.max,
                   cycles)


def move_through_lock() -> tuple[float, float, float, float]:
    """(median, max) orientation error of measured and of goal vs the path, degrees."""
    with tempfile.TemporaryDirectory() as tmp:
        record = Path(tmp) / "move.jsonl"
        with Gimbal.open(default_config().with_port("sim://bench-lock?state=none")) as g:
            g.goto(JointAngles((20, 60, 10), degrees=True))
            recording = g.record(record)
            target = g.model.forward((math.radians(20), math.radians(119), math.radians(10)))
            g.goto(target, path="orientation")
            recording.stop()
            rows = [json.loads(line) for line in record.read_text().splitlines()]
            goal_errors = []
            for r in rows:
                goal = [math.radians(r[axis_column("goal", name)]) for name in g.model.names]
                meant = Quaternion(r["target_w"], r["target_x"], r["target_y"], r["target_z"])
                goal_errors.append(math.degrees(g.model.forward(goal).angle_to(meant)))
    measured = [r["orientation_error_deg"] for r in rows]
    return (statistics.median(measured), max(measured), statistics.median(goal_errors),
            max(goal_errors))


def rate_jog() -> tuple[float, float, float]:
    """(end error vs the ideal turn, horizon tilt, seconds turned) of the rate jog."""
    with Gimbal.open(default_config().with_port("sim://bench-jog?state=none")) as g:
        g.goto(JointAngles((0, 30, 0), degrees=True))
        start = g.orientation
        t0 = g.clock.monotonic()
        while g.clock.monotonic() - t0 < 5.0:
            g.follow(Rate((0.0, 0.0, math.radians(20)), frame="base", timeout=0.3))
            g.step(0.1)
        turned = g.clock.monotonic() - t0
        ideal = Quaternion.from_axis_angle((0, 0, 1), math.radians(20) * turned) * start
        error = math.degrees(g.orientation.angle_to(ideal))
        horizon = math.degrees(math.asin(g.orientation.rotate((0, 1, 0))[2]))
    return error, horizon, turned


def tracking_step_us(n: int = 20000) -> float:
    """Median µs of one ruckig tracking step towards a moving target."""
    model = GimbalModel.from_config(default_config())
    state = JointState((0.0, 0.0, 0.0))
    samples = []
    for k in range(n):
        t = k * 0.01
        start = time.perf_counter_ns()
        state = track(model, state, (0.5 * math.sin(t), 0.3 * t % 1.0, 0.0),
                      (0.5 * math.cos(t), 0.3, 0.0), 0.01)
        samples.append(time.perf_counter_ns() - start)
    return statistics.median(samples) / 1000.0


def highest_rate_hz() -> float:
    """The highest loop rate the built-in rig's config allows at its baud."""
    return max_rate_hz(default_config().bus.baudrate)


def wire_time_s() -> float:
    """Seconds on the wire of one cycle of the built-in rig, from a short run's bus log."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "bus.jsonl"
        config = default_config().with_port(f"sim://bench-wire?state=none&log={log}")
        with Gimbal.open(config) as gimbal:
            gimbal.step(0.1)
        return cycle_wire_time(log, config.bus.baudrate)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="per loop-rate figure")
    args = parser.parse_args()
    wire = wire_time_s()
    print(f"wire time of one cycle at {default_config().bus.baudrate} baud: {wire * 1e3:.3f} ms "
          f"(limit {1 / wire:.0f} Hz)")
    print(f"{'asked Hz':>9} {'got Hz':>8} {'mean Hz':>8} {'p50 ms':>8} {'p99 ms':>8} "
          f"{'max ms':>8} {'cycles':>7} {'got/limit':>9}")
    for rate in (100.0, 250.0, 500.0, 1000.0, highest_rate_hz()):
        run = loop_at(rate, args.seconds)
        print(f"{rate:9.0f} {run.rate_hz:8.1f} {run.mean_hz:8.1f} {run.p50 * 1e3:8.3f} "
              f"{run.p99 * 1e3:8.3f} {run.max * 1e3:8.3f} {run.cycles:7d} "
              f"{run.rate_hz * wire:9.2f}")
    med, worst, goal_med, goal_worst = move_through_lock()
    print("move through gimbal lock (tilt 60° -> 119°, orientation path):")
    print(f"  measured vs path: median {med:.3f}°, max {worst:.3f}°")
    print(f"  goals vs path:    median {goal_med:.5f}°, max {goal_worst:.5f}°")
    error, horizon, turned = rate_jog()
    print(f"rate jog 20°/s about base z at tilt 30° for {turned:.2f} s: {error:.3f}° from the "
          f"ideal turn, horizon tilted {horizon:.3f}°")
    step = tracking_step_us()
    print(f"one tracking step (ruckig, 3 joints): median {step:.2f} µs = "
          f"{step * 1e-6 / wire:.4f} of a cycle's wire time")


if __name__ == "__main__":
    main()
