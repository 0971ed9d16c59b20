"""``gimbalctl follow`` on wall-clock time: a target passing 1° from the lock, piped in.

Lines go to ``gimbalctl follow --json`` at 20 Hz of wall time, without a rate (the turning
is read off the stream), on the simulated bus with its wire timing; the target turns at
30°/s from tilt 15° through 0.966° of straight down.  The camera's measured orientation,
from the ``--json`` lines at the time each says (``t``: the host's monotonic clock, which
this process reads too), is compared with the target then.  Prints the worst error after
the first second beside the target (1.25 × the bound of 0.965° + 0.02°, plus the servos'
own lag at 30°/s, about 0.5°), for a few runs.  A wall-clock figure: it moves with
what else the machine is doing, so it is measured here, not asserted in the suite.

Run: ``python bench/bench_follow.py [--runs 3]``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import threading
import time

from gimbalctl import Quaternion

R = math.radians
SECONDS, SETTLE, HZ = 3.4, 1.0, 20.0
TARGET = 1.25 * 0.965 + 0.02 + 0.5  # degrees: against the bound, plus the servos' lag
AXIS = (math.sin(R(1.0)), math.cos(R(1.0)), 0.0)
START = Quaternion.from_euler("ZYX", (0, 15, 0), degrees=True)


def path(t: float) -> Quaternion:
    """The target at ``t`` s: turning 30°/s about AXIS from START."""
    return Quaternion.from_axis_angle(AXIS, R(30.0) * t) * START


def worst_error(run: int) -> float:
    """One run's worst measured error (degrees) after SETTLE s."""
    port = f"sim://bench-follow{run}-{time.monotonic_ns()}?state=none"
    follow = subprocess.Popen(
        [sys.executable, "-m", "gimbalctl", "--port", port, "follow", "--json", "--timeout",
         "0.3", "--status-every", "0.02"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert follow.stdin is not None and follow.stdout is not None
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(follow.stdout))  # type: ignore[arg-type]
    reader.start()
    try:
        first = json.dumps({"quat": list(path(0.0).as_wxyz())}) + "\n"
        for _ in range(30):  # at the start, still, for 1.5 s
            follow.stdin.write(first)
            follow.stdin.flush()
            time.sleep(1.0 / HZ)
        t0 = time.monotonic()
        while (t := time.monotonic() - t0) < SECONDS:
            follow.stdin.write(json.dumps({"quat": list(path(t).as_wxyz())}) + "\n")
            follow.stdin.flush()
            time.sleep(max(0.0, 1.0 / HZ - (time.monotonic() - t0 - t)))
        end = time.monotonic()
        follow.stdin.close()
        if follow.wait(timeout=30) != 0:
            raise RuntimeError(follow.stderr.read() if follow.stderr else "follow failed")
    finally:
        follow.kill()
        reader.join()
    records = [json.loads(line) for line in lines]
    errors = [path(r["t"] - t0).angle_to(Quaternion(*r["quaternion"]))
              for r in records if t0 + SETTLE < r["t"] < end]
    return math.degrees(max(errors))


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    worst = [worst_error(k) for k in range(args.runs)]
    print(f"gimbalctl follow, 1° from the lock, 20 Hz, no rate given, {args.runs} runs: worst "
          f"measured error median {statistics.median(worst):.3f}°, highest {max(worst):.3f}° "
          f"(each: {', '.join(f'{w:.3f}' for w in worst)}); target {TARGET:.3f}°")


if __name__ == "__main__":
    main()
