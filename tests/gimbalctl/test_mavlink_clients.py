"""MAVLink clients other than pymavlink against real ``gimbalctl serve`` processes.

Why: the serve is built on pymavlink, and its own MAVLink tests (test_mavlink_serve) speak
to it with pymavlink too, so a misreading of the definitions that both share would pass
unseen there.  Here independent implementations drive it the way users' software does:

* **MAVSDK** (``mavsdk`` 4.x, the native C++ library through its Python binding): its
  gimbal plugin discovers the gimbal (HEARTBEAT, then GIMBAL_MANAGER_INFORMATION and
  GIMBAL_DEVICE_INFORMATION on MAV_CMD_REQUEST_MESSAGE), takes and releases control
  (MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE), sets angles (MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
  "once", GIMBAL_MANAGER_SET_ATTITUDE "streamed") and rates (the same two ways, the command
  as COMMAND_INT), points at a location (MAV_CMD_DO_SET_ROI_LOCATION as COMMAND_INT in
  MAV_FRAME_GLOBAL_RELATIVE_ALT, so the altitude counts from the config's ``home``), and
  reads the attitude back from GIMBAL_DEVICE_ATTITUDE_STATUS.  No autopilot is needed:
  MAVSDK makes a system of the gimbal's own HEARTBEAT.
* **MAVProxy** as a real router between two serves (two gimbals, system 1 component 154
  and system 2 component 155) and a pymavlink ground station: the ground station hears both
  through it, and a command addressed to one gimbal moves that one only.

What counts is where the simulated servos went: the joints measured at the serve's last
control cycle, from its status API (``GET /api/status`` on its Unix socket), never only
that a command was acknowledged.  Expected joints come from the README's frame table:
MAVLink pitch up is tilt negative, yaw right is pan negative, roll is roll.

Timing: the serves run in real time on ``sim://`` buses with ``timing=none``, so every
wait is a loop on a condition with a generous deadline (``TIMEOUT_S``), never a bare sleep.
One serve and one MAVSDK instance are shared by the MAVSDK tests (starting them and
discovering the gimbal takes about two seconds); each test that needs a start sets it
itself, so the tests do not depend on their order.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, Any, TypeVar

import pytest
from pymavlink import mavutil

from gimbalctl import GimbalConfig, default_config, load_config
from gimbalctl.config.rig import MavlinkConfig, config_to_toml
from gimbalctl.serve.client import ServeClient
from gimbalctl.serve.locate import RunningServe, socket_path
from gimbalctl.serve.mavlink import ML, model_name  # (which makes pymavlink's MAVLink 2)

try:  # MAVSDK's native library: a platform without a wheel for it cannot load it
    from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
    from mavsdk.plugins.gimbal import ControlMode, Gimbal, GimbalMode, SendMode
except ImportError as exc:
    NO_MAVSDK: str | None = f"MAVSDK cannot be loaded here: {exc}"
else:
    NO_MAVSDK = None

T = TypeVar("T")
NAN = math.nan
Joints = tuple[float, ...]  # pan, tilt, roll in degrees (pan, tilt on a pan-tilt head)

TIMEOUT_S = 30.0  # the longest any condition is waited for (a busy 2-core machine)
# A move ends when every joint is within the config's control.tolerance_deg (0.5°) of its
# goal; one tick of an XM430 (0.088°) on top of that.
TOLERANCE_DEG = 0.6
STILL_DEG = 0.02  # joints that change less than this over a quiet spell stand still
HOME = (47.0, 8.0, 500.0)  # where the MAVSDK test's gimbal stands: latitude, longitude, alt
EARTH_RADIUS_M = 6_371_000.0  # mean radius: over 150 m any earth model agrees within 0.2°
GROUND = (255, 190)  # the pymavlink ground station's ids behind the router
MAVPROXY = Path(sys.executable).parent / "mavproxy.py"


# -- waiting -------------------------------------------------------------------------------

def wait_for(probe: Callable[[], T], what: str, timeout: float = TIMEOUT_S,
             every: float = 0.02) -> T:
    """The first truthy value ``probe()`` returns, looked at every ``every`` seconds;
    AssertionError naming ``what`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not (value := probe()):
        assert time.monotonic() < deadline, f"no {what} within {timeout:g} s"
        time.sleep(every)
    return value


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def joints_for(pitch: float, yaw: float, roll: float = 0.0) -> Joints:
    """The joints that give MAVLink ``pitch`` (up), ``yaw`` (right) and ``roll`` (right
    side down), degrees: the mechanism's pan-tilt-roll is MAVLink's yaw-pitch-roll (both
    intrinsic Z-Y-X), with y and z turned round (REP-103's FLU against FRD)."""
    return -yaw, -pitch, roll


def attitude_quaternion(pitch: float, yaw: float, roll: float = 0.0) -> list[float]:
    """The MAVLink attitude (w, x, y, z) of ``yaw``, then ``pitch``, then ``roll``
    (degrees): the intrinsic Z-Y-X rotation, written out."""
    cy, sy = math.cos(math.radians(yaw) / 2), math.sin(math.radians(yaw) / 2)
    cp, sp = math.cos(math.radians(pitch) / 2), math.sin(math.radians(pitch) / 2)
    cr, sr = math.cos(math.radians(roll) / 2), math.sin(math.radians(roll) / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def degrees_between(q: list[float], r: list[float]) -> float:
    """The angle of the rotation from one unit quaternion to the other, degrees."""
    dot = abs(sum(a * b for a, b in zip(q, r, strict=True)))
    return math.degrees(2 * math.acos(min(dot, 1.0)))


def near(joints: Joints, target: Joints, tolerance: float = TOLERANCE_DEG) -> bool:
    return all(abs(a - b) <= tolerance for a, b in zip(joints, target, strict=True))


# -- serves --------------------------------------------------------------------------------

@dataclass
class Serve:
    """A ``gimbalctl serve`` process on its own simulated bus."""

    name: str
    process: subprocess.Popen[str]
    client: ServeClient
    log: Path  # its stderr

    def joints(self) -> Joints:
        """The joints measured at the serve's last control cycle, degrees."""
        record = self.client.request("GET", "/api/status", timeout=TIMEOUT_S)
        return tuple(float(v) for v in record["joints_deg"].values())

    def wait_ready(self) -> None:
        """Until the serve has printed its ready line (its API and MAVLink are up)."""
        out = self.process.stdout
        assert out is not None
        ready, _, _ = select.select([out], [], [], 60)
        line = out.readline() if ready else ""
        if not line.startswith("serving "):
            self.process.kill()
            self.process.wait()
            pytest.fail(f"serve {self.name} is not ready: {line!r}\n{self.log.read_text()}")

    def still_at(self, target: Joints | None = None, quiet_s: float = 0.15,
                 timeout: float = TIMEOUT_S) -> Joints:
        """The joints once they stand still (no joint changes by ``STILL_DEG`` over
        ``quiet_s``) and, given a ``target``, are within ``TOLERANCE_DEG`` of it."""
        deadline = time.monotonic() + timeout
        readings: list[tuple[float, Joints]] = []
        while True:
            now, joints = time.monotonic(), self.joints()
            readings = [(t, j) for t, j in readings if t >= now - quiet_s] + [(now, joints)]
            quiet = now - readings[0][0] >= quiet_s * 0.9 and all(
                near(j, joints, STILL_DEG) for _, j in readings)
            if quiet and (target is None or near(joints, target)):
                return joints
            assert now < deadline, (f"{self.name}: the joints did not come to rest "
                                    f"{'' if target is None else f'at {target} '}within "
                                    f"{timeout:g} s; last {joints}")
            time.sleep(0.02)


def stop_processes(*processes: subprocess.Popen[Any], timeout: float = 30.0) -> None:
    """SIGTERM to each (a serve brakes, then exits), then SIGKILL to any still running
    ``timeout`` seconds later."""
    for process in processes:
        if process.poll() is None:
            process.terminate()
    deadline = time.monotonic() + timeout
    for process in processes:
        try:
            process.wait(max(deadline - time.monotonic(), 0.1))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def environment(folder: Path, runtime: Path) -> dict[str, str]:
    """The processes' environment: state, config and home in ``folder`` (so no user config
    or MAVProxy start-up script applies), the serves' sockets under ``runtime``."""
    env = {name: value for name, value in os.environ.items()
           if name not in ("GIMBALCTL_CONFIG", "GIMBALCTL_PORT")}
    env.update(XDG_STATE_HOME=str(folder / "state"), XDG_CONFIG_HOME=str(folder / "config"),
               XDG_RUNTIME_DIR=str(runtime), HOME=str(folder))
    return env


@contextlib.contextmanager
def serving(folder: Path, env: dict[str, str], *rigs: tuple[str, MavlinkConfig],
            rig: GimbalConfig | None = None) -> Iterator[list[Serve]]:
    """A serve of the built-in gimbal (or ``rig``) for each (name, [mavlink] table), started
    side by side (each takes about a second to start); all stopped afterwards, however it
    went."""
    started: list[Serve] = []
    logs: list[IO[str]] = []
    try:
        for name, mavlink in rigs:
            config = folder / f"{name}.toml"
            config.write_text(config_to_toml(replace(rig or default_config(), mavlink=mavlink)))
            port = f"sim://{name}?timing=none"
            log = folder / f"{name}.log"
            logs.append(log.open("w"))
            process = subprocess.Popen(
                [sys.executable, "-m", "gimbalctl", "--config", str(config), "--port", port,
                 "serve"], stdout=subprocess.PIPE, stderr=logs[-1], text=True, env=env)
            path = Path(env["XDG_RUNTIME_DIR"], "gimbalctl", Path(socket_path(port)).name)
            started.append(Serve(name, process, ServeClient(RunningServe(str(path),
                                                                        process.pid)), log))
        for serve in started:
            serve.wait_ready()
        yield started
    finally:
        stop_processes(*(serve.process for serve in started))
        for serve in started:
            if serve.process.stdout is not None:
                serve.process.stdout.close()
        for stream in logs:
            stream.close()


# -- MAVSDK --------------------------------------------------------------------------------

@dataclass
class MavsdkRig:
    """A serve, and MAVSDK's gimbal plugin connected to it."""

    serve: Serve
    gimbal: Gimbal
    gimbal_id: int  # MAVSDK's number for the gimbal (1: the first it found)
    ids: tuple[int, int]  # MAVSDK's own system and component ids (a ground station's)

    def look(self, pitch: float, yaw: float) -> Joints:
        """Point with MAVSDK (a DO_GIMBAL_MANAGER_PITCHYAW command) and wait until the
        joints are there: the start of a test, wherever the last one left the gimbal."""
        self.gimbal.set_angles(self.gimbal_id, 0.0, pitch, yaw, GimbalMode.YAW_FOLLOW,
                               SendMode.ONCE)
        return self.serve.still_at(joints_for(pitch, yaw))

    def rates(self, pitch_dps: float, yaw_dps: float, mode: SendMode) -> None:
        """Turn with MAVSDK at these rates (deg/s: pitch up, yaw right), roll rate 0."""
        self.gimbal.set_angular_rates(self.gimbal_id, 0.0, pitch_dps, yaw_dps,
                                      GimbalMode.YAW_FOLLOW, mode)


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[MavsdkRig]:
    """One serve (sending to MAVSDK, as ``udpout`` to a ground station) and MAVSDK as a
    ground station listening for it, with the gimbal discovered."""
    with mavsdk_rig(tmp_path_factory.mktemp("mavsdk")) as found:
        yield found


@contextlib.contextmanager
def mavsdk_rig(folder: Path, config: GimbalConfig | None = None) -> Iterator[MavsdkRig]:
    """A serve of ``config`` (the built-in gimbal's by default) and MAVSDK listening for it,
    with the gimbal discovered (skipped where MAVSDK cannot be loaded)."""
    if NO_MAVSDK is not None:
        pytest.skip(NO_MAVSDK)
    runtime = Path(tempfile.mkdtemp(prefix="gimbalctl-rt-"))  # short: sockets' paths are
    try:                                                      # at most 108 bytes
        port = free_udp_port()
        mavlink = MavlinkConfig(f"udpout:127.0.0.1:{port}", home=HOME)
        configuration = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        ids = (configuration.system_id, configuration.component_id)
        with (serving(folder, environment(folder, runtime), ("mavsdk", mavlink),
                      rig=config) as (serve,),
              Mavsdk(configuration) as ground):
            result = ground.add_any_connection(f"udpin://127.0.0.1:{port}")
            assert result == ConnectionResult.SUCCESS, result
            system = wait_for(lambda: next(iter(ground.get_systems()), None),
                              "system for MAVSDK (from the gimbal's HEARTBEAT)")
            gimbal = Gimbal(system)
            items = wait_for(lambda: gimbal.gimbal_list().gimbals,
                             "gimbal discovered by MAVSDK's gimbal plugin")
            yield MavsdkRig(serve, gimbal, items[0].gimbal_id, ids)
    finally:
        shutil.rmtree(runtime, ignore_errors=True)


def test_mavsdk_finds_the_gimbal_and_takes_then_releases_control(rig: MavsdkRig) -> None:
    (item,) = rig.gimbal.gimbal_list().gimbals
    # The manager is the device itself (component 154), as GIMBAL_MANAGER_INFORMATION says.
    assert (item.gimbal_id, item.gimbal_manager_component_id, item.gimbal_device_id) == (
        1, ML.MAV_COMP_ID_GIMBAL, ML.MAV_COMP_ID_GIMBAL)
    assert item.vendor_name == "gimbalctl"  # from GIMBAL_DEVICE_INFORMATION
    assert item.model_name == model_name(default_config()).decode()
    rig.gimbal.take_control(rig.gimbal_id, ControlMode.PRIMARY)
    # MAVSDK reads who is in control from GIMBAL_MANAGER_STATUS.
    status = wait_for(lambda: (s := rig.gimbal.get_control_status(rig.gimbal_id)).control_mode
                      == ControlMode.PRIMARY and s, "primary control in GIMBAL_MANAGER_STATUS")
    assert (status.sysid_primary_control, status.compid_primary_control) == rig.ids
    assert rig.look(-10.0, 0.0) == pytest.approx((0.0, 10.0, 0.0), abs=TOLERANCE_DEG)
    rig.gimbal.release_control(rig.gimbal_id)
    status = wait_for(lambda: (s := rig.gimbal.get_control_status(rig.gimbal_id)).control_mode
                      == ControlMode.NONE and s, "control released in GIMBAL_MANAGER_STATUS")
    assert (status.sysid_primary_control, status.compid_primary_control) == (0, 0)
    assert (status.sysid_secondary_control, status.compid_secondary_control) == (0, 0)


def test_mavsdk_finds_a_pan_tilt_head_and_points_its_optical_axis(tmp_path: Path) -> None:
    """The XL430 head: MAVSDK discovers it; a streamed attitude that rolls 5° as well pans
    and tilts it, the roll residual in the status, and MAVSDK reads back the attitude the
    camera has: no roll."""
    head = load_config(Path(__file__).resolve().parents[2] / "configs/pan-tilt-xl430.toml")
    with mavsdk_rig(tmp_path, head) as found:
        (item,) = found.gimbal.gimbal_list().gimbals
        assert item.model_name == head.name
        found.gimbal.set_angles(found.gimbal_id, 5.0, 20.0, -30.0, GimbalMode.YAW_FOLLOW,
                                SendMode.STREAM)
        assert found.serve.still_at(joints_for(20.0, -30.0)[:2]) == pytest.approx(
            (30.0, -20.0), abs=TOLERANCE_DEG)
        record = found.serve.client.request("GET", "/api/status", timeout=TIMEOUT_S)
        assert record["roll_residual_deg"] == pytest.approx(5.0, abs=TOLERANCE_DEG)
        assert_mavsdk_reads(found, 20.0, -30.0, roll=0.0)


def assert_mavsdk_reads(rig: MavsdkRig, pitch: float, yaw: float, roll: float = 0.0) -> None:
    """MAVSDK's attitude of the gimbal (its quaternion in the vehicle frame, from
    GIMBAL_DEVICE_ATTITUDE_STATUS at 10 Hz) comes to be that of ``pitch``, ``yaw`` and
    ``roll``, within a degree (the joints' tolerance, on three axes)."""
    expected = attitude_quaternion(pitch, yaw, roll)

    def off() -> float:
        q = rig.gimbal.get_attitude(rig.gimbal_id).quaternion_forward
        got = [q.w, q.x, q.y, q.z]
        return degrees_between(got, expected) if all(map(math.isfinite, got)) else 180.0
    with contextlib.suppress(AssertionError):
        wait_for(lambda: off() <= 1.0, "attitude", timeout=10.0)
    assert off() <= 1.0, (f"MAVSDK reads {rig.gimbal.get_attitude(rig.gimbal_id)}, not pitch "
                          f"{pitch}, yaw {yaw}, roll {roll}")


def time_to_turn(serve: Serve, start: Joints, axis: int, by: float, since: float) -> float:
    """Seconds from ``since`` until joint ``axis`` has turned ``by`` degrees from ``start``
    (seen at the first look after it did); the other joints must keep still meanwhile."""
    while True:
        joints = serve.joints()
        seen = time.monotonic()
        for other in {0, 1, 2} - {axis}:
            assert joints[other] == pytest.approx(start[other], abs=TOLERANCE_DEG), joints
        if (joints[axis] - start[axis]) / by >= 1.0:
            return seen - since
        assert seen < since + TIMEOUT_S, f"turned only to {joints} in {TIMEOUT_S:g} s"
        time.sleep(0.01)


def assert_turned_at(rate: float, turn: float, elapsed: float) -> None:
    """A turn of ``turn`` degrees, seen ``elapsed`` s after the rate command was sent,
    went at ``rate`` deg/s.  It cannot have been seen sooner than ``turn / rate`` (it
    speeds up from rest, and is seen after it happened), beyond one servo tick's worth;
    how much later depends on the machine's load, so the bound above is generous.  Rates
    read in the wrong unit fail either way: rad/s for deg/s is 57 times too fast (capped
    by the joints' 180°/s), deg/s for rad/s 57 times too slow."""
    least = turn / rate
    assert least * 0.97 <= elapsed <= least * 3 + 1.0, (
        f"{turn}° took {elapsed:.3f} s at {rate}°/s (at least {least:.3f} s)")


TURN_DEG = 20.0  # how far a rate test turns (at 60°/s: a third of a second)


def turn_at(rig: MavsdkRig, start: Joints, pitch_dps: float, yaw_dps: float,
            mode: SendMode) -> Joints:
    """Turn from ``start`` (at rest) at a pitch or a yaw rate until its joint has turned
    ``TURN_DEG``, then send a zero rate: the turn went at the rate asked, no other joint
    moved, and the gimbal stopped (soon after: well short of any limit).  Where it stopped."""
    axis, rate = (1, pitch_dps) if pitch_dps else (0, yaw_dps)
    by = -math.copysign(TURN_DEG, rate)  # pitch up is tilt negative, yaw right pan negative
    sent = time.monotonic()
    rig.rates(pitch_dps, yaw_dps, mode)
    try:
        elapsed = time_to_turn(rig.serve, start, axis, by, sent)
    finally:
        rig.rates(0.0, 0.0, mode)  # a zero rate stops it
    assert_turned_at(abs(rate), TURN_DEG, elapsed)
    stopped = rig.serve.still_at(quiet_s=0.3)
    turned = (stopped[axis] - start[axis]) / by * TURN_DEG
    assert TURN_DEG - TOLERANCE_DEG < turned < 90.0, stopped
    others = [j for j in range(3) if j != axis]
    assert [stopped[j] for j in others] == pytest.approx([start[j] for j in others],
                                                         abs=TOLERANCE_DEG), stopped
    return stopped


def test_mavsdk_rates_turn_the_camera_at_the_rate_asked(rig: MavsdkRig) -> None:
    # Once: DO_GIMBAL_MANAGER_PITCHYAW (which MAVSDK sends as COMMAND_INT) with NaN angles
    # and rates in deg/s.  Pitch down: tilt turns positive.
    start = rig.look(0.0, 0.0)
    pitched = turn_at(rig, start, -60.0, 0.0, SendMode.ONCE)
    # Streamed: one GIMBAL_MANAGER_SET_ATTITUDE with angular velocities only (rad/s; it
    # turns on while MAVSDK's HEARTBEATs come).  Yaw right: pan turns negative.
    turn_at(rig, pitched, 0.0, 60.0, SendMode.STREAM)


def test_mavsdk_roi_location_counts_the_altitude_from_home(rig: MavsdkRig) -> None:
    """MAVSDK sends DO_SET_ROI_LOCATION as COMMAND_INT in MAV_FRAME_GLOBAL_RELATIVE_ALT:
    the altitude is above home (500 m), not above sea level."""
    north = east = 100.0
    below = 100.0
    lat = HOME[0] + math.degrees(north / EARTH_RADIUS_M)
    lon = HOME[1] + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(HOME[0]))))
    rig.gimbal.set_roi_location(rig.gimbal_id, lat, lon, -below)
    # 45° right of ahead, and atan(100 / 141.4) = 35.3° down (read as above sea level,
    # -100 m is 600 m below the gimbal: 76.7° down).
    down = math.degrees(math.atan2(below, math.hypot(north, east)))
    assert rig.serve.still_at(joints_for(-down, 45.0)) == pytest.approx(
        (-45.0, down, 0.0), abs=TOLERANCE_DEG)
    assert_mavsdk_reads(rig, -down, 45.0)


def test_mavsdk_angles_move_the_servos_and_read_back(rig: MavsdkRig) -> None:
    # Once: DO_GIMBAL_MANAGER_PITCHYAW, acknowledged.  Pitch -30° (down), yaw 20° (right).
    assert rig.look(-30.0, 20.0) == pytest.approx((-20.0, 30.0, 0.0), abs=TOLERANCE_DEG)
    assert_mavsdk_reads(rig, -30.0, 20.0)
    # Streamed: one GIMBAL_MANAGER_SET_ATTITUDE (a quaternion) is a setpoint to head for;
    # it may roll the camera too (+5°: the right side down).
    rig.gimbal.set_angles(rig.gimbal_id, 5.0, 10.0, 60.0, GimbalMode.YAW_FOLLOW,
                          SendMode.STREAM)
    assert rig.serve.still_at(joints_for(10.0, 60.0, 5.0)) == pytest.approx(
        (-60.0, -10.0, 5.0), abs=TOLERANCE_DEG)
    assert_mavsdk_reads(rig, 10.0, 60.0, 5.0)


def test_mavsdk_pitch_rate_pitches_a_camera_that_looks_sideways(rig: MavsdkRig) -> None:
    """At yaw 90° (looking right), a pitch rate down must still tilt the camera down,
    with the pan where it is and the roll level (MAVSDK asks ROLL_LOCK | PITCH_LOCK)."""
    start = rig.look(0.0, 90.0)
    rig.rates(-60.0, 0.0, SendMode.ONCE)
    try:
        wait_for(lambda: max(abs(a - b) for a, b in zip(rig.serve.joints(), start,
                                                         strict=True)) >= 20.0,
                 "turn of 20°", timeout=10.0)
    finally:
        rig.rates(0.0, 0.0, SendMode.ONCE)
    pan, tilt, roll = rig.serve.still_at(quiet_s=0.3)
    assert (pan, roll) == pytest.approx((-90.0, 0.0), abs=1.0), (pan, tilt, roll)
    assert tilt > 15.0, (pan, tilt, roll)


def test_mavsdk_yaw_rate_into_the_pan_limit_stops_there(rig: MavsdkRig) -> None:
    """Yaw right at 60°/s from 165° right: the pan turns on to its limit at -180° and
    stops there; it never turns back (the camera yawing left, against the command)."""
    rig.look(0.0, 165.0)
    rig.rates(0.0, 60.0, SendMode.STREAM)
    lowest = 180.0
    readings: list[tuple[float, float]] = []
    try:
        deadline = time.monotonic() + 10.0
        while True:
            now, pan = time.monotonic(), rig.serve.joints()[0]
            lowest = min(lowest, pan)
            # (a degree or so back off the limit could be braking; the swing is 255°)
            assert pan <= lowest + 10.0, f"the pan turned back from {lowest:.1f}° to {pan:.1f}°"
            readings = [(t, p) for t, p in readings if t >= now - 0.3] + [(now, pan)]
            if pan <= -180.0 + TOLERANCE_DEG and now - readings[0][0] >= 0.27 and all(
                    abs(p - pan) < STILL_DEG for _, p in readings):
                break  # at the limit, and still
            assert now < deadline, f"the pan did not stop at its limit: {pan:.1f}°"
            time.sleep(0.01)
    finally:
        rig.rates(0.0, 0.0, SendMode.STREAM)


# -- MAVProxy as the router ----------------------------------------------------------------

class GroundStation:
    """A pymavlink ground station on ``udpin`` (where the router's ``--out`` sends): it
    keeps the last message of each kind from each (system, component), and every ACK."""

    def __init__(self, port: int) -> None:
        self.conn: Any = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=GROUND[0], source_component=GROUND[1])
        self.last: dict[tuple[int, int, str], Any] = {}
        self.acks: list[Any] = []

    def close(self) -> None:
        self.conn.close()

    def pump(self, until: Callable[[], bool], what: str, timeout: float = TIMEOUT_S) -> None:
        """Read what comes until ``until()`` holds; AssertionError after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while not until():
            left = deadline - time.monotonic()
            assert left > 0, f"no {what} within {timeout:g} s; heard {sorted(self.last)}"
            message = self.conn.recv_match(blocking=True, timeout=min(left, 0.1))
            if message is None or message.get_type() == "BAD_DATA":
                continue
            source = (message.get_srcSystem(), message.get_srcComponent())
            self.last[(*source, message.get_type())] = message
            if message.get_type() == "COMMAND_ACK":
                self.acks.append(message)

    def heard(self, gimbal: tuple[int, int], kind: str) -> Any:
        """The last ``kind`` message from ``gimbal`` (system, component), or None."""
        return self.last.get((*gimbal, kind))

    def fresh(self, gimbal: tuple[int, int], kind: str) -> Any:
        """The next ``kind`` message from ``gimbal`` (a stream's, sent from now on)."""
        self.last.pop((*gimbal, kind), None)
        self.pump(lambda: self.heard(gimbal, kind) is not None, f"{kind} from {gimbal}")
        return self.heard(gimbal, kind)

    def command(self, gimbal: tuple[int, int], command: int, *params: float) -> int:
        """Send COMMAND_LONG to ``gimbal``; the result of the ACK it answers with (to us)."""
        before = len(self.acks)
        values = [*params, *([0.0] * (7 - len(params)))]
        self.conn.mav.command_long_send(*gimbal, command, 0, *values)

        def answered() -> Any:
            return next((ack for ack in self.acks[before:] if ack.command == command and
                         (ack.get_srcSystem(), ack.get_srcComponent()) == gimbal), None)
        self.pump(lambda: answered() is not None, f"COMMAND_ACK {command} from {gimbal}")
        ack = answered()
        assert (ack.target_system, ack.target_component) == GROUND
        return int(ack.result)

    def sync(self, gimbal: tuple[int, int]) -> None:
        """Once this returns, ``gimbal`` has acted on all sent to it before: it reads its
        messages in order and answers this request (for a message it does not have) after
        them, and the router keeps the order of each link."""
        assert self.command(gimbal, ML.MAV_CMD_REQUEST_MESSAGE, 33
                            ) == ML.MAV_RESULT_UNSUPPORTED


@contextlib.contextmanager
def mavproxy(folder: Path, env: dict[str, str], masters: list[int],
             out: int) -> Iterator[subprocess.Popen[str]]:
    """MAVProxy routing between a ``udpin`` master link per port in ``masters`` (each
    serve sends there with ``udpout``) and ``--out`` to the ground station on ``out``: no
    modules but its link, no state written, no console."""
    if not MAVPROXY.exists():
        pytest.skip(f"MAVProxy's mavproxy.py is not installed beside {sys.executable}")
    command = [sys.executable, str(MAVPROXY), "--daemon", "--non-interactive", "--nowait",
               "--no-state", "--default-modules=", "--out", f"udpout:127.0.0.1:{out}"]
    for port in masters:
        command += ["--master", f"udpin:127.0.0.1:{port}"]
    with (folder / "mavproxy.log").open("w") as log:
        process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log,
                                   stderr=subprocess.STDOUT, text=True, env=env, cwd=folder)
        try:
            yield process
        finally:
            stop_processes(process)


def test_mavproxy_routes_two_gimbals_and_a_command_moves_only_its_own(
        tmp_path: Path, runtime_dir: Path) -> None:
    """Two serves, each on a master link of MAVProxy, and a ground station on its output.
    MAVProxy routes by system id (a targeted message goes to the link that last brought
    that system's HEARTBEAT), so the two gimbals are two systems here."""
    left, right = (1, 154), (2, 155)
    links = [free_udp_port(), free_udp_port()]
    ground_port = free_udp_port()
    env = environment(tmp_path, runtime_dir)
    ground = GroundStation(ground_port)
    try:
        with (mavproxy(tmp_path, env, links, ground_port) as router,
              serving(tmp_path, env, *(
                  (name, MavlinkConfig(f"udpout:127.0.0.1:{link}", system_id=system,
                                       component_id=component))
                  for name, link, (system, component) in (("left", links[0], left),
                                                          ("right", links[1], right))))
              as (left_serve, right_serve)):
            kinds = ("HEARTBEAT", "GIMBAL_DEVICE_ATTITUDE_STATUS", "GIMBAL_MANAGER_STATUS")
            ground.pump(lambda: all(ground.heard(g, k) is not None
                                    for g in (left, right) for k in kinds),
                        "heartbeat and statuses of both gimbals through MAVProxy")
            assert router.poll() is None
            for gimbal in (left, right):
                assert ground.heard(gimbal, "HEARTBEAT").type == ML.MAV_TYPE_GIMBAL
                assert ground.heard(gimbal, "GIMBAL_MANAGER_STATUS").gimbal_device_id == \
                    gimbal[1]
            # Pitch -20°, yaw 10° for the right gimbal: it moves, the left one does not.
            assert ground.command(right, ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -20, 10, NAN,
                                  NAN, 0, 0, right[1]) == ML.MAV_RESULT_ACCEPTED
            moved = right_serve.still_at(joints_for(-20.0, 10.0))
            ground.sync(left)
            assert left_serve.joints() == pytest.approx((0.0, 0.0, 0.0), abs=0.05)
            # The attitude each streams through the router says so.
            q_right = list(ground.fresh(right, "GIMBAL_DEVICE_ATTITUDE_STATUS").q)
            assert degrees_between(q_right, attitude_quaternion(-20.0, 10.0)) < 1.0, q_right
            q_left = list(ground.fresh(left, "GIMBAL_DEVICE_ATTITUDE_STATUS").q)
            assert degrees_between(q_left, [1.0, 0.0, 0.0, 0.0]) < 0.1, q_left
            # The router brings a command for component 154 of system 2 to the right serve's
            # link, but the right gimbal is 155: it neither answers nor moves.
            before = len(ground.acks)
            ground.conn.mav.command_long_send(2, 154, ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
                                              0, 10, 0, NAN, NAN, 0, 0, 0)
            ground.sync(right)
            assert [a.command for a in ground.acks[before:]] == [ML.MAV_CMD_REQUEST_MESSAGE]
            assert right_serve.joints() == pytest.approx(moved, abs=0.05)
            # And the left one takes its own command, the right one staying where it was.
            assert ground.command(left, ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, NAN, -15, NAN,
                                  NAN, 0, 0, 0) == ML.MAV_RESULT_ACCEPTED
            left_serve.still_at(joints_for(0.0, -15.0))
            ground.sync(right)
            assert right_serve.joints() == pytest.approx(moved, abs=0.05)
    finally:
        ground.close()

