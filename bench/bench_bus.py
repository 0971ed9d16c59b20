"""The control cycle through gimbalctl's bus layer and the real SDKs, on the simulator.

One cycle is ``JointBus.cycle``: a sync read of three present positions (on Protocol 1.0,
which has no Sync Read, a read of each servo, as the bus does it), then a sync write of
three goal positions, on ``sim://bench?state=none&timing=wire`` at 1 Mbps with Return Delay
Time 0, so the simulator paces every byte at the baud. The reference is the wire-time limit
computed from the real packet sizes, taken from the bus log of a few cycles: every byte the
host sent and the servos answered between one sync write and the next, at 10 bits a byte.
Printed per protocol: cycles per second, p50 and p99 period, and the ratio of the limit to
the median period.

    .venv/bin/python bench/bench_bus.py [--n 2000]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import tempfile
import time
from pathlib import Path

from gimbalctl.bus import JointBus
from gimbalctl.bus.dynamixel import Protocol2Bus
from gimbalctl.config.models import servo_model
from gimbalctl.config.rig import GimbalConfig, parse_config

BAUD = 1_000_000
RIGS = {  # name: (protocol, model, fast sync read)
    "dynamixel2 sync read": ("dynamixel2", "XM430-W350", False),
    "dynamixel2 fast sync read": ("dynamixel2", "XM430-W350", True),
    "dynamixel1 per-servo reads": ("dynamixel1", "AX-12A", False),
    "feetech-sts sync read": ("feetech-sts", "STS3215", False),
    "feetech-scs sync read": ("feetech-scs", "SCS0009", False),
}


def config(protocol: str, model: str, port: str) -> GimbalConfig:
    middle = (servo_model(model).tick_max + 1) // 2
    axes = [{"name": name, "axis": axis, "servo": {"id": n, "model": model},
             "min_deg": -90.0, "max_deg": 90.0, "zero_ticks": middle, "direction": 1,
             "max_speed_dps": 180.0, "max_accel_dps2": 720.0}
            for n, (name, axis) in enumerate((("pan", "z"), ("tilt", "y"), ("roll", "x")), 1)]
    return parse_config({"name": "bench", "axes": axes,
                         "bus": {"protocol": protocol, "port": port, "baudrate": BAUD,
                                 "timeout_ms": 50, "retries": 0}})


def opened(protocol: str, model: str, fast: bool, options: str = "") -> JointBus:
    servos = ",".join(f"{n}:{model}" for n in (1, 2, 3))
    port = f"sim://bench?state=none&timing=wire&servos={servos}{options}"
    joints = JointBus.open(config(protocol, model, port))
    if isinstance(joints.bus, Protocol2Bus):
        joints.bus.use_fast_sync_read = fast
    return joints


def goals(n: int) -> tuple[float, float, float]:
    """A slowly varying goal, so every cycle writes new values."""
    a = 0.5 * math.sin(n / 50)
    return a, -a, a / 2


def wire_limit_ms(protocol: str, model: str, fast: bool, cycles: int = 20) -> float:
    """The wire time of one cycle, from the bytes the bus log shows for ``cycles`` cycles."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "bus.jsonl"
        with opened(protocol, model, fast, f"&log={log}") as joints:
            for n in range(cycles + 1):
                joints.cycle(goals(n))
        frames = [json.loads(line) for line in log.read_text().splitlines()]
    starts = [n for n, f in enumerate(frames) if f.get("inst") == "sync_write"][-cycles - 1:]
    nbytes = sum(len(bytes.fromhex(f["hex"])) for f in frames[starts[0]:starts[-1]])
    return nbytes / cycles * 10 / BAUD * 1000.0


def measure(protocol: str, model: str, fast: bool, n: int) -> list[float]:
    periods = []
    with opened(protocol, model, fast) as joints:
        for i in range(50):  # warm-up
            joints.cycle(goals(i))
        last = time.perf_counter()
        for i in range(n):
            joints.cycle(goals(i))
            now = time.perf_counter()
            periods.append((now - last) * 1000.0)
            last = now
        assert joints.stats.total.retries == 0, "a cycle needed a retry"
    return periods


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=2000, help="cycles per protocol")
    args = parser.parse_args()
    print(f"{'cycle':28} {'cycles/s':>9} {'p50 ms':>8} {'p99 ms':>8} {'wire ms':>8} "
          f"{'ratio':>6}")
    for name, (protocol, model, fast) in RIGS.items():
        limit = wire_limit_ms(protocol, model, fast)
        periods = sorted(measure(protocol, model, fast, args.n))
        p50 = statistics.median(periods)
        p99 = periods[int(0.99 * (len(periods) - 1))]
        print(f"{name:28} {1000.0 / p50:9.0f} {p50:8.3f} {p99:8.3f} {limit:8.3f} "
              f"{limit / p50:6.2f}")


if __name__ == "__main__":
    main()
