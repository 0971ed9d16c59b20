"""Round trips through the unmodified dynamixel_sdk to ``python -m firmware_sim --pty``,
what a reply costs after long motion, and how long an old saved state takes to load.

1. ping(1) and a 3-servo GroupSyncRead of Present Position over the pty, with wire timing
   off and on: medians and p99 next to the wire time computed from the packet sizes (10 bits
   a byte at the line baud; the rig's Return Delay Time is 0). Protocol 2.0 sizes: an
   instruction is 10 bytes plus its parameters, a status 11 bytes plus its data.
2. The simulator's own work before a reply can start, after 0, 1, 10 and 100 s of the three
   servos moving (long position moves, reversed each time) since the last instruction: a Link
   on a stepped clock is moved on by that time, then a ping is fed to it. The reply may
   start at wire time plus Return Delay Time; the work must stay within 0.2 ms of that,
   whatever the time elapsed.
3. Loading a saved ``sim://`` state 30 days old, beside loading one just saved.

    .venv/bin/python bench/bench_sim.py [--n 500]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import dynamixel_sdk as dxl

from firmware_sim import rig, state
from firmware_sim.bus import SimBus
from firmware_sim.clock import ManualClock
from firmware_sim.link import Link
from firmware_sim.protocols import dynamixel2

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "sim-xm430-w350.toml"
BAUD = 1_000_000
PRESENT_POSITION = 132  # XM430-W350 control table, e-Manual
IDS = (1, 2, 3)


@contextmanager
def simulator(timing: str, config: Path = CONFIG) -> Iterator[str]:
    """A simulator process serving ``config``'s servos on a pty; yields the pty path."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "firmware_sim", "--config", str(config), "--pty",
         "--timing", timing],
        stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        yield proc.stdout.readline().strip()
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def measure(call: Callable[[], bool], n: int) -> tuple[list[float], int]:
    """Times (ms) of the round trips that succeeded, and how many timed out (on a loaded
    machine a reply can miss the SDK's fixed timeout)."""
    times, failed = [], 0
    for _ in range(n):
        start = time.perf_counter()
        if call():
            times.append((time.perf_counter() - start) * 1000.0)
        else:
            failed += 1
    return times, failed


def wire_ms(instruction_params: int, status_data: list[int]) -> float:
    """Wire time of one Protocol 2.0 transaction at BAUD, in ms."""
    nbytes = 10 + instruction_params + sum(11 + d for d in status_data)
    return nbytes * 10 / BAUD * 1000.0


def run(timing: str, n: int) -> None:
    with simulator(timing) as path:
        port = dxl.PortHandler(path)
        packets = dxl.PacketHandler(2.0)
        assert port.openPort() and port.setBaudRate(BAUD)
        group = dxl.GroupSyncRead(port, packets, PRESENT_POSITION, 4)
        for i in IDS:
            group.addParam(i)

        def ping() -> bool:
            return bool(packets.ping(port, 1)[1] == dxl.COMM_SUCCESS)

        def sync_read() -> bool:
            return bool(group.txRxPacket() == dxl.COMM_SUCCESS)

        cases = (("ping", ping, wire_ms(0, [3])),  # status: model number, firmware version
                 ("sync_read x3", sync_read, wire_ms(4 + len(IDS), [4] * len(IDS))))
        for name, call, wire in cases:
            times, failed = measure(call, n)
            median = statistics.median(times)
            p99 = statistics.quantiles(times, n=100)[98]
            print(f"timing={timing:<4}  {name:<13} median {median:6.3f} ms  p99 {p99:6.3f} ms"
                  f"  wire {wire:6.3f} ms  median/wire {median / wire:5.2f}  "
                  f"timed out {failed}/{n}")
        port.closePort()


SWEEP = 1_000_000  # ticks: a goal far enough away that a move lasts minutes


def moving_link() -> tuple[Link, ManualClock]:
    """Three XM430-W350 in extended position mode on a slow profile (10 units, 37 rpm;
    1 unit of acceleration), on a stepped clock."""
    servos = rig.default_rig()
    for servo in servos:
        servo.poke_item("Operating_Mode", 4)
        servo.poke_item("Profile_Velocity", 10)
        servo.poke_item("Profile_Acceleration", 1)
        servo.poke_item("Torque_Enable", 1)
    clock = ManualClock()
    return Link(SimBus(servos), clock), clock


def sweep(link: Link, n: int) -> None:
    """Send every servo toward the other end of the sweep: the motion goes on, through
    accelerations, cruises and reversals."""
    for servo in link.bus.servos:
        servo.poke_item("Goal_Position", SWEEP if n % 2 == 0 else -SWEEP)


def reply_work_after_motion(n: int) -> None:
    """Wall time from a ping reaching the simulator to its reply being on the wire, after
    ``gap`` seconds of motion since the instruction before."""
    ping = dynamixel2.instruction_packet(1, dynamixel2.PING)
    wire = wire_ms(0, [3])
    for gap in (0.0, 1.0, 10.0, 100.0):
        link, clock = moving_link()
        times = []
        for rep in range(n):
            sweep(link, rep)
            clock.advance(gap)
            start = time.perf_counter()
            link.write(ping)
            times.append((time.perf_counter() - start) * 1000.0)
            clock.advance(wire / 1000.0)
            if len(link.read(64)) != 14:
                raise RuntimeError("the ping was not answered")
        median = statistics.median(times)
        print(f"after {gap:5.0f} s of motion  reply work median {median:6.3f} ms  "
              f"p99 {statistics.quantiles(times, n=100)[98]:6.3f} ms  wire {wire:6.3f} ms  "
              f"(work + wire)/wire {(median + wire) / wire:5.2f}")


def state_load_times(n: int) -> None:
    """state.load of a state saved just now, and of one saved 30 days ago."""
    with tempfile.TemporaryDirectory() as home:
        os.environ["XDG_STATE_HOME"] = home
        link, _ = moving_link()
        sweep(link, 0)
        state.save("bench", link.bus)
        path = state.state_path("bench")
        fresh = path.read_text()
        document = json.loads(fresh)
        document["saved_at"] -= 30 * 86400.0
        old = json.dumps(document)
        figures = {}
        for label, text in (("just saved", fresh), ("30 days old", old)):
            times = []
            for _ in range(n):
                path.write_text(text)
                start = time.perf_counter()
                state.load("bench")
                times.append((time.perf_counter() - start) * 1000.0)
            figures[label] = statistics.median(times)
        print(f"state load  just saved median {figures['just saved']:6.3f} ms  30 days old "
              f"median {figures['30 days old']:6.3f} ms  ratio "
              f"{figures['30 days old'] / figures['just saved']:5.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=500, help="round trips per figure")
    args = parser.parse_args()
    for timing in ("none", "wire"):
        run(timing, args.n)
    reply_work_after_motion(args.n)
    state_load_times(min(args.n, 200))


if __name__ == "__main__":
    main()
