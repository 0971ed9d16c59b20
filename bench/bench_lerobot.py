"""The control cycle beside LeRobot's FeetechMotorsBus, on one simulated bus.

``python -m firmware_sim --pty`` serves configs/sts3215-so100.toml (three STS3215 at 1 Mbps,
wire timing on) in a process of its own.  Both open that one pty at once and take turns in
short runs of cycles (each going first every other turn), so both see the same machine load
even on a busy machine.  A cycle is timed from its start to the next cycle's start within a
run, after the first of the run (which waits for the bytes the other left on the line), as
back-to-back cycles run:

- gimbalctl: ``JointBus.cycle`` (a sync read of the three positions in radians, then a sync
  write of three goals in radians, checked against the joint limits first);
- LeRobot: ``FeetechMotorsBus.sync_write("Goal_Position", ...)`` then
  ``sync_read("Present_Position")``, in degrees through its calibration: the same two
  transactions with the conversions of its own, and the same retries as the config's.

Prints each median cycle and cycles per second, and gimbalctl's rate over LeRobot's. LeRobot
is an optional benchmark dependency (``pip install -e '.[bench]'``); without it the
comparison is skipped with the reason.

    .venv/bin/python bench/bench_lerobot.py [--n 2000]
"""

from __future__ import annotations

import argparse
import itertools
import math
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from bench_sim import simulator

from gimbalctl.bus import JointBus
from gimbalctl.config.rig import load_config

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "sts3215-so100.toml"
NAMES = ("pan", "tilt", "roll")
RETRIES = 2  # as the config's bus.retries: a reply late on a loaded machine is asked again


def lerobot_missing() -> str | None:
    """Why LeRobot's Feetech bus cannot be imported here, or None when it can."""
    try:
        import lerobot.motors.feetech  # noqa: F401
    except ImportError as e:
        return f"lerobot is not installed ({e}); pip install -e '.[bench]'"
    return None


def goals(n: int) -> tuple[float, float, float]:
    """A slowly varying goal in radians, so every cycle writes new values."""
    a = 0.5 * math.sin(n / 50)
    return a, -a, a / 2


def gimbalctl_cycle(port: str) -> tuple[Callable[[int], object], Callable[[], None]]:
    joints = JointBus.open(load_config(CONFIG).with_port(port))
    return (lambda n: joints.cycle(goals(n))), joints.close


def lerobot_cycle(port: str) -> tuple[Callable[[int], object], Callable[[], None]]:
    from lerobot.motors import Motor, MotorCalibration, MotorNormMode
    from lerobot.motors.feetech import FeetechMotorsBus

    motors = {name: Motor(n, "sts3215", MotorNormMode.DEGREES)
              for n, name in enumerate(NAMES, 1)}
    calibration = {name: MotorCalibration(id=n, drive_mode=0, homing_offset=0, range_min=0,
                                          range_max=4095)
                   for n, name in enumerate(NAMES, 1)}
    bus = FeetechMotorsBus(port, motors, calibration)
    bus.connect()

    def cycle(n: int) -> object:
        bus.sync_write("Goal_Position", {name: math.degrees(g)
                                         for name, g in zip(NAMES, goals(n), strict=True)})
        return bus.sync_read("Present_Position", num_retry=RETRIES)
    return cycle, bus.disconnect


RUN = 20  # cycles in one turn


def compare(n: int) -> dict[str, float]:
    """Median cycle times (ms) of both, taking turns on one simulator pty."""
    samples: dict[str, list[float]] = {"gimbalctl": [], "lerobot": []}
    with simulator("wire", CONFIG) as port:
        ours, close_ours = gimbalctl_cycle(port)
        try:
            theirs, close_theirs = lerobot_cycle(port)
            try:
                cycles = {"gimbalctl": ours, "lerobot": theirs}
                for turn in range(-2, n // (RUN - 2) + 1):  # two turns each to warm up
                    for name in (cycles if turn % 2 else reversed(cycles)):
                        starts = []
                        for i in range(RUN):
                            starts.append(time.perf_counter())
                            cycles[name](turn * RUN + i)
                        if turn >= 0:
                            samples[name] += [(b - a) * 1000.0
                                              for a, b in itertools.pairwise(starts[1:])]
            finally:
                close_theirs()
        finally:
            close_ours()
    return {name: statistics.median(s) for name, s in samples.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=2000, help="cycles of each")
    args = parser.parse_args()
    if reason := lerobot_missing():
        print(f"skipped: {reason}")
        return
    medians = compare(args.n)
    for name, p50 in medians.items():
        print(f"{name:10} p50 {p50:7.3f} ms  {1000.0 / p50:7.0f} cycles/s")
    print(f"gimbalctl rate / LeRobot rate: {medians['lerobot'] / medians['gimbalctl']:.3f}")


if __name__ == "__main__":
    main()
