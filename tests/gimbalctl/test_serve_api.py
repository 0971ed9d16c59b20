"""The serve's API on a real aiohttp server, over a controller on the simulated bus.

Requests go through aiohttp's own client to a real listening server, and the
answers are checked against what the servos then do.  The controller runs on
stepped simulated time (see serve_rigs): time moves only as the test lets it
(``pass_time``, ``during``, ``still``), so no setpoint lapses, nor a move ends,
because the machine is busy.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import signal
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from typing import Any

import pytest
from aiohttp import WSMsgType
from aiohttp.test_utils import TestClient, TestServer

from gimbalctl import GimbalConfig
from gimbalctl.serve.api import PLANNER, make_app
from gimbalctl.serve.controller import ServeController

from .serve_rigs import (
    bus_name,
    during,
    joints_deg,
    pass_time,
    running_controller,
    still,
    until,
)

Client = TestClient[Any, Any]


@asynccontextmanager
async def api(controller: ServeController) -> AsyncIterator[Client]:
    async with TestClient(TestServer(make_app(controller))) as client:
        yield client


def run(test: Callable[[ServeController, Client], Awaitable[None]],
        config: GimbalConfig | None = None) -> None:
    """Run an async test against a fresh controller (of ``config``, by default the
    built-in gimbal's), on stepped time, and API."""
    with running_controller(config, stepped=True) as controller:
        async def main() -> None:
            async with api(controller) as client:
                await test(controller, client)
        asyncio.run(main())


async def post(client: Client, route: str, body: dict[str, Any] | None = None,
               status: int = 200) -> Any:
    response = await client.post(route, json=body if body is not None else {})
    data = await response.json()
    assert response.status == status, data
    return data


def test_status_is_the_cli_record() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        response = await client.get("/api/status")
        assert response.status == 200
        record = await response.json()
        assert set(record) == {"name", "quaternion", "euler_deg", "sequence", "joints_deg",
                               "lock_distance_deg", "pointing_deg", "roll_residual_deg",
                               "servos", "loop", "bus", "recording", "recording_error",
                               "stabilise", "stabilise_axes", "earth"}
        assert record["recording"] is record["recording_error"] is None
        assert record["name"] == ctl.gimbal.config.name != ""
        assert [s["servo_id"] for s in record["servos"]] == [1, 2, 3]
        assert math.isclose(math.fsum(v * v for v in record["quaternion"]), 1.0, rel_tol=1e-6)
    run(test)


def test_goto_waits_and_reports_where_it_went() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        out = await during(ctl, post(client, "/api/goto", {"euler": [30, 20, -10],
                                                           "wait": True}))
        assert out["waited"] is True
        assert out["planned"]["goal_deg"] == pytest.approx(
            {"pan": 30.0, "tilt": 20.0, "roll": -10.0}, abs=1e-3)
        for name, want in (("pan", 30.0), ("tilt", 20.0), ("roll", -10.0)):
            assert out["joints_deg"][name] == pytest.approx(want, abs=0.6)
        assert joints_deg(ctl) == pytest.approx((30.0, 20.0, -10.0), abs=0.6)
    run(test)


def test_dry_run_plans_and_moves_nothing() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        out = await post(client, "/api/goto", {"joints": [90, 0, 0], "dry_run": True})
        assert out["planned"]["duration_s"] > 0.3
        assert still(ctl) == pytest.approx((0.0, 0.0, 0.0), abs=0.05)
    run(test)


def test_a_dry_run_is_planned_in_a_process_of_its_own_as_the_move_would_be() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        ask = {"euler": [30, 20, -10], "speed": 40}
        dry = await post(client, "/api/goto", {**ask, "dry_run": True})
        planner = client.app[PLANNER]
        worker = await asyncio.to_thread(planner.worker_pid)
        assert worker != os.getpid()
        real = await post(client, "/api/goto", ask)
        assert dry["planned"] == real["planned"]
        assert dry["waited"] is False
        # A worker that dies is replaced by the next dry run.
        os.kill(worker, signal.SIGKILL)
        await asyncio.to_thread(_gone, worker)
        again = await post(client, "/api/goto", {"joints": [0, 0, 0], "dry_run": True})
        assert again["planned"]["goal_deg"] == {"pan": 0.0, "tilt": 0.0, "roll": 0.0}
        assert await asyncio.to_thread(planner.worker_pid) != worker
    run(test)


def _gone(pid: int) -> None:
    for _ in range(500):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.01)


@pytest.mark.parametrize(("body", "words"), [
    ({"euler": [10, 20]}, "euler: needs 3 numbers"),
    ({"quat": [0, 0, 0, 0]}, "zero quaternion"),
    ({"euler": [1, 2, 3], "joints": [1, 2, 3]}, "give exactly one of quat, euler, joints, "
                                                 "look_at (got euler, joints)"),
    ({}, "give exactly one of"),
    ({"joints": [400, 0, 0]}, "pan 400.0° is beyond its limit of 180.0°"),
    ({"euler": [1, 2, 3], "speed": -5}, "speed: must be a positive number"),
    ({"euler": [1, 2, 3], "order": "ABC"}, "order:"),
    ({"joints": [1, 2, 3], "path": "orientation"}, "path is for orientation targets"),
    ({"look_at": [0, 0, 0]}, "the point is where the camera is"),
    ({"euler": [1, 2, 3], "sped": 4}, "unknown field 'sped'"),
    ({"euler": ["a", 2, 3]}, "euler: 'a' is not a number"),
    # The command line's bounds, on every field (gimbalctl.motion.inputs):
    ({"euler": [1e308, 0, 0]}, "euler: 1e+308 is outside ±3600"),
    ({"joints": [-4000, 0, 0]}, "joints: -4000 is outside ±3600"),
    ({"quat": [1e308] * 4}, "quat: 1e+308 is outside ±1e+06"),
    ({"look_at": [1, 2, 1e7]}, "look_at: 1e+07 is outside ±1e+06"),
    ({"euler": [1, 2, 3], "speed": 1e308}, "speed: 1e+308 is outside ±3600"),
    ({"euler": [1, 2, 3], "speed": 1e-300}, "speed: 1e-300 is below the least of 0.001"),
    ({"euler": [1, 2, 3], "duration": 1e-300}, "duration: 1e-300 is below the least"),
])
def test_bad_goto_is_400_in_the_cli_words_and_nothing_moves(body: dict[str, Any],
                                                             words: str) -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        out = await post(client, "/api/goto", body, status=400)
        assert words in out["error"]
        assert still(ctl) == pytest.approx((0.0, 0.0, 0.0), abs=0.05)
    run(test)


def test_body_that_is_not_json_is_400() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        response = await client.post("/api/goto", data=b"{nope",
                                     headers={"Content-Type": "application/json"})
        assert response.status == 400
        assert (await response.json())["error"].startswith("not JSON (")
    run(test)


def test_an_unknown_route_is_404_and_a_wrong_method_405_in_json() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        response = await client.get("/api/nonsense")
        assert response.status == 404
        assert await response.json() == {"error": "no such route: GET /api/nonsense"}
        response = await client.post("/api/status", json={})
        assert response.status == 405 and response.headers["Allow"] == "GET"
        assert await response.json() == {"error": "/api/status takes GET, not POST"}
        response = await client.put("/api/run", json={})
        assert response.status == 405 and response.headers["Allow"] == "GET, POST"
        assert (await client.get("/api/status")).status == 200  # the routes themselves
    run(test)


def test_a_stop_ends_a_stream_of_setpoints_and_a_new_stream_is_followed() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        first = await post(client, "/api/follow", {"euler": [10, 0, 0], "timeout": 5})
        stream = first["stream"]
        assert await post(client, "/api/follow", {"euler": [12, 0, 0], "timeout": 5,
                                                  "stream": stream}) == first
        await post(client, "/api/stop")
        refused = await post(client, "/api/follow", {"euler": [60, 0, 0], "stream": stream},
                             status=409)
        assert refused == {"error": "a stop ended this stream of setpoints: start a new "
                                    "stream to follow again", "stream_stopped": True}
        assert not ctl.gimbal.following  # nothing followed after the stop
        again = await post(client, "/api/follow", {"euler": [20, 0, 0]})
        assert again["stream"] == stream + 1
        for bad in (-1, 1.5, True, "0"):
            answer = await post(client, "/api/follow", {"euler": [0, 0, 0], "stream": bad},
                                status=400)
            assert answer["error"].startswith("stream: must be a whole number from 0")
    run(test)


def test_jog_home_stop_and_torque() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        await during(ctl, post(client, "/api/jog", {"axis": "pan", "degrees": 25,
                                                    "frame": "base", "wait": True}))
        assert joints_deg(ctl)[0] == pytest.approx(25.0, abs=0.6)
        await post(client, "/api/jog", {"axis": "sideways", "degrees": 5}, status=400)
        await during(ctl, post(client, "/api/home", {"wait": True}))
        assert joints_deg(ctl) == pytest.approx((0.0, 0.0, 0.0), abs=0.6)
        assert await post(client, "/api/torque", {"on": False}) == {"torque": "off"}
        record = await (await client.get("/api/status")).json()
        assert [s["torque_on"] for s in record["servos"]] == [False, False, False]
        await post(client, "/api/torque", {"on": "yes"}, status=400)
        await post(client, "/api/torque", {"on": True})
        record = await (await client.get("/api/status")).json()
        assert [s["torque_on"] for s in record["servos"]] == [True, True, True]
        # A long move braked halfway stops short of its goal, within the joint limits.
        await post(client, "/api/goto", {"joints": [170, 0, 0], "speed": 20})  # 8.5 s
        await asyncio.to_thread(pass_time, ctl, 0.5)
        assert await post(client, "/api/stop") == {"stopped": True}
        stopped = await asyncio.to_thread(still, ctl)
        assert 2.0 < stopped[0] < 120.0
    run(test)


def test_rate_command_turns_then_lapses() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        out = await post(client, "/api/rate", {"rate_dps": [0, 0, 30], "frame": "base",
                                               "timeout": 0.5})
        assert out["lapses_in_s"] == 0.5
        stopped = await asyncio.to_thread(still, ctl)
        # 30°/s for half a second, then braking: it turned left, and not on and on.
        assert 5.0 < stopped[0] < 30.0
        await post(client, "/api/rate", {"rate_dps": [0, 0, 30], "timeout": 60}, status=400)
    run(test)


def test_follow_heads_for_each_new_setpoint() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        answer = await post(client, "/api/follow", {"euler": [40, 0, 0]})
        assert answer == {"following": True, "stream": 0}  # no stop yet
        await asyncio.to_thread(pass_time, ctl, 0.2)
        await post(client, "/api/follow", {"euler": [-20, 10, 0]})
        assert await asyncio.to_thread(still, ctl) == pytest.approx((-20.0, 10.0, 0.0),
                                                                    abs=0.6)
        await post(client, "/api/follow", {"euler": [1, 2]}, status=400)
    run(test)


def test_stream_sends_status_and_takes_setpoints() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        async with client.ws_connect("/api/stream?rate_hz=20") as ws:
            first = await ws.receive_json(timeout=10)
            assert first["type"] == "status" and first["fault"] is None
            assert set(first["status"]["joints_deg"]) == {"pan", "tilt", "roll"}
            await ws.send_str(json.dumps({"type": "follow", "joints": [15, -10, 5]}))
            assert await _next(ws, "follow") == {"type": "follow", "following": True,
                                                 "stream": 0}
            await ws.send_str(json.dumps({"type": "follow", "joints": [500, 0, 0]}))
            assert "beyond its limit" in (await _next(ws, "error"))["error"]
            await ws.send_str("not json")
            assert (await _next(ws, "error"))["error"].startswith("not JSON (")
            await ws.send_str(json.dumps({"type": "spin"}))
            error = (await _next(ws, "error"))["error"]
            assert "not follow, rate, base, stabilise or stop" in error
            # The stream's status catches up with the move; the goals lead the joints on the way.
            led = False
            for _ in range(200):
                message = await _next(ws, "status")
                goals, joints = message["goal_deg"], message["status"]["joints_deg"]
                assert set(goals) == set(joints)
                led = led or goals["pan"] > joints["pan"] + 0.1
                if joints["pan"] > 14.95 and not message["moving"]:
                    break
                await asyncio.to_thread(pass_time, ctl, 0.02)  # a status or two per step
            else:
                pytest.fail("the stream never showed the move done")
            assert led, "no status showed the goal ahead of the moving pan"
            assert goals["pan"] == pytest.approx(15, abs=0.05)
            assert message["orientation_error_deg"] < 0.5
        await post(client, "/api/stop")
        response = await client.get("/api/stream?rate_hz=500")
        assert response.status == 400
    run(test)


async def _next(ws: Any, kind: str) -> dict[str, Any]:
    """The next message of type ``kind`` (status messages interleave)."""
    while True:
        message = await ws.receive(timeout=10)
        assert message.type == WSMsgType.TEXT, message
        data: dict[str, Any] = json.loads(message.data)
        if data["type"] == kind:
            return data


def test_a_client_dropping_mid_stream_leaves_the_others_served() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        dropped = await client.ws_connect("/api/stream?rate_hz=50")
        await dropped.receive_json(timeout=10)
        await dropped.send_str(json.dumps({"type": "rate", "rate_dps": [0, 0, 40],
                                           "frame": "base", "timeout": 0.3}))
        # Gone without a close handshake, while a rate command runs.
        assert dropped._response.connection is not None
        dropped._response.connection.transport.abort()  # type: ignore[union-attr]
        async with client.ws_connect("/api/stream?rate_hz=20") as other:
            assert (await other.receive_json(timeout=10))["type"] == "status"
            out = await during(ctl, post(client, "/api/goto", {"joints": [0, 20, 0],
                                                               "wait": True}))
            assert out["joints_deg"]["tilt"] == pytest.approx(20.0, abs=0.6)
            assert (await other.receive_json(timeout=10))["type"] == "status"
        # The rate command lapsed: the pan stopped, it did not turn on.
        pan = (await asyncio.to_thread(still, ctl))[0]
        assert abs(pan) < 30.0
    run(test)


def test_concurrent_clients_watch_goto_and_follow() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        seen: list[float] = []

        async def watch() -> None:
            async with client.ws_connect("/api/stream?rate_hz=20") as ws:
                while len(seen) < 30:
                    message = await _next(ws, "status")
                    seen.append(message["status"]["joints_deg"]["pan"])
                    # The watcher sets the pace: the goto takes a dozen of its statuses.
                    await asyncio.to_thread(pass_time, ctl, 0.05)

        async def mover() -> None:
            await post(client, "/api/goto", {"joints": [60, 0, 0], "wait": True})
            await post(client, "/api/follow", {"joints": [-30, 0, 0]})

        async def poller() -> None:
            for _ in range(20):
                assert (await client.get("/api/status")).status == 200

        moved = asyncio.ensure_future(mover())
        await asyncio.gather(watch(), poller())
        await during(ctl, moved)  # what is left of it, if anything
        assert max(seen) > 30.0  # the watcher saw the goto while it ran
        assert await asyncio.to_thread(still, ctl) == pytest.approx((-30.0, 0.0, 0.0), abs=0.6)
    run(test)


def test_a_fault_is_409() -> None:
    # The tilt servo stops answering mid-move: the move fails with a bus fault.
    with running_controller(options="timing=none", stepped=True) as ctl:
        async def main() -> None:
            async with api(ctl) as client:
                from firmware_sim import state

                bus = state.open_link(bus_name(ctl.gimbal)).bus
                task = asyncio.create_task(post(client, "/api/goto",
                                                {"joints": [150, 0, 0], "wait": True},
                                                status=409))
                await until(ctl, lambda: ctl.pose.moving)
                await asyncio.to_thread(pass_time, ctl, 0.3)
                servo = bus.servo(2)
                assert servo is not None
                servo.powered = False
                out = await during(ctl, task)
                assert "servo 2" in out["error"] or "tilt" in out["error"]
                assert ctl.fault is not None
                # A bus fault again on the next command: still 409, not 400.
                await during(ctl, post(client, "/api/goto", {"joints": [0, 0, 0], "wait": True},
                                       status=409))
        asyncio.run(main())


def test_run_reaches_the_first_keyframe_at_its_own_time_as_a_local_run_does() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        from gimbalctl.orientation.quaternion import Quaternion

        first = list(Quaternion.from_euler("ZYX", (30, 0, 0), degrees=True).as_wxyz())
        start = ctl.clock.monotonic()
        out = await during(ctl, post(client, "/api/run", {"keyframes": [{"quat": first,
                                                                         "time": 2.0}]}))
        assert ctl.clock.monotonic() - start >= 2.0  # not the default pace
        assert out["joints_deg"]["pan"] == pytest.approx(30.0, abs=0.6)
    run(test)


def test_a_run_under_way_says_how_far_it_has_got() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        from gimbalctl.orientation.quaternion import Quaternion

        def quat(pan: float) -> list[float]:
            return list(Quaternion.from_euler("ZYX", (pan, 0, 0), degrees=True).as_wxyz())

        assert await (await client.get("/api/run")).json() == {"running": False}
        played = asyncio.create_task(post(client, "/api/run", {"loops": 2, "keyframes": [
            {"quat": quat(20)}, {"quat": quat(40), "time": 0.6}, {"quat": quat(0),
                                                                  "time": 0.6}]}))
        seen = []
        while not played.done():
            record = await (await client.get("/api/run")).json()
            if record["running"]:
                assert (record["passes"], record["keyframes"]) == (2, 3)
                assert 0.0 <= record["fraction"] <= 1.0
                seen.append((record["pass"], record["keyframe"]))
            await asyncio.to_thread(pass_time, ctl, 0.05)
        await played
        assert seen == sorted(seen)  # never back: pass by pass, keyframe by keyframe
        assert (1, 1) in seen and (1, 2) in seen and (2, 2) in seen
        assert {k for p, k in seen if p == 0} <= {0}  # the approach heads for the first
        assert await (await client.get("/api/run")).json() == {"running": False}
    run(test)


def test_run_plays_keyframes_and_a_stop_cuts_it_short() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        from gimbalctl.orientation.quaternion import Quaternion

        def quat(pan: float) -> list[float]:
            return list(Quaternion.from_euler("ZYX", (pan, 0, 0), degrees=True).as_wxyz())

        out = await during(ctl, post(client, "/api/run", {"keyframes": [
            {"quat": quat(0)}, {"quat": quat(40), "time": 0.5}, {"quat": quat(-10),
                                                                  "dwell": 0.2}]}))
        assert out["waited"] is True and out["planned"]["duration_s"] > 0.5
        assert out["joints_deg"]["pan"] == pytest.approx(-10.0, abs=0.6)
        for body, words in (({"keyframes": []}, "at least one keyframe"),
                            ({"keyframes": [{"quat": [0, 0, 0, 0]}]}, "zero quaternion"),
                            ({"keyframes": [{"quat": quat(0), "time": -1}]}, "time: must be"),
                            ({"keyframes": [{"quat": quat(0)}], "loops": 0}, "loops:")):
            assert words in (await post(client, "/api/run", body, status=400))["error"]
        slow = asyncio.create_task(post(client, "/api/run", {"keyframes": [
            {"quat": quat(-10)}, {"quat": quat(90), "time": 8.0}]}, status=409))
        await until(ctl, lambda: ctl.pose.moving)  # under way
        await asyncio.to_thread(pass_time, ctl, 1.0)
        await post(client, "/api/stop")
        assert "interrupted" in (await during(ctl, slow))["error"]
        pan = (await asyncio.to_thread(still, ctl))[0]
        assert -10.0 < pan < 60.0
    run(test)


def test_recording_to_a_file_is_refused_over_http() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        out = await post(client, "/api/record", {"path": "/tmp/x.csv"}, status=400)
        assert out["error"] == "record: only over the serve's own socket, not over HTTP"
    run(test)



@pytest.mark.parametrize(("route", "body", "words"), [
    ("/api/jog", {"axis": [1e308, 1e308, 0], "degrees": 5}, "axis: 1e+308 is outside ±1e+06"),
    ("/api/jog", {"axis": "pan", "degrees": 1e308}, "degrees: 1e+308 is outside ±3600"),
    ("/api/follow", {"euler": [0, 0, 0], "timeout": 1e308},
     "timeout: 1e+308 is outside ±3600"),
    ("/api/follow", {"euler": [0, 0, 0], "rate_dps": [0, 0, 1e9]},
     "rate_dps: 1e+09 is outside ±3600"),
    ("/api/rate", {"rate_dps": [math.inf, 0, 0]}, "rate_dps: inf is not finite"),
    ("/api/run", {"keyframes": [{"quat": [1, 0, 0, 0], "time": 1e308}]},
     "keyframe 1 time: 1e+308 is outside ±86400"),
    ("/api/run", {"keyframes": [{"quat": [1, 0, 0, 0]}, {"quat": [1, 0, 0, 0],
                                                          "time": 1e-300}]},
     "keyframe 2 time: 1e-300 is below the least of 0.001"),
    ("/api/run", {"keyframes": [{"quat": [1, 0, 0, 0], "speed_dps": 1e-300}]},
     "keyframe 1 speed_dps: 1e-300 is below the least"),
    ("/api/run", {"keyframes": [{"quat": [1, 0, 0, 0], "dwell": -1}]},
     "keyframe 1 dwell: must not be negative"),
    ("/api/run", {"keyframes": [{"quat": [1, 0, 0, 0]}] * 10_000},
     "keyframes: 10000 keyframes: a run takes at most 200"),
    ("/api/run", {"keyframes": [{"quat": [1, 0, 0, 0]}], "loops": 10**12},
     "loops: must be a whole number from 1 to 10000"),
])
def test_every_route_keeps_the_command_lines_bounds(route: str, body: dict[str, Any],
                                                    words: str) -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        out = await post(client, route, body, status=400)
        assert words in out["error"]
        assert still(ctl) == pytest.approx((0.0, 0.0, 0.0), abs=0.05)
    run(test)


def test_json_nested_too_deep_is_400_and_the_stream_stays_open() -> None:
    deep = "[" * 100_000 + "]" * 100_000
    async def test(ctl: ServeController, client: Client) -> None:
        response = await client.post("/api/goto", data=deep,
                                     headers={"Content-Type": "application/json"})
        assert response.status == 400
        assert "nested more than 32 deep" in (await response.json())["error"]
        nested = {"euler": [0, 0, 0], "speed": 10}
        for _ in range(40):
            nested = {"euler": [0, 0, 0], "wait": nested}  # type: ignore[dict-item]
        assert "nested more than 32 deep" in (await post(client, "/api/goto", nested,
                                                         status=400))["error"]
        async with client.ws_connect("/api/stream?rate_hz=20") as ws:
            await ws.send_str(deep)
            assert "nested more than 32 deep" in (await _next(ws, "error"))["error"]
            await ws.send_str(json.dumps({"type": "follow", "joints": [15, -10, 5]}))
            assert (await _next(ws, "follow"))["following"] is True
        too_big = await client.post("/api/goto", data=b" " * (2 << 20),
                                    headers={"Content-Type": "application/json"})
        assert too_big.status == 413
    run(test)


def test_a_run_is_planned_whole_before_anything_moves() -> None:
    """A keyframe out of reach halfway through a run is refused before the camera heads for
    the first keyframe (it used to move there first)."""
    reachable = [1.0, 0.0, 0.0, 0.0]
    away = [math.cos(math.radians(30)), 0.0, 0.0, math.sin(math.radians(30))]  # pan 60°
    beyond = [0.0, 1.0, 0.0, 0.0]  # roll 180°: beyond roll's ±90°
    async def test(ctl: ServeController, client: Client) -> None:
        body = {"keyframes": [{"quat": away}, {"quat": reachable}, {"quat": beyond}]}
        out = await post(client, "/api/run", body, status=400)
        assert "beyond its limit" in out["error"]
        assert still(ctl) == pytest.approx((0.0, 0.0, 0.0), abs=0.05)
    run(test)
