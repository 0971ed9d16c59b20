"""Stabilising through the serve: the API's attitude feed and a pymavlink autopilot.

The serve runs on stepped simulated time (see serve_rigs).  The autopilot streams a
wobbling attitude as AUTOPILOT_STATE_FOR_GIMBAL_DEVICE; the camera's earth-frame error
(the true attitude ⊗ the joints' orientation, against level) stays small where the feed
is trusted and valid, and is the wobble itself where it comes from another component or
says its attitude estimate is not good.  Bad input to the feed is refused in words.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from typing import Any

import pytest

from gimbalctl import Quaternion
from gimbalctl.motion.base_motions import BaseMotion, wobble
from gimbalctl.serve import frames
from gimbalctl.serve.controller import ServeController
from gimbalctl.serve.mavlink import ML

from .base_motion import rms
from .serve_rigs import pass_time
from .test_fuzz import assert_refusal, encoded, serve, swept
from .test_mavlink_serve import GIMBAL, Rig, autopilot_state, mavlink_rig, sync
from .test_serve_api import Client, post, run

R = math.radians
NAN = math.nan


def earth_error_deg(controller: ServeController, base: Quaternion) -> float:
    """How far the camera of the last cycle is from level, on ``base``."""
    camera = controller.model.camera(controller.pose.joints)
    return math.degrees((base * camera).angle_to(Quaternion.identity()))


def test_the_api_feed_holds_the_camera_level_and_the_status_shows_the_earth_frame() -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        bank = Quaternion.from_euler("ZYX", (0.0, 0.0, R(15)))
        status = await (await client.get("/api/status")).json()
        assert status["stabilise"] == "waiting" and status["earth"] is None
        assert await post(client, "/api/torque", {"on": True})  # holding: the loop cycles
        for _ in range(150):  # 1.5 s at 100 Hz: eased in on a banked base
            assert await post(client, "/api/base", {"quat": list(bank.as_wxyz()),
                                                     "rate_dps": [0, 0, 0], "delay": 0.01})
            await asyncio.to_thread(pass_time, ctl, 0.01)
        status = await (await client.get("/api/status")).json()
        assert status["stabilise"] == "on"
        assert status["joints_deg"]["roll"] == pytest.approx(-15.0, abs=0.3)
        earth = Quaternion(*status["earth"]["quaternion"])
        assert math.degrees(earth.angle_to(Quaternion.identity())) < 0.3
        assert earth_error_deg(ctl, bank) < 0.3
        held = {"roll": "lock", "pitch": "lock", "yaw": "follow"}
        assert await post(client, "/api/stabilise", {"on": False}) == {
            "stabilise": "easing", "stabilise_axes": held}
        await asyncio.to_thread(pass_time, ctl, 1.5)
        assert abs(ctl.pose.joints[2]) < R(0.3)  # eased back to level with the base
        async with client.ws_connect("/api/stream?rate_hz=1") as ws:
            await ws.send_json({"type": "stabilise", "on": True, "yaw": "lock"})
            assert await _reply(ws) == {"type": "stabilise", "stabilise": "stale",
                                        "stabilise_axes": {**held, "yaw": "lock"}}
            await ws.send_json({"type": "base", "quat": [1, 0, 0, 0]})
            assert await _reply(ws) == {"type": "base", "taken": True}
            await ws.send_json({"type": "base", "quat": [0, 0, 0, 0]})
            assert "zero quaternion" in (await _reply(ws))["error"]
    run(test)


async def _reply(ws: Any) -> dict[str, Any]:
    """The next message on the stream that is not a status."""
    while True:
        message: dict[str, Any] = await ws.receive_json()
        if message["type"] != "status":
            return message


@pytest.mark.parametrize(("route", "body", "words"), [
    ("/api/base", {}, "quat: missing"),
    ("/api/base", {"quat": [0, 0, 0, 0]}, "zero quaternion"),
    ("/api/base", {"quat": [1, 0, 0]}, "quat: needs 4 numbers"),
    ("/api/base", {"quat": [1, 0, 0, "x"]}, "is not a number"),
    ("/api/base", {"quat": [1, 0, 0, 1e9]}, "outside ±1e+06"),
    ("/api/base", {"quat": [1, 0, 0, 0], "rate_dps": [0, 0]}, "rate_dps: needs 3"),
    ("/api/base", {"quat": [1, 0, 0, 0], "rate_dps": [0, 0, 1e5]}, "outside ±3600"),
    ("/api/base", {"quat": [1, 0, 0, 0], "delay": -0.1}, "delay: must not be negative"),
    ("/api/base", {"quat": [1, 0, 0, 0], "delay": 2}, "delay: 2 is outside ±1"),
    ("/api/base", {"quat": [1, 0, 0, 0], "stamp": 2}, "unknown field 'stamp'"),
    ("/api/stabilise", {"on": "yes"}, "on: must be true or false"),
    ("/api/stabilise", {"yaw": "spin"}, "'spin' is not one of lock, follow"),
])
def test_bad_feed_input_is_refused_in_words(route: str, body: dict[str, Any],
                                            words: str) -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        answer = await post(client, route, body, status=400)
        assert words in answer["error"], answer
        status = await (await client.get("/api/status")).json()
        assert status["stabilise"] == "waiting"  # nothing taken
    run(test)


def autopilot_flies(rig: Rig, seconds: float, *, source: tuple[int, int] = (1, 1),
                    estimator: int = 1, hz: float = 25.0, delay: float = 0.0,
                    declared: bool = True, motion: BaseMotion | None = None,
                    flags: int = 0,
                    error: Callable[[ServeController, Quaternion], float] = earth_error_deg,
                    ) -> list[float]:
    """The autopilot streams a vehicle's attitude (NED <- FRD, at ``hz``, each of ``delay``
    s before, the delay ``declared`` or not): ``motion``, by default rolling and pitching
    ±10° at 1 Hz.  First a level, ahead PITCHYAW command with ``flags``.  The camera's
    ``error`` on the base's attitude (by default from level and north, in the earth frame)
    each sample after the first second."""
    motion = motion or wobble(roll_deg=10, pitch_deg=10, hz=1.0)
    level = rig.peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, 0, NAN, NAN, flags, 0,
                             GIMBAL)  # a command: the gimbal holds (the feed alone never
    assert level == ML.MAV_RESULT_ACCEPTED  # switches torque on)
    clock = rig.controller.clock
    t0 = clock.monotonic()
    errors = []
    while (t := clock.monotonic() - t0) < seconds:
        base = motion.at(t - delay)
        autopilot_state(rig.peer, frames.relabel(base), source=source, estimator=estimator,
                        delay_us=round(delay * 1e6) if declared else 0)
        sync(rig)
        if t > 1.0:
            errors.append(error(rig.controller, motion.at(rig.controller.pose.t - t0)))
        pass_time(rig.controller, max(0.0, t0 + t + 1.0 / hz - clock.monotonic()))
    return errors


def test_an_autopilot_streaming_a_wobble_keeps_the_camera_level() -> None:
    with mavlink_rig() as rig:
        held = autopilot_flies(rig, 3.0)
        rig.peer.drain()
        status = rig.peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS")
        # In the vehicle frame (the horizon's) the camera is level: no roll, no pitch ...
        roll, pitch, _ = frames.setpoint(list(status.q)).as_euler("XYZ")  # type: ignore[union-attr]
        assert abs(math.degrees(roll)) < 1.5 and abs(math.degrees(pitch)) < 1.5
        # ... turning as the joints do against the base, not NaN
        assert all(math.isfinite(v) for v in (status.angular_velocity_x,
                                              status.angular_velocity_y,
                                              status.angular_velocity_z))
        assert status.flags & frames.ROLL_LOCK and status.flags & frames.PITCH_LOCK
        assert status.delta_yaw == pytest.approx(0.0, abs=R(1.0))  # (extrapolated)
    assert rms(held) < 1.5 and max(held) < 3.0, (rms(held), max(held))


@pytest.mark.parametrize(("source", "estimator"), [((255, 190), 1), ((1, 1), 0)],
                         ids=["untrusted source", "invalid estimate"])
def test_an_untrusted_or_invalid_attitude_is_ignored(source: tuple[int, int],
                                                     estimator: int) -> None:
    with mavlink_rig() as rig:
        loose = autopilot_flies(rig, 2.0, source=source, estimator=estimator)
        assert rig.controller.status().stabilise == "waiting"
        rig.peer.drain()
        status = rig.peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS")
        assert math.isnan(status.delta_yaw)  # no heading taken either
        assert status.gimbal_device_id == 0 and status.get_srcComponent() == GIMBAL
    assert rms(loose) > 7.0


def test_the_autopilots_declared_delay_is_taken_out() -> None:
    """Attitudes 60 ms old: declared (q_estimated_delay_us), the camera stays level as with
    none; not declared, it lags the wobble by those 60 ms."""
    with mavlink_rig() as rig:
        declared = rms(autopilot_flies(rig, 2.5, delay=0.06))
    with mavlink_rig() as rig:
        undeclared = rms(autopilot_flies(rig, 2.5, delay=0.06, declared=False))
    assert declared < 1.5 and undeclared > 2.0 * declared, (declared, undeclared)


FEED_BODIES = (("/api/base", {"quat": [1, 0, 0.02, 0], "rate_dps": [1, 0, 0], "delay": 0.02}),
               ("/api/stabilise", {"on": True, "yaw": "follow"}))


def test_every_field_of_the_feed_takes_each_kind_of_wrong_value() -> None:
    """Each field of the feed's routes replaced by each kind of wrong value (the fuzzing's
    sweep): an answer below 500, and a refusal that names the field."""
    with serve() as rig:
        for route, body in FEED_BODIES:
            (status, answer), _ = rig.run(rig.answer(rig.post(route, encoded(body))))
            assert status == 200, answer  # the body swept is valid
            for request in swept(body, route):
                (status, answer), _ = rig.run(rig.answer(rig.post(route, request.data)))
                assert status < 500, (request, answer)
                if status >= 400:
                    assert_refusal(answer.get("error"), request.hints)


def test_earth_frame_yaw_holds_north_while_the_vehicle_turns() -> None:
    """A look north in the earth frame (YAW_IN_EARTH_FRAME), once: as the vehicle turns at
    30°/s the camera keeps looking north, not just where north was when it was told.  In
    the vehicle frame it turns with the vehicle."""
    turn = BaseMotion(turn_dps=30.0)
    with mavlink_rig() as rig:
        north = autopilot_flies(rig, 3.0, motion=turn, flags=frames.YAW_IN_EARTH_FRAME)
        assert rig.peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS").flags & frames.YAW_LOCK
    with mavlink_rig() as rig:
        ahead = autopilot_flies(rig, 3.0, motion=turn, flags=frames.YAW_IN_VEHICLE_FRAME)
    assert max(north) < 1.0, max(north)
    assert ahead[-1] > 60.0  # 30°/s for 3 s: the camera went round with the vehicle
