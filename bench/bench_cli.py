"""Start-up time of the command line, against a bare Python start.

Runs ``gimbalctl --help``, ``gimbalctl config check`` (no servo touched) and a
one-shot ``gimbalctl status`` on a fresh sim:// bus as subprocesses, and
``python -c pass`` as the reference, alternately, and prints each median wall
and CPU time and their ratios to the reference.  ``python -c "import click"`` is
the floor any click command line starts from.

The runs use a bytecode cache (in a temporary directory, warmed by one run of
each), as an installed gimbalctl has: with ``PYTHONDONTWRITEBYTECODE=1`` every
run would compile each module from source again.  ``--cold`` measures that.

Run: ``python bench/bench_cli.py [--n 20] [--cold]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = "python -c pass (reference)"
CLICK = "python -c 'import click'"
CASES = {
    REFERENCE: [sys.executable, "-c", "pass"],
    CLICK: [sys.executable, "-c", "import click"],
    "gimbalctl --help": [sys.executable, "-m", "gimbalctl", "--help"],
    "gimbalctl config check": [sys.executable, "-m", "gimbalctl", "config", "check",
                               str(ROOT / "configs" / "sim-xm430-w350.toml")],
    "gimbalctl status (sim://)": [sys.executable, "-m", "gimbalctl", "--port",
                                  "sim://bench-cli?state=none", "status"],
}


def measure(n: int, cold: bool = False) -> dict[str, tuple[float, float]]:
    """(wall, CPU) median ms of each case over ``n`` alternating runs.

    The CPU time (user + system of the child) is the steadier figure on a shared machine:
    waiting for a core counts in wall time only.
    """
    env = {k: v for k, v in os.environ.items()
           if k != "PYTHONDONTWRITEBYTECODE" and not k.startswith("GIMBALCTL_")}
    wall: dict[str, list[float]] = {name: [] for name in CASES}
    cpu: dict[str, list[float]] = {name: [] for name in CASES}
    with tempfile.TemporaryDirectory(prefix="bench-cli-pyc-") as cache:
        if cold:
            env["PYTHONDONTWRITEBYTECODE"] = "1"
        else:
            env["PYTHONPYCACHEPREFIX"] = cache
            for argv in CASES.values():
                subprocess.run(argv, check=True, capture_output=True, env=env)
        for _ in range(n):
            for name, argv in CASES.items():
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                start = time.perf_counter()
                subprocess.run(argv, check=True, capture_output=True, env=env)
                wall[name].append((time.perf_counter() - start) * 1e3)
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu[name].append((after.ru_utime - before.ru_utime
                                  + after.ru_stime - before.ru_stime) * 1e3)
    return {name: (statistics.median(wall[name]), statistics.median(cpu[name]))
            for name in CASES}


def run_all(n: int, cold: bool = False) -> dict[str, float]:
    """The median wall time (ms) of each case over ``n`` alternating runs."""
    return {name: wall for name, (wall, _) in measure(n, cold).items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20, help="runs of each")
    parser.add_argument("--cold", action="store_true",
                        help="no bytecode cache: compile every module from source each run")
    args = parser.parse_args()
    medians = measure(args.n, args.cold)
    wall_ref, cpu_ref = medians[REFERENCE]
    print(f"{'':28} {'wall':>9} {'ratio':>6} {'extra':>9}   {'CPU':>9} {'ratio':>6}")
    for name, (wall, cpu) in medians.items():
        print(f"{name:28} {wall:6.1f} ms {wall / wall_ref:5.2f}x {wall - wall_ref:+6.1f} ms   "
              f"{cpu:6.1f} ms {cpu / cpu_ref:5.2f}x")


if __name__ == "__main__":
    main()
