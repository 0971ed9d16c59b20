"""One tracker, whichever way a target streams in: each way passes the same target 1° from
the lock without a rate given, and keeps as near it as the geometry allows.

The target turns at 30°/s from tilt 15° through 0.966° of straight down (bench_track's
"1°" case); no controller, even one that knows the path ahead, keeps nearer than 0.965°
at the worst (bench_track's bound). The target for every way in: the commanded worst
error within 1.25× that + 0.02°, where a tracker blind to the lock is 4× off it. Setpoints
stream at 20 Hz (rates are renewed at 10 Hz) on the serve's stepped time, and the
commanded orientation is checked at every cycle's own time from the first second on.
``gimbalctl follow`` on wall-clock time is measured by bench/bench_follow.py (a wall-clock
figure moves with the machine's load; its CLI path hands each line to ``Gimbal.follow``).
"""

from __future__ import annotations

import asyncio
import json
import math
from collections.abc import Awaitable, Callable
from typing import Any

import pytest
from aiohttp.test_utils import TestClient, TestServer

from gimbalctl.motion.tracking import turned_at
from gimbalctl.serve import frames
from gimbalctl.serve.api import make_app
from gimbalctl.serve.controller import ServeController
from tests.gimbalctl.test_gimbal import open_sim
from tests.gimbalctl.test_gimbal_streaming import lock_passage, stream
from tests.gimbalctl.test_mavlink_serve import GIMBAL, NAN, mavlink_rig, sync

from .serve_rigs import gated, running_controller

R = math.radians
SPEED, MISS = 30.0, 1.0
AXIS = (math.sin(R(MISS)), math.cos(R(MISS)), 0.0)  # the passage turns about this
SPIN = tuple(R(SPEED) * a for a in AXIS)
WITHIN = 1.25 * 0.965 + 0.02  # degrees: the target, against the bound
SECONDS, SETTLE = 3.4, 1.0
PATH = lock_passage(MISS, SPEED)

Send = Callable[[float], Awaitable[None]]


def test_gimbal_follow() -> None:
    gimbal, _ = open_sim()
    try:
        gimbal.goto(PATH(0.0))
        commanded, _, _ = stream(gimbal, PATH, None, SECONDS, settle=SETTLE)
    finally:
        gimbal.close()
    assert commanded < WITHIN


def test_a_rate_command() -> None:
    """A Rate renewed at 10 Hz turns the reference exactly; the tracker passes the lock on it."""
    from gimbalctl.orientation.targets import Rate
    gimbal, _ = open_sim()
    try:
        gimbal.goto(PATH(0.0))
        t0, worst = gimbal.clock.monotonic(), 0.0
        start = gimbal.model.forward(gimbal.commanded.position)
        while (t := gimbal.clock.monotonic() - t0) < SECONDS:
            gimbal.follow(Rate(SPIN, "base", 0.3))  # type: ignore[arg-type]
            gimbal.step(0.1)
            if t > SETTLE:
                ideal = turned_at(start, SPIN, "base", gimbal.clock.monotonic() - t0)  # type: ignore[arg-type]
                worst = max(worst, gimbal.model.forward(gimbal.commanded.position).angle_to(ideal))
    finally:
        gimbal.close()
    assert math.degrees(worst) < WITHIN


async def passed(ctl: ServeController, send: Send, every: float) -> float:
    """Send the passage with ``send(t)`` every ``every`` s of the serve's stepped time; the
    worst commanded error (deg) at the cycles' own times, after SETTLE s."""
    clock, model = gated(ctl), ctl.model
    t0, due, worst = clock.monotonic(), 0.0, 0.0
    while (t := clock.monotonic() - t0) < SECONDS:
        if t >= due - 1e-9:
            await send(t)
            due = t + every
        await asyncio.to_thread(clock.run, 0.01)
        pose = ctl.pose
        if pose.t - t0 > SETTLE:
            worst = max(worst, model.forward(pose.goals).angle_to(PATH(pose.t - t0)))
    return math.degrees(worst)


def to_start(ctl: ServeController) -> None:
    ctl.follow(PATH(0.0)).result()
    gated(ctl).run(3.0)


def quat(t: float) -> list[float]:
    return list(PATH(t).as_wxyz())


def on_api(way: Callable[[ServeController, Any], Send], every: float) -> float:
    """The worst commanded error of the passage sent through the local API ``way``."""
    with running_controller(stepped=True) as ctl:
        async def main() -> float:
            to_start(ctl)
            async with TestClient(TestServer(make_app(ctl))) as client:
                return await passed(ctl, await way(ctl, client), every)
        return asyncio.run(main())


async def http_follow(ctl: ServeController, client: Any) -> Send:
    async def send(t: float) -> None:
        response = await client.post("/api/follow", json={"quat": quat(t)})
        assert response.status == 200, await response.text()
    return send


async def http_rate(ctl: ServeController, client: Any) -> Send:
    async def send(t: float) -> None:
        response = await client.post("/api/rate", json={
            "rate_dps": [math.degrees(v) for v in SPIN], "frame": "base", "timeout": 0.3})
        assert response.status == 200, await response.text()
    return send


async def websocket(kind: str, ctl: ServeController, client: Any) -> Send:
    ws = await client.ws_connect("/api/stream?rate_hz=1")

    async def send(t: float) -> None:
        body: dict[str, Any] = {"type": kind}
        if kind == "follow":
            body["quat"] = quat(t)
        else:
            body.update(rate_dps=[math.degrees(v) for v in SPIN], frame="base", timeout=0.3)
        await ws.send_str(json.dumps(body))
        while (answer := json.loads((await ws.receive(timeout=10)).data))["type"] == "status":
            pass
        assert answer["type"] == kind, answer
    return send


@pytest.mark.parametrize(("name", "every"), [("follow", 0.05), ("rate", 0.1)])
def test_the_api(name: str, every: float) -> None:
    way = {"follow": http_follow, "rate": http_rate}[name]
    assert on_api(way, every) < WITHIN


@pytest.mark.parametrize(("kind", "every"), [("follow", 0.05), ("rate", 0.1)])
def test_the_websocket(kind: str, every: float) -> None:
    """The stream the panel's joystick sends its rates on, and trackers their setpoints."""
    async def way(ctl: ServeController, client: Any) -> Send:
        return await websocket(kind, ctl, client)
    assert on_api(way, every) < WITHIN


def test_mavlink_set_attitude() -> None:
    """GIMBAL_MANAGER_SET_ATTITUDE without angular velocity, from a pymavlink peer."""
    with mavlink_rig() as rig:
        ctl = rig.controller

        async def send(t: float) -> None:
            q = frames.to_mavlink(PATH(t))
            rig.peer.mav.gimbal_manager_set_attitude_send(1, GIMBAL, 0, GIMBAL,
                                                          list(q.as_wxyz()), NAN, NAN, NAN)
            await asyncio.to_thread(sync, rig)

        to_start(ctl)
        assert asyncio.run(passed(ctl, send, 0.05)) < WITHIN


