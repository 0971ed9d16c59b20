"""Start-up time of the command line, against a bare Python start.

Runs ``gimbalctl --help``, ``gimbalctl config check`` (no servo touched), a
one-shot ``gimbalctl status`` on a fresh sim:// bus, and ``gimbalctl status`` through a
serve running beside them (the help and both statuses take the lean path: no click), as
subprocesses, and ``python -c pass`` as the reference, alternately, and prints each
median wall and CPU time and their ratios to the reference.  ``python -c "import
click"`` is the floor any click command line starts from.

The runs use a bytecode cache (in a temporary directory, warmed by one run of
each), as an installed gimbalctl has: with ``PYTHONDONTWRITEBYTECODE=1`` every
run would compile each module from source again.  ``--cold`` measures that.

A second table times the same start-up from inside fresh processes (the median of
as many): ``--help``'s ``main()`` (the stored text), then importing ``gimbalctl.cli.app``
(click and the command table, as any other command does), and a status's ``main()`` the
first time (with the imports it makes) and again in the same process (its work alone).

Run: ``python bench/bench_cli.py [--n 20] [--cold]``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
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
    "gimbalctl status (serve)": [sys.executable, "-m", "gimbalctl", "--port",
                                 "sim://bench-cli-serve", "status"],
}
SERVE = [sys.executable, "-m", "gimbalctl", "--port", "sim://bench-cli-serve?state=none",
         "serve"]


@contextlib.contextmanager
def serving() -> Iterator[None]:
    """A serve for the ``status (serve)`` case, running until the block ends."""
    process = subprocess.Popen(SERVE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                               text=True)
    try:
        assert process.stdout is not None
        if not process.stdout.readline().startswith("serving "):
            raise SystemExit("the serve for the status (serve) case did not start")
        yield
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=30)


def measure(n: int, cold: bool = False) -> dict[str, tuple[float, float]]:
    """(wall, CPU) median ms of each case over ``n`` alternating runs.

    The CPU time (user + system of the child) is the steadier figure on a shared machine:
    waiting for a core counts in wall time only.
    """
    env = {k: v for k, v in os.environ.items()
           if k != "PYTHONDONTWRITEBYTECODE" and not k.startswith("GIMBALCTL_")}
    wall: dict[str, list[float]] = {name: [] for name in CASES}
    cpu: dict[str, list[float]] = {name: [] for name in CASES}
    with tempfile.TemporaryDirectory(prefix="bench-cli-pyc-") as cache, serving():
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


# Run in a fresh process: main() as the program runs it (sys.argv, no arguments), so
# start-up behaves as it does from the command line; prints the phases' times in ms.
IN_PROCESS = """
import contextlib, io, json, sys, time
status = ["gimbalctl", "--port", "sim://bench-cli-in?state=none", "status"]
def run(argv):
    sys.argv = argv
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        main()
    return (time.perf_counter() - start) * 1e3
from gimbalctl.cli import main, startup
if sys.argv[1] == "help":
    shown = run(["gimbalctl", "--help"])
    startup.begin(program=True)  # as main() does before it imports the commands
    start = time.perf_counter()
    import gimbalctl.cli.app
    imported = (time.perf_counter() - start) * 1e3
    print(json.dumps({"help": shown, "import": imported}))
else:
    first = run(status)
    print(json.dumps({"first": first, "again": run(status)}))
"""
IN_PROCESS_ROWS = {
    ("help", "help"): "--help main()",
    ("help", "import"): "import gimbalctl.cli.app",
    ("status", "first"): "status main(), first",
    ("status", "again"): "status main(), again",
}


def measure_in_process(n: int) -> dict[str, float]:
    """Median ms of each in-process phase over ``n`` fresh processes of each kind."""
    env = {k: v for k, v in os.environ.items()
           if k != "PYTHONDONTWRITEBYTECODE" and not k.startswith("GIMBALCTL_")}
    found: dict[tuple[str, str], list[float]] = {key: [] for key in IN_PROCESS_ROWS}
    with tempfile.TemporaryDirectory(prefix="bench-cli-pyc-") as cache:
        env["PYTHONPYCACHEPREFIX"] = cache
        for run in range(n + 1):  # the first run of each fills the bytecode cache
            for kind in ("help", "status"):
                done = subprocess.run([sys.executable, "-c", IN_PROCESS, kind], check=True,
                                      capture_output=True, text=True, env=env)
                if run:
                    for phase, ms in json.loads(done.stdout).items():
                        if (kind, phase) in found:
                            found[(kind, phase)].append(ms)
    return {IN_PROCESS_ROWS[key]: statistics.median(times) for key, times in found.items()}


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
    if not args.cold:
        print("\nin-process (median of fresh processes)")
        for name, ms in measure_in_process(args.n).items():
            print(f"{name:28} {ms:6.1f} ms")


if __name__ == "__main__":
    main()
