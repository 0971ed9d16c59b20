"""Start-up time of the command line, against a bare Python start.

Runs ``gimbalctl --help``, ``gimbalctl config check`` (no servo touched) and a
one-shot ``gimbalctl status`` on a fresh sim:// bus as subprocesses, and
``python -c pass`` as the reference, alternately, and prints each median wall
time and the ratio to the reference.

Run: ``python bench/bench_cli.py [--n 20]``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = "python -c pass (reference)"
CASES = {
    REFERENCE: [sys.executable, "-c", "pass"],
    "gimbalctl --help": [sys.executable, "-m", "gimbalctl", "--help"],
    "gimbalctl config check": [sys.executable, "-m", "gimbalctl", "config", "check",
                               str(ROOT / "configs" / "sim-xm430-w350.toml")],
    "gimbalctl status (sim://)": [sys.executable, "-m", "gimbalctl", "--port",
                                  "sim://bench-cli?state=none", "status"],
}


def run_all(n: int) -> dict[str, float]:
    """The median wall time (ms) of each case over ``n`` alternating runs."""
    times: dict[str, list[float]] = {name: [] for name in CASES}
    for _ in range(n):
        for name, argv in CASES.items():
            start = time.perf_counter()
            subprocess.run(argv, check=True, capture_output=True)
            times[name].append((time.perf_counter() - start) * 1e3)
    return {name: statistics.median(samples) for name, samples in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20, help="runs of each")
    args = parser.parse_args()
    medians = run_all(args.n)
    reference = medians[REFERENCE]
    for name, median in medians.items():
        print(f"{name:28} median {median:7.1f} ms   {median / reference:5.2f}x reference")


if __name__ == "__main__":
    main()
