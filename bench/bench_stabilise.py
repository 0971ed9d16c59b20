"""Stabilisation on a moving base: the camera's earth-frame error against the servo-lag floor.

The built-in rig on the simulator's stepped time holds the camera level ahead while its
base rolls and pitches ±10° at 0.5, 1.0 and 1.2 Hz, while it turns at 30°/s (yaw locked:
the camera holds north), and while it turns so wobbling at 1 Hz (yaw following: the
camera level at the vehicle's heading).  The base's attitude is fed at 20 or 50 Hz, 10 to
40 ms late, the delay declared (stamped when it was true) or not (stamped on arrival).
The error each control cycle is the angle between the true base ⊗ the measured joints'
orientation and the earth-frame target, after the first 2 s (the ease in); RMS and worst.

Beside each motion: the camera unstabilised (no feed), and the floor: a perfect feed (the
true attitude and angular velocity every cycle, no delay), so what is left is the servos'
and the loop's own lag.  Target, on a 50 Hz feed with 20 ms declared delay:
RMS <= 1.25 x floor RMS + 0.1° and worst <= 1.25 x floor worst + 0.3°.

Run: ``python bench/bench_stabilise.py [--quick]`` (``--quick``: 1.0 Hz and the turn only,
shorter runs).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' flight harness

from gimbalctl.motion.base_motions import BaseMotion, Tilt, wobble
from gimbalctl.orientation.quaternion import Quaternion
from tests.gimbalctl.base_motion import fly, rms, stepped_gimbal

SETTLE_S = 2.0
FEEDS = ((50.0, 0.01), (50.0, 0.02), (50.0, 0.04), (20.0, 0.01), (20.0, 0.02), (20.0, 0.04))
TARGET = (50.0, 0.02)


def motions(quick: bool) -> list[tuple[str, BaseMotion, str]]:
    """(name, motion, the stabiliser's yaw) of each case."""
    cases = [(f"wobble {hz} Hz", BaseMotion(Tilt(wobble=10, hz=hz), Tilt(wobble=10, hz=hz)),
              "follow") for hz in ((1.0,) if quick else (0.5, 1.0, 1.2))]
    # (from 120° right of north to 120° left: the pan's ±180° holds north all the way)
    cases.append(("turn, yaw lock", BaseMotion(turn_dps=30.0, heading_deg=-120.0), "lock"))
    cases.append(("turn+wobble", wobble(10, 10, 1.0, turn_dps=30.0), "follow"))
    return cases


def measure(motion: BaseMotion, yaw: str, seconds: float, **feed: object
            ) -> tuple[float, float]:
    """(RMS, worst) earth-frame error in degrees of one run after SETTLE_S."""
    with stepped_gimbal() as gimbal:
        gimbal.stabilise(yaw=yaw)
        gimbal.follow(Quaternion.identity(), timeout=3600.0)  # level: north, or the heading
        run = fly(gimbal, motion, seconds, **feed)  # type: ignore[arg-type]
        forward = gimbal.model.forward
    errors = []
    for t, joints in zip(run.t, run.joints, strict=True):
        if t >= SETTLE_S:
            base = motion.at(t)  # level ahead: north, or the vehicle's heading
            heading = base.as_euler("ZYX")[0] if yaw == "follow" else 0.0
            level = Quaternion.from_euler("ZYX", (heading, 0.0, 0.0))
            errors.append(math.degrees((base * forward(joints)).angle_to(level)))
    return rms(errors), max(errors)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    seconds = 5.0 if args.quick else 8.0
    met, ratios = [], []
    print(f"{'motion':<14} {'feed':<22} {'RMS °':>7} {'worst °':>8} {'RMS/floor':>10} "
          f"{'worst/floor':>12}")
    for name, motion, heading in motions(args.quick):
        floor = measure(motion, heading, seconds, feed_hz=100.0, exact_rate=True)
        loose = measure(motion, heading, seconds, feed_hz=None)
        rows = [("floor (perfect feed)", floor), ("no stabilisation", loose)]
        for hz, delay in FEEDS:
            for declared in (True, False):
                figure = measure(motion, heading, seconds, feed_hz=hz, delay=delay,
                                 declared=declared)
                label = f"{hz:.0f} Hz {delay * 1e3:.0f} ms {'decl' if declared else 'undecl'}"
                rows.append((label, figure))
                ratios.append(figure[0] / max(floor[0], 1e-3))
                if (hz, delay) == TARGET and declared:
                    ok = (figure[0] <= 1.25 * floor[0] + 0.1
                          and figure[1] <= 1.25 * floor[1] + 0.3)
                    met.append((name, ok, figure, floor))
        for label, (r, w) in rows:
            print(f"{name:<14} {label:<22} {r:7.3f} {w:8.3f} {r / max(floor[0], 1e-3):10.2f} "
                  f"{w / max(floor[1], 1e-3):12.2f}")
    print(f"\nmedian RMS/floor over every fed case: {statistics.median(ratios):.2f}")
    print("target (50 Hz, 20 ms declared): RMS <= 1.25 x floor + 0.1°, "
          "worst <= 1.25 x floor + 0.3°")
    for name, ok, (r, w), (fr, fw) in met:
        print(f"  {name:<14} {'met' if ok else 'MISSED'}: RMS {r:.3f}° (bound "
              f"{1.25 * fr + 0.1:.3f}°), worst {w:.3f}° (bound {1.25 * fw + 0.3:.3f}°)")
    return 0 if all(ok for _, ok, _, _ in met) else 1


if __name__ == "__main__":
    sys.exit(main())
