"""Setpoint-to-first-goal latency of a serve: through MAVLink and through the local API.

The gimbal holds still on the simulated 1 Mbps bus (wire timing on) with the
control loop at 100 Hz, a setpoint arrives, and the latency is the time from
sending it to the first sync write of a new goal on the wire (from the bus
log's wall-clock stamps).  Three ways in, all measured in the same run:

- reference: the controller's own follow (a job in the loop thread that sets
  the setpoint: what every way in ends up doing);
- MAVLink: GIMBAL_DEVICE_SET_ATTITUDE from a pymavlink peer over loopback UDP;
- API: POST /api/follow over the Unix socket (aiohttp's client).

Prints the median and p90 of each and the ratio of each median to the
reference's.  Run: ``python bench/bench_serve.py [--samples 30]``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import socket
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import aiohttp
from aiohttp import web

from gimbalctl import default_config
from gimbalctl.config import MavlinkConfig
from gimbalctl.gimbal import Gimbal
from gimbalctl.serve import frames
from gimbalctl.serve.api import make_app
from gimbalctl.serve.controller import Controller
from gimbalctl.serve.mavlink import MavlinkEndpoint, mavutil
from gimbalctl.targets import Euler, JointAngles


def sync_writes(log: Path) -> list[tuple[float, str]]:
    """(time, hex) of every Protocol 2.0 Sync Write (instruction 0x83) on the wire."""
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    return [(r["t"], r["hex"]) for r in rows if r["dir"] == "tx" and r["hex"].split()[7] == "83"]


def first_new_goal(log: Path, sent: float) -> float:
    """Seconds from ``sent`` to the first sync write that differs from the one before it."""
    writes = sync_writes(log)
    before = [h for t, h in writes if t < sent]
    for t, h in writes:
        if t >= sent and h != before[-1]:
            return t - sent
    raise RuntimeError("no new goal reached the wire")


def measure(log: Path, controller: Controller, send: Callable[[float], None],
            samples: int) -> list[float]:
    """Latencies of ``samples`` setpoints, alternating between two pan angles."""
    out = []
    for _ in range(samples):
        time.sleep(0.6)  # settled: the loop holds, repeating one goal
        pan = -10.0 if controller.pose.joints[0] > 0 else 10.0
        sent = time.time()
        send(pan)
        time.sleep(0.3)
        out.append(first_new_goal(log, sent))
    controller.call(lambda g: g.stop())
    return out


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def reference(controller: Controller, pan: float) -> None:
    controller.follow(Euler((pan, 0.0, 0.0), degrees=True))


def via_mavlink(controller: Controller, log: Path, samples: int) -> list[float]:
    port = free_udp_port()
    settings = MavlinkConfig(f"udpout:127.0.0.1:{port}")
    peer = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                      source_component=190)
    endpoint = MavlinkEndpoint(controller, settings)
    endpoint.start()
    try:
        peer.recv_match(type="HEARTBEAT", blocking=True, timeout=10)

        def send(pan: float) -> None:
            q = frames.pitch_yaw(0.0, math.radians(-pan))  # pan left is yaw left
            peer.mav.gimbal_device_set_attitude_send(1, 154, 0, list(q.as_wxyz()),
                                                     math.nan, math.nan, math.nan)
        return measure(log, controller, send, samples)
    finally:
        endpoint.close()
        peer.close()


def via_api(controller: Controller, log: Path, samples: int) -> list[float]:
    async def main() -> list[float]:
        with tempfile.TemporaryDirectory() as tmp:
            path = str(Path(tmp) / "api.sock")
            runner = web.AppRunner(make_app(controller))
            await runner.setup()
            await web.UnixSite(runner, path).start()
            loop = asyncio.get_running_loop()
            try:
                async with aiohttp.ClientSession(
                        connector=aiohttp.UnixConnector(path=path)) as session:
                    async def post(pan: float) -> None:
                        async with session.post("http://gimbal/api/follow",
                                                json={"euler": [pan, 0, 0]}) as response:
                            assert response.status == 200, await response.text()

                    def send(pan: float) -> None:
                        asyncio.run_coroutine_threadsafe(post(pan), loop)
                    return await loop.run_in_executor(None, measure, log, controller, send,
                                                      samples)
            finally:
                await runner.cleanup()
    return asyncio.run(main())


def report(name: str, values: list[float], ref: float) -> None:
    values = sorted(values)
    p90 = values[min(len(values) - 1, math.ceil(0.9 * len(values)) - 1)]
    median = statistics.median(values)
    print(f"{name:<34} median {1000 * median:7.2f} ms   p90 {1000 * p90:7.2f} ms   "
          f"x{median / ref:5.2f} the reference")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", type=int, default=30)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "bus.jsonl"
        config = default_config().with_port(f"sim://bench-serve?state=none&log={log}")
        with Gimbal.open(config) as gimbal:
            controller = Controller(gimbal)
            controller.start()
            try:
                controller.follow(JointAngles((0.0, 0.0, 0.0))).result()  # holding
                ref = measure(log, controller, lambda pan: reference(controller, pan),
                              args.samples)
                mav = via_mavlink(controller, log, args.samples)
                api = via_api(controller, log, args.samples)
            finally:
                controller.close()
    base = statistics.median(ref)
    print(f"setpoint to first new goal on the wire, {args.samples} setpoints each, "
          f"loop at {config.control.rate_hz:g} Hz")
    report("reference (a job in the loop)", ref, base)
    report("MAVLink GIMBAL_DEVICE_SET_ATTITUDE", mav, base)
    report("API POST /api/follow", api, base)


if __name__ == "__main__":
    main()
