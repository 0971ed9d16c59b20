"""A pan-tilt head through the serve: its API, its stream, MAVLink, the CLI and the panel.

Both shipped head configs (configs/pan-tilt-xl430.toml, pan-tilt-sts3215.toml) on the
simulated bus.  The API and MAVLink tests run on stepped simulated time (see serve_rigs);
the CLI goes in this process through a serve in a process of its own, as a user's does,
and the panel is that serve's, in headless Chromium.  A head points the optical axis and
cannot roll about it: two joints everywhere, the pointing as azimuth and elevation, and
the roll a target has that the camera lacks as the roll residual.
"""

from __future__ import annotations

import asyncio
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from gimbalctl import GimbalConfig, Quaternion, load_config
from gimbalctl.serve import frames
from gimbalctl.serve.controller import ServeController
from gimbalctl.serve.mavlink import ML

from .base_motion import rms
from .cli_runner import cli
from .panel_browser import Serve, browser_missing, chromium, wait_for
from .serve_rigs import during, pass_time, still
from .test_mavlink_serve import GIMBAL, mavlink_rig, settle
from .test_panel import (
    drawn_camera_frame,
    drawn_in,
    near,
    open_panel,
    pixels,
    shown_numbers,
)
from .test_serve_api import Client, _next, post, run
from .test_stabilise_serve import autopilot_flies

R = math.radians
NAN = math.nan
CONFIGS = Path(__file__).resolve().parents[2] / "configs"
HEADS = ("pan-tilt-xl430", "pan-tilt-sts3215")
X = (1.0, 0.0, 0.0)


@pytest.fixture(params=HEADS)
def head(request: pytest.FixtureRequest) -> GimbalConfig:
    """A shipped head's config."""
    return load_config(CONFIGS / f"{request.param}.toml")


def quat(pan: float, tilt: float, roll: float) -> list[float]:
    """[w, x, y, z] of ZYX Euler angles (degrees)."""
    return list(Quaternion.from_euler("ZYX", (pan, tilt, roll), degrees=True).as_wxyz())


def apart(a: Quaternion, b: Quaternion) -> float:
    """Degrees between the optical axes of two orientations."""
    u, v = a.rotate(X), b.rotate(X)
    return math.degrees(math.acos(max(-1.0, min(1.0, sum(p * q for p, q in zip(u, v,
                                                                             strict=True))))))


async def status(client: Client) -> Any:
    return await (await client.get("/api/status")).json()


# -- the API ---------------------------------------------------------------------------


def test_status_shows_two_joints_the_pointing_and_no_roll_to_stabilise(
        head: GimbalConfig) -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        record = await status(client)
        assert list(record["joints_deg"]) == ["pan", "tilt"]
        assert [s["axis"] for s in record["servos"]] == ["pan", "tilt"]
        assert record["pointing_deg"] == {"azimuth": 0.0, "elevation": 0.0}
        assert record["roll_residual_deg"] == 0.0
        assert record["stabilise_axes"]["roll"] == "not available"
        answer = await post(client, "/api/stabilise", {"on": False})
        assert answer == {"stabilise": "off", "stabilise_axes": record["stabilise_axes"]}
    run(test, head)


def test_goto_points_the_optical_axis_and_reports_the_roll_it_cannot_give(
        head: GimbalConfig) -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        ask = {"euler": [30, -40, 10]}
        dry = await post(client, "/api/goto", {**ask, "dry_run": True})
        assert dry["planned"]["roll_residual_deg"] == pytest.approx(10.0, abs=1e-6)
        assert list(dry["planned"]["goal_deg"]) == ["pan", "tilt"]
        out = await during(ctl, post(client, "/api/goto", {**ask, "wait": True}))
        assert out["planned"] == dry["planned"]  # the dry run planned the move made
        assert out["roll_residual_deg"] == pytest.approx(10.0, abs=1e-6)
        assert out["joints_deg"] == pytest.approx({"pan": 30.0, "tilt": -40.0}, abs=0.3)
        # The camera's own orientation: the target's, but for the roll it cannot give.
        camera, target = Quaternion(*out["quaternion"]), Quaternion(*quat(30, -40, 10))
        assert apart(camera, target) < 0.3
        assert math.degrees(camera.angle_to(target)) == pytest.approx(10.0, abs=0.3)
        record = await status(client)
        assert record["quaternion"] == pytest.approx(out["quaternion"], abs=1e-6)
        assert record["roll_residual_deg"] == pytest.approx(10.0, abs=1e-6)
        assert record["pointing_deg"] == pytest.approx({"azimuth": 30.0, "elevation": 40.0},
                                                       abs=0.3)
        # A look-at asks for a direction only: no residual, and the dry run says so too.
        look = {"look_at": [1, -1, 1]}
        dry = await post(client, "/api/goto", {**look, "dry_run": True})
        out = await during(ctl, post(client, "/api/goto", {**look, "wait": True}))
        assert out["planned"] == dry["planned"]
        assert out["roll_residual_deg"] == pytest.approx(0.0, abs=1e-6)
        record = await status(client)
        assert record["pointing_deg"] == pytest.approx(
            {"azimuth": -45.0, "elevation": math.degrees(math.atan(1 / math.sqrt(2)))},
            abs=0.3)
        out = await during(ctl, post(client, "/api/home", {"wait": True}))
        assert out["joints_deg"] == pytest.approx({"pan": 0.0, "tilt": 0.0}, abs=0.3)
        assert out["roll_residual_deg"] == 0.0
    run(test, head)


def test_joints_take_two_values_and_three_are_refused_with_nothing_moved(
        head: GimbalConfig) -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        out = await during(ctl, post(client, "/api/goto", {"joints": [20, -30], "wait": True}))
        assert out["joints_deg"] == pytest.approx({"pan": 20.0, "tilt": -30.0}, abs=0.3)
        before = still(ctl)
        for route in ("/api/goto", "/api/follow"):
            refused = await post(client, route, {"joints": [0, 0, 10]}, status=400)
            assert refused["error"] == ("joints: a pan-tilt head takes 2 joint angles (it "
                                        "cannot roll), got [0, 0, 10]")
        jog = await post(client, "/api/jog", {"axis": "roll", "degrees": 5}, status=400)
        assert jog["error"].startswith("axis: a pan-tilt head cannot roll the camera: jog "
                                       "pan or tilt")
        beyond = await post(client, "/api/goto", {"joints": [0, 100]}, status=400)
        assert "tilt" in beyond["error"] and "beyond its limit" in beyond["error"]
        assert still(ctl) == pytest.approx(before, abs=0.05)
        # A turn about an axis vector is the head's to try: it points, the roll is left.
        turned = await during(ctl, post(client, "/api/jog", {
            "axis": [1, 0, 0], "degrees": 15, "frame": "camera", "wait": True}))
        assert turned["joints_deg"] == pytest.approx({"pan": 20.0, "tilt": -30.0}, abs=0.3)
        assert turned["roll_residual_deg"] == pytest.approx(15.0, abs=0.3)
    run(test, head)


def test_the_stream_carries_two_joints_and_follows_a_rolled_setpoint(
        head: GimbalConfig) -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        async with client.ws_connect("/api/stream?rate_hz=20") as ws:
            first = await _next(ws, "status")
            assert list(first["status"]["joints_deg"]) == list(first["goal_deg"]) == [
                "pan", "tilt"]
            await ws.send_str(json.dumps({"type": "follow", "joints": [1, 2, 3]}))
            assert "a pan-tilt head takes 2 joint angles" in (await _next(ws, "error"))["error"]
            await ws.send_str(json.dumps({"type": "follow", "quat": quat(-25, 20, -12),
                                          "timeout": 10}))
            assert (await _next(ws, "follow"))["following"] is True
            await asyncio.to_thread(pass_time, ctl, 1.0)
            for _ in range(100):  # the stream's status catches up with the loop's
                message = await _next(ws, "status")
                record = message["status"]
                if not message["moving"] and record["joints_deg"]["pan"] < -24.7:
                    break
                await asyncio.to_thread(pass_time, ctl, 0.05)
            assert record["joints_deg"] == pytest.approx({"pan": -25.0, "tilt": 20.0}, abs=0.3)
            assert record["pointing_deg"] == pytest.approx(
                {"azimuth": -25.0, "elevation": -20.0}, abs=0.3)
            assert record["roll_residual_deg"] == pytest.approx(-12.0, abs=0.3)
            # The error is the camera's from where the goals point it: no roll in either.
            assert message["orientation_error_deg"] < 0.3
    run(test, head)


def test_a_keyframe_run_on_a_head_reports_where_it_ended(head: GimbalConfig) -> None:
    async def test(ctl: ServeController, client: Client) -> None:
        out = await during(ctl, post(client, "/api/run", {"keyframes": [
            {"quat": quat(10, -10, 0)}, {"quat": quat(40, -20, 8), "time": 1.0}]}))
        assert out["joints_deg"] == pytest.approx({"pan": 40.0, "tilt": -20.0}, abs=0.3)
        assert out["roll_residual_deg"] == pytest.approx(8.0, abs=0.3)
        assert out["planned"]["roll_residual_deg"] == pytest.approx(8.0, abs=0.3)
    run(test, head)


# -- MAVLink ---------------------------------------------------------------------------


def test_mavlink_informations_say_the_head_has_no_roll(head: GimbalConfig) -> None:
    pan, tilt = head.axes
    with mavlink_rig(config=head) as rig:
        assert rig.peer.command(ML.MAV_CMD_REQUEST_MESSAGE, 283) == ML.MAV_RESULT_ACCEPTED
        device = rig.peer.receive("GIMBAL_DEVICE_INFORMATION")
        assert rig.peer.command(ML.MAV_CMD_REQUEST_MESSAGE, 280) == ML.MAV_RESULT_ACCEPTED
        manager = rig.peer.receive("GIMBAL_MANAGER_INFORMATION")
    roll = (ML.GIMBAL_DEVICE_CAP_FLAGS_HAS_ROLL_AXIS | ML.GIMBAL_DEVICE_CAP_FLAGS_HAS_ROLL_FOLLOW
            | ML.GIMBAL_DEVICE_CAP_FLAGS_HAS_ROLL_LOCK)
    pitch_yaw = (ML.GIMBAL_DEVICE_CAP_FLAGS_HAS_PITCH_AXIS | ML.GIMBAL_DEVICE_CAP_FLAGS_HAS_YAW_AXIS
                 | ML.GIMBAL_DEVICE_CAP_FLAGS_HAS_NEUTRAL)
    assert device.model_name == head.name
    for info in (device, manager):
        assert info.cap_flags & roll == 0
        assert info.cap_flags & pitch_yaw == pitch_yaw
        assert (info.roll_min, info.roll_max) == (0.0, 0.0)
        # Pan is yaw mirrored, tilt pitch mirrored (down is negative pitch).
        assert (info.yaw_min, info.yaw_max) == pytest.approx((-R(pan.max_deg), -R(pan.min_deg)))
        assert (info.pitch_min, info.pitch_max) == pytest.approx(
            (-R(tilt.max_deg), -R(tilt.min_deg)))
    assert device.cap_flags2 & roll == 0


def test_a_rolled_mavlink_setpoint_points_and_the_status_has_the_roll_it_really_has(
        head: GimbalConfig) -> None:
    """GIMBAL_DEVICE_SET_ATTITUDE with roll 20° right, pitch 30° down, yaw 40° right: the
    head pans -40° and tilts +30°; the roll residual is the 20°; the attitude status says
    the attitude the camera has (no roll), not the setpoint's.  The manager's setpoint is
    taken alike, and NEUTRAL homes both joints."""
    with mavlink_rig(config=head) as rig:
        target = Quaternion.from_euler("ZYX", (R(40), R(-30), R(20)))  # vehicle frame, FRD
        locks = frames.ROLL_LOCK | frames.PITCH_LOCK  # (the head can hold one of them)
        rig.peer.mav.gimbal_device_set_attitude_send(1, GIMBAL, locks, list(target.as_wxyz()),
                                                     NAN, NAN, NAN)
        pan, tilt, _ = settle(rig)
        assert (pan, tilt) == pytest.approx((-40.0, 30.0), abs=0.3)
        record = rig.controller.status()
        assert math.degrees(record.roll_residual) == pytest.approx(20.0, abs=0.3)
        rig.peer.drain()
        attitude = rig.peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS")
        assert attitude.flags & frames.PITCH_LOCK and not attitude.flags & frames.ROLL_LOCK
        sent = frames.setpoint(list(attitude.q))
        assert sent is not None
        yaw, pitch, roll = (math.degrees(a) for a in sent.as_euler("ZYX"))
        assert (yaw, pitch, roll) == pytest.approx((40.0, -30.0, 0.0), abs=0.3)
        assert math.degrees(sent.angle_to(target)) == pytest.approx(20.0, abs=0.3)
        # The manager's, rolled the other way, pitched up.
        target = Quaternion.from_euler("ZYX", (R(-10), R(25), R(-15)))
        rig.peer.mav.gimbal_manager_set_attitude_send(1, GIMBAL, 0, GIMBAL,
                                                      list(target.as_wxyz()), NAN, NAN, NAN)
        assert settle(rig)[:2] == pytest.approx((10.0, -25.0), abs=0.3)
        assert math.degrees(rig.controller.status().roll_residual) == pytest.approx(-15.0,
                                                                                     abs=0.3)
        rig.peer.mav.gimbal_device_set_attitude_send(1, GIMBAL, frames.NEUTRAL, [NAN] * 4,
                                                     NAN, NAN, NAN)
        assert settle(rig) == pytest.approx((0.0, 0.0, 0.0), abs=0.3)
        assert rig.controller.status().roll_residual == pytest.approx(0.0, abs=R(0.3))
        assert rig.peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -20, 30, NAN, NAN
                                ) == ML.MAV_RESULT_ACCEPTED
        assert settle(rig)[:2] == pytest.approx((-30.0, 20.0), abs=0.3)
        assert rig.peer.command(ML.MAV_CMD_DO_SET_ROI_NONE) == ML.MAV_RESULT_ACCEPTED
        assert settle(rig) == pytest.approx((0.0, 0.0, 0.0), abs=0.3)


def pointing_error_deg(controller: ServeController, base: Quaternion) -> float:
    """How far the optical axis of the last cycle is from level and north, on ``base``."""
    return apart(base * controller.model.camera(controller.pose.joints), Quaternion.identity())


def test_a_head_stabilised_by_the_autopilot_holds_its_pointing_not_its_roll(
        head: GimbalConfig) -> None:
    """The autopilot rolls and pitches the vehicle ±10° at 1 Hz: the head holds the optical
    axis level and north (pitch and yaw), the image rolls with the vehicle (no roll to
    hold), and the attitude status locks pitch, never roll."""
    with mavlink_rig(config=head) as rig:
        pointing = autopilot_flies(rig, 3.0, error=pointing_error_deg)
        assert rig.controller.status().stabilise_axes["roll"] == "not available"
        rig.peer.drain()
        flags = rig.peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS").flags
        assert flags & frames.PITCH_LOCK and not flags & frames.ROLL_LOCK
    with mavlink_rig(config=head) as rig:
        whole = autopilot_flies(rig, 3.0)
    assert rms(pointing) < 1.5 and max(pointing) < 3.0, (rms(pointing), max(pointing))
    assert rms(whole) > 5.0  # the image's roll: the vehicle's


# -- the CLI through a serve, and its panel ----------------------------------------------


@dataclass
class ServedHead:
    """A head's serve in a process of its own (``--http``, for the panel), and the command
    line's words for the CLI going through it."""

    serve: Serve
    options: tuple[str, ...]  # --config, --port
    env: dict[str, str]  # the serve's runtime and state directories


@pytest.fixture(scope="module", params=HEADS)
def served(request: pytest.FixtureRequest,
           tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServedHead]:
    home = tmp_path_factory.mktemp("head")
    config, port = str(CONFIGS / f"{request.param}.toml"), f"sim://{request.param}"
    server = Serve(home, port=port, config=config)
    try:
        yield ServedHead(server, ("--config", config, "--port", port),
                         {"XDG_RUNTIME_DIR": server.runtime,
                          "XDG_STATE_HOME": str(home / "state")})
    finally:
        server.close()


def through(head: ServedHead, *args: str, code: int = 0) -> str:
    """``gimbalctl ARGS`` (in this process) through the head's serve: what it printed."""
    done = cli(*head.options, *args, env=head.env)
    assert done.returncode == code, done.stderr
    return done.stdout if code == 0 else done.stderr


def done_at(text: str) -> list[float]:
    """The joints a move's last line, "done: pan 29.97°  tilt -39.99°", says."""
    names, _, values = zip(*(part.partition(" ") for part in
                             text.splitlines()[-1].removeprefix("done: ").split("  ")),
                           strict=True)
    assert names == ("pan", "tilt")
    return [float(v.rstrip("°")) for v in values]


def test_the_cli_through_a_heads_serve(served: ServedHead, tmp_path: Path) -> None:
    recorded = tmp_path / "move.csv"  # the serve writes it, a row a cycle of its loop
    out = json.loads(through(served, "goto", "--joints", "20,-30", "--json", "--record",
                             str(recorded)))
    assert out["joints_deg"] == pytest.approx({"pan": 20.0, "tilt": -30.0}, abs=0.3)
    header = recorded.read_text().splitlines()[0].split(",")
    assert "goal_tilt_deg" in header and not any("roll" in column for column in header)
    error = through(served, "goto", "--joints", "0,0,10", code=2)
    assert "pan-tilt head takes 2 joint angles" in error
    assert served.serve.joints() == pytest.approx([20.0, -30.0], abs=0.3)  # nothing moved
    text = through(served, "goto", "--euler", "30,-40,10")
    assert "roll residual 10.0°: a pan-tilt head cannot roll the camera" in text
    assert done_at(text) == pytest.approx([30.0, -40.0], abs=0.3)
    record = json.loads(through(served, "status", "--json"))
    assert list(record["joints_deg"]) == ["pan", "tilt"]
    assert record["roll_residual_deg"] == pytest.approx(10.0, abs=1e-6)
    assert record["pointing_deg"] == pytest.approx({"azimuth": 30.0, "elevation": 40.0},
                                                   abs=0.3)
    shown = through(served, "status")
    assert (f"pointing     azimuth {record['pointing_deg']['azimuth']:.2f}°  elevation "
            f"{record['pointing_deg']['elevation']:.2f}°  (roll residual 10.00°") in shown
    planned = json.loads(through(served, "jog", "tilt", "5", "--json"))["planned"]
    assert planned["goal_deg"]["tilt"] == pytest.approx(-35.0, abs=0.3)
    assert planned["roll_residual_deg"] == pytest.approx(10.0, abs=0.3)  # kept as it was
    assert done_at(through(served, "home")) == pytest.approx([0.0, 0.0], abs=0.3)
    assert served.serve.status()["roll_residual_deg"] == 0.0


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with chromium() as driver:
        yield driver


ROLL_RING = (25, 113, 194)  # the third joint's colour (view3d.js JOINT_COLOURS)


@pytest.mark.skipif(bool(browser_missing()), reason=browser_missing() or "")
def test_the_panel_shows_two_joints_the_pointing_and_the_roll_residual(
        served: ServedHead, browser: Any) -> None:
    serve = served.serve
    serve.move(euler=[30, -40, 10])
    browser.get_log("browser")  # what an earlier page logged (a refusal, say)
    page = open_panel(browser, serve.url)
    wait_for(lambda: near(shown_numbers(page, "joints"), [30, -40], 0.3), "the joints")
    record = serve.status()
    assert near(shown_numbers(page, "pointing"), [record["pointing_deg"]["azimuth"],
                                                  record["pointing_deg"]["elevation"]], 0.01)
    assert page.find_element("id", "residual-row").is_displayed()
    assert page.find_element("id", "roll-residual").text == "10.00°"
    assert "roll not available" in page.find_element("id", "stabilise-axes").text
    assert "roll" not in page.find_element("css selector", ".hint").text
    assert page.find_element("id", "lock-name").text == "the keyhole"
    # The 3-D view: the camera as it really is (no roll), and no roll ring.
    drawn = drawn_camera_frame(page, record)
    expected = Quaternion(*record["quaternion"]).as_matrix()
    assert max(abs(drawn[i][j] - expected[i][j]) for i in range(3) for j in range(3)) < 1e-3
    assert drawn_in(pixels(page, "scene"), ROLL_RING) == 0
    labels = wait_for(lambda: {e.text for e in page.find_elements(
        "css selector", "#plot .u-legend .u-label")}, "the plot's legend")
    assert {"pan measured", "tilt measured"} <= labels and not any("roll" in t for t in labels)
    assert [e for e in page.get_log("browser") if e["level"] in ("SEVERE", "WARNING")] == []
    # A roll key says the head cannot roll, in the API's words; nothing moves.
    page.find_element("tag name", "body").send_keys("]")
    error = page.find_element("id", "error")
    wait_for(error.is_displayed, "the error line")
    assert "a pan-tilt head cannot roll the camera" in error.text
    assert near(serve.joints(), [30, -40], 0.3)  # (refused before anything moved)
    serve.move(joints=[0, -85])
    warning = page.find_element("id", "lock-warning")
    wait_for(warning.is_displayed, "the keyhole warning")
    assert warning.text.startswith("near the keyhole: 5.0° away, the pan turns fast here")
