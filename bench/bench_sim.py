"""Round trips through the unmodified dynamixel_sdk to ``python -m firmware_sim --pty``.

Measures ping(1) and a 3-servo GroupSyncRead of Present Position, with wire timing off and
on, and prints medians and p99 next to the wire time computed from the packet sizes (10 bits
a byte at the line baud; the rig's Return Delay Time is 0). Protocol 2.0 sizes: an
instruction is 10 bytes plus its parameters, a status 11 bytes plus its data.

    .venv/bin/python bench/bench_sim.py [--n 500]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import dynamixel_sdk as dxl

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "sim-xm430-w350.toml"
BAUD = 1_000_000
PRESENT_POSITION = 132  # XM430-W350 control table, e-Manual
IDS = (1, 2, 3)


@contextmanager
def simulator(timing: str) -> Iterator[str]:
    """A simulator process serving CONFIG on a pty; yields the pty path."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "firmware_sim", "--config", str(CONFIG), "--pty",
         "--timing", timing],
        stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        yield proc.stdout.readline().strip()
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def measure(call: Callable[[], bool], n: int) -> list[float]:
    times = []
    for _ in range(n):
        start = time.perf_counter()
        if not call():
            raise RuntimeError("a round trip failed")
        times.append((time.perf_counter() - start) * 1000.0)
    return times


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
            times = measure(call, n)
            median = statistics.median(times)
            p99 = statistics.quantiles(times, n=100)[98]
            print(f"timing={timing:<4}  {name:<13} median {median:6.3f} ms  p99 {p99:6.3f} ms"
                  f"  wire {wire:6.3f} ms  median/wire {median / wire:5.2f}")
        port.closePort()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=500, help="round trips per figure")
    args = parser.parse_args()
    for timing in ("none", "wire"):
        run(timing, args.n)


if __name__ == "__main__":
    main()
