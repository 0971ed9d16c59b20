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
reference's.

Then the serve under load (``--load-s``; 0 skips it): a ``gimbalctl serve`` process
on the simulated bus (wire timing on, the loop at its configured 100 Hz) tracks a
target streamed as MAVLink GIMBAL_MANAGER_SET_ATTITUDE at 5,000 messages/s (pan
turning at 20°/s), while, each from processes of their own at fixed rates, 50 HTTP
clients send 20 requests/s each (four in five ``GET /api/status``, one a dry-run
``POST /api/goto``: planned and answered, so the tracked stream goes on) and 20
WebSockets ask for status at 50 Hz.  From the bus log's wall-clock stamps: the goal
writes' rate against ``rate_hz`` (target ≥ 95 %) and the longest gap between two (target
≤ 2 periods), beside the longest period the serve's own status reports; the rate each
WebSocket got against the 50 Hz it asked for (target within 5 %); the HTTP requests
answered and their latency.  At the end, with the load still on (the MAVLink stream
turned to another gimbal so that nothing undoes it), a ``POST /api/stop``: the time to
the first braking goal on the wire (target ≤ 100 ms) and to its answer (at standstill).

Run: ``python bench/bench_serve.py [--samples 30] [--load-s 8]``.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import math
import multiprocessing
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.request import Request, urlopen

import aiohttp
from aiohttp import web

import gimbalctl
from gimbalctl import default_config
from gimbalctl.config.rig import MavlinkConfig
from gimbalctl.gimbal import Gimbal
from gimbalctl.orientation.targets import Euler, JointAngles
from gimbalctl.serve import frames
from gimbalctl.serve.api import make_app
from gimbalctl.serve.controller import ServeController
from gimbalctl.serve.mavlink import MavlinkEndpoint, mavutil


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


def measure(log: Path, controller: ServeController, send: Callable[[float], None],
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


def reference(controller: ServeController, pan: float) -> None:
    controller.follow(Euler((pan, 0.0, 0.0), degrees=True))


def via_mavlink(controller: ServeController, log: Path, samples: int) -> list[float]:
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


def via_api(controller: ServeController, log: Path, samples: int) -> list[float]:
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

# -- the serve under load ----------------------------------------------------------------

HTTP_CLIENTS, HTTP_RPS, HTTP_PROCESSES = 50, 20.0, 2
WS_CLIENTS, WS_HZ = 20, 50.0
MAVLINK_RATE, MAVLINK_BATCH_S = 5000, 0.01
PAN_START_DEG, PAN_RATE_DPS = -80.0, 20.0
GOAL_POSITION = 116  # Protocol 2.0 Goal Position: the address of the loop's sync write


def goal_writes(log: Path) -> list[tuple[float, int]]:
    """(time, the first servo's goal in ticks) of every goal Sync Write on the wire."""
    out = []
    for t, hexes in sync_writes(log):
        packet = bytes.fromhex(hexes)
        if int.from_bytes(packet[8:10], "little") == GOAL_POSITION:
            out.append((t, int.from_bytes(packet[13:17], "little", signed=True)))
    return out


def http_load(url: str, clients: int, start: float, end: float, results: Any) -> None:
    """``clients`` clients, each sending HTTP_RPS requests a second on a fixed schedule
    (a late one is skipped, not sent in a burst) from ``start`` to ``end`` (wall time)."""
    async def client(k: int, session: aiohttp.ClientSession, tally: dict[str, Any]) -> None:
        period = 1.0 / HTTP_RPS
        due = start + period * k / clients
        n = k
        while due < end:
            await asyncio.sleep(max(0.0, due - time.time()))
            if time.time() - due < period:
                n += 1
                sent = time.time()
                try:
                    if n % 5 == 0:
                        request = session.post(f"{url}/api/goto", json={
                            "euler": [30.0 * (n % 3) - 30.0, 20.0, 0.0], "dry_run": True})
                    else:
                        request = session.get(f"{url}/api/status")
                    async with request as response:
                        await response.read()
                        tally["codes"][response.status] = tally["codes"].get(
                            response.status, 0) + 1
                except aiohttp.ClientError as exc:
                    tally["codes"][type(exc).__name__] = tally["codes"].get(
                        type(exc).__name__, 0) + 1
                tally["latency"].append(time.time() - sent)
            else:
                tally["skipped"] += 1
            due += period

    async def main() -> dict[str, Any]:
        tally: dict[str, Any] = {"codes": {}, "latency": [], "skipped": 0}
        connector = aiohttp.TCPConnector(limit=clients)
        async with aiohttp.ClientSession(connector=connector) as session:
            await asyncio.gather(*(client(k, session, tally) for k in range(clients)))
        return tally
    results.put(("http", asyncio.run(main())))


def ws_load(url: str, start: float, end: float, results: Any) -> None:
    """WS_CLIENTS WebSockets asking for status at WS_HZ; the status messages each got
    between ``start`` and ``end``."""
    async def client(session: aiohttp.ClientSession) -> int:
        got = 0
        async with session.ws_connect(f"{url}/api/stream?rate_hz={WS_HZ:g}") as ws:
            while time.time() < end:
                try:
                    message = await ws.receive(timeout=max(0.01, end - time.time()))
                except TimeoutError:
                    break
                if message.type != aiohttp.WSMsgType.TEXT:
                    break
                if start <= time.time() < end and '"type": "status"' in message.data[:20]:
                    got += 1
        return got

    async def main() -> list[int]:
        async with aiohttp.ClientSession() as session:
            return list(await asyncio.gather(*(client(session) for _ in range(WS_CLIENTS))))
    results.put(("ws", asyncio.run(main())))


def mavlink_load(port: int, rate: int, start: float, end: float, elsewhere: Any,
                 results: Any) -> None:
    """GIMBAL_MANAGER_SET_ATTITUDE at ``rate`` a second from ``start`` to ``end``,
    the pan turning at PAN_RATE_DPS from PAN_START_DEG; once ``elsewhere`` is set, the
    same stream for another gimbal (read and ignored by this one)."""
    peer = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                      source_component=190)
    per_batch = max(1, round(rate * MAVLINK_BATCH_S))
    sent = 0
    yaw_rate = -math.radians(PAN_RATE_DPS)  # pan left is yaw left (MAVLink's z is down)
    due = start
    while due < end:
        time.sleep(max(0.0, due - time.time()))
        device = 171 if elsewhere.is_set() else 154
        for _ in range(per_batch):
            yaw = math.radians(-PAN_START_DEG) + yaw_rate * (time.time() - start)
            q = frames.pitch_yaw(0.0, yaw)
            peer.mav.gimbal_manager_set_attitude_send(1, 154, 0, device, list(q.as_wxyz()),
                                                      0.0, 0.0, yaw_rate)
            sent += 1
        due += MAVLINK_BATCH_S
    peer.close()
    results.put(("mavlink", sent))


def free_tcp_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def process_cpu(pid: int) -> float:
    """CPU seconds process ``pid`` has used."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def children(pid: int) -> list[int]:
    return [int(c) for task in Path(f"/proc/{pid}/task").iterdir()
            for c in (task / "children").read_text().split()]


def thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds each thread of process ``pid`` has used, by thread name."""
    out: dict[str, float] = {}
    ticks = os.sysconf("SC_CLK_TCK")
    for task in Path(f"/proc/{pid}/task").iterdir():
        stat = (task / "stat").read_text()
        name = stat[stat.index("(") + 1:stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2:].split()
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / ticks
    return out


def braking_start(writes: list[tuple[float, int]], after: float) -> float:
    """When the first goal slower than the tracked turn was written after ``after``."""
    speeds = [((t1, (g1 - g0) / (t1 - t0))) for (t0, g0), (t1, g1)
              in itertools.pairwise(writes) if t1 > t0]
    before = [v for t, v in speeds if t < after][-50:]
    cruise = statistics.median(before)
    for t, v in speeds:
        if t >= after and abs(v) < 0.8 * abs(cruise):
            return t
    raise RuntimeError("no braking goal reached the wire")


def under_load(seconds: float) -> None:
    """Run the serve under the load the module docstring lists, and print the figures."""
    ctx = multiprocessing.get_context("spawn")
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "bus.jsonl"
        config = Path(tmp) / "load.toml"
        builtin = (Path(gimbalctl.__file__).parent / "config" / "builtin.toml").read_text()
        config.write_text(builtin.replace('port = "sim://default"',
                                          f'port = "sim://bench-load?state=none&log={log}"'))
        http, udp = free_tcp_port(), free_udp_port()
        env = {**os.environ, "XDG_RUNTIME_DIR": tmp}
        serve = subprocess.Popen(
            [sys.executable, "-m", "gimbalctl", "--config", str(config), "serve",
             "--http", f"127.0.0.1:{http}", "--mavlink", f"udpin:127.0.0.1:{udp}"],
            stdout=subprocess.PIPE, text=True, env=env)
        try:
            assert serve.stdout is not None
            print(f"serve: {serve.stdout.readline().strip()}")
            url = f"http://127.0.0.1:{http}"
            results = ctx.Queue()
            elsewhere = ctx.Event()
            start = time.time() + 3.0  # every process started and connected
            end = start + seconds
            window = (start + 1.0, end)  # from the first second on: the stream under way
            workers = [ctx.Process(target=mavlink_load, args=(
                udp, MAVLINK_RATE, start, end + 3.0, elsewhere, results))]
            workers += [ctx.Process(target=http_load, args=(
                url, HTTP_CLIENTS // HTTP_PROCESSES, start, end + 3.0, results))
                for _ in range(HTTP_PROCESSES)]
            workers.append(ctx.Process(target=ws_load, args=(url, *window, results)))
            for worker in workers:
                worker.start()
            time.sleep(max(0.0, window[0] - time.time()))
            cpu_before = thread_cpu(serve.pid)
            others = {f"{w.name}": w.pid for w in workers}
            others.update({f"serve child {c}": c for c in children(serve.pid)})
            others_before = {k: process_cpu(p) for k, p in others.items()}
            time.sleep(max(0.0, end - time.time()))
            cpu = {k: v - cpu_before.get(k, 0.0) for k, v in thread_cpu(serve.pid).items()}
            others_cpu = {k: process_cpu(p) - others_before[k] for k, p in others.items()}
            status = json.loads(urlopen(f"{url}/api/status", timeout=10).read())
            status_read = time.time()
            elsewhere.set()
            time.sleep(0.05)  # the last setpoint for this gimbal has been taken up
            stop_sent = time.time()
            urlopen(Request(f"{url}/api/stop", data=b"{}", method="POST"), timeout=30).read()
            stop_answered = time.time()
            reports = [results.get(timeout=60) for _ in workers]
            got = dict(reports)
            http_tallies = [tally for kind, tally in reports if kind == "http"]
            for worker in workers:
                worker.join()
        finally:
            serve.send_signal(signal.SIGINT)
            serve.wait(timeout=30)
        writes = goal_writes(log)
    rate_hz = status["loop"]["rate_hz"]
    inside = [t for t, _ in writes if window[0] <= t < window[1]]
    gaps = [b - a for a, b in itertools.pairwise(inside)]
    # the status's longest period covers its last cycles_kept cycles: compare the wire's
    # longest gap over those same cycles (from start-up on, here)
    kept = [t for t, _ in writes if t <= status_read][-status["loop"]["cycles"]:]
    whole = max(b - a for a, b in itertools.pairwise(kept))
    achieved = (len(inside) - 1) / (inside[-1] - inside[0])
    print(f"under load for {seconds:g} s (measured over the last {window[1] - window[0]:g}):"
          f" {HTTP_CLIENTS} HTTP clients at {HTTP_RPS:g}/s, {WS_CLIENTS} WebSockets at "
          f"{WS_HZ:g} Hz, MAVLink setpoints at {MAVLINK_RATE}/s")
    print(f"  goal writes   {achieved:7.1f} /s  = {100 * achieved / rate_hz:5.1f} % of "
          f"rate_hz {rate_hz:g} (target >= 95 %)")
    print(f"  longest gap   {1000 * max(gaps):7.1f} ms = {max(gaps) * rate_hz:4.2f} periods "
          f"(target <= 2); p99 {1000 * sorted(gaps)[int(0.99 * len(gaps))]:.1f} ms; "
          f"the serve's status said {status['loop']['period_max_ms']} ms over its last "
          f"{len(kept)} cycles, where the wire's longest gap was {1000 * whole:.1f} ms")
    span = window[1] - window[0]
    print(f"  MAVLink       {got['mavlink']} setpoints sent")
    busy = sorted(cpu.items(), key=lambda kv: -kv[1])
    print(f"  serve CPU     {100 * sum(cpu.values()) / span:.0f} % of a core: " + ", ".join(
        f"{name} {100 * seconds / span:.0f} %" for name, seconds in busy if seconds > 0.01))
    print("  others CPU    " + ", ".join(f"{k} {100 * v / span:.0f} %"
                                        for k, v in others_cpu.items()))
    ws = got["ws"]
    print(f"  WebSockets    median {statistics.median(ws) / span:5.1f} Hz, lowest "
          f"{min(ws) / span:5.1f} Hz of {WS_HZ:g} asked (target within 5 %)")
    codes: dict[str, int] = {}
    latency: list[float] = []
    for tally in http_tallies:
        for code, n in tally["codes"].items():
            codes[str(code)] = codes.get(str(code), 0) + n
        latency += tally["latency"]
    latency.sort()
    print(f"  HTTP          {sum(codes.values())} answered {dict(sorted(codes.items()))}, "
          f"{sum(t['skipped'] for t in http_tallies)} skipped (late); latency median "
          f"{1000 * statistics.median(latency):.1f} ms, p99 "
          f"{1000 * latency[int(0.99 * len(latency))]:.1f} ms")
    braking = braking_start(writes, stop_sent)
    print(f"  stop          first braking goal {1000 * (braking - stop_sent):6.1f} ms after it "
          f"was sent (target <= 100 ms); answered at standstill after "
          f"{1000 * (stop_answered - stop_sent):.0f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", type=int, default=30)
    parser.add_argument("--load-s", type=float, default=8.0,
                        help="seconds under load (0: the latencies only)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "bus.jsonl"
        config = default_config().with_port(f"sim://bench-serve?state=none&log={log}")
        with Gimbal.open(config) as gimbal:
            controller = ServeController(gimbal)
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
    if args.load_s > 0:
        under_load(args.load_s)


if __name__ == "__main__":
    main()
