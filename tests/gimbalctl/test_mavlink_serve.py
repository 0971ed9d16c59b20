"""MAVLink Gimbal Protocol v2 against a serve's controller on the simulator.

A pymavlink peer on loopback UDP plays ground station and autopilot: every
message and command the serve handles, checked through the frame conversion
against where the joints went; bad and foreign messages move nothing.  The
serve runs on stepped simulated time (see serve_rigs): the streams' intervals,
lapsing rate setpoints and moves all keep to it, and it moves only as the test
lets it (``pass_time``, ``still``, a peer waiting for a stream's message).
"""

from __future__ import annotations

import itertools
import math
import socket
import statistics
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any

import pytest
from pymavlink import mavutil

from firmware_sim.clock import GatedClock
from gimbalctl import GimbalConfig, default_config
from gimbalctl.config.rig import MavlinkConfig
from gimbalctl.serve import frames
from gimbalctl.serve.controller import ServeController
from gimbalctl.serve.mavlink import ML, RATE_LAPSE_S, MavlinkEndpoint

from .serve_rigs import STEP_S, bus_name, gated, joints_deg, pass_time, running_controller, still

NAN = math.nan
GIMBAL = 154
R = math.radians


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


_LATE_S = 0.2  # wall seconds a message already sent may still take to arrive


class Peer:
    """A ground station / autopilot: pymavlink on udpin, as ground stations listen.

    With ``clock`` (a stepped serve's), waiting for a stream's message lets the serve's
    simulated time run on, a step at a time, until it comes."""

    def __init__(self, port: int, system: int = 255, component: int = 190,
                 clock: GatedClock | None = None) -> None:
        self.conn: Any = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}",
                                                    source_system=system,
                                                    source_component=component)
        self.mav: Any = self.conn.mav
        self.clock = clock

    def close(self) -> None:
        self.conn.close()

    def drain(self) -> None:
        """Forget what has arrived so far (streams queue up between two looks)."""
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def receive(self, kind: str, timeout: float = 10.0, component: int = GIMBAL) -> Any:
        """The next ``kind`` message from ``component``; None after ``timeout`` seconds: of
        the serve's simulated time with a ``clock``, else of wall time."""
        clock = self.clock
        if clock is None:
            return self._arrived(kind, timeout, component)
        end = clock.monotonic() + timeout
        while (message := self._arrived(kind, 0.0, component)) is None:
            if clock.monotonic() >= end:  # what was sent by then may still be on its way
                return self._arrived(kind, _LATE_S, component)
            clock.run_to(min(clock.monotonic() + STEP_S, end))
        return message

    def _arrived(self, kind: str, timeout: float, component: int) -> Any:
        """The next ``kind`` message from ``component`` within ``timeout`` wall seconds
        (0: of those already arrived); None if none."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            message = self.conn.recv_match(type=kind, blocking=left > 0,
                                           timeout=max(left, 0.0))
            if message is None or message.get_srcComponent() == component:
                return message

    def command(self, command: int, *params: float, component: int = GIMBAL,
                source: int | None = None, timeout: float = 10.0) -> int | None:
        """Send COMMAND_LONG; the result of its ACK (None: no ACK within ``timeout`` wall
        seconds: the serve answers as soon as its loop has taken a command up, and a
        stepped serve's time runs on for that by itself, see serve_rigs._Handover)."""
        if source is not None:
            self.mav.srcComponent = source
        p = [*params, *([0.0] * (7 - len(params)))]
        self.mav.command_long_send(1, component, command, 0, *p)
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            ack = self._arrived("COMMAND_ACK", left, component)
            if ack is not None and ack.command == command:
                assert (ack.target_system, ack.target_component) == (255, self.mav.srcComponent)
                return int(ack.result)
        return None

    def command_int(self, command: int, frame: int, params: tuple[float, ...], x: int, y: int,
                    z: float, timeout: float = 10.0) -> int | None:
        """Send COMMAND_INT (params: its first four); the result of its ACK, as ``command``."""
        self.mav.command_int_send(1, GIMBAL, frame, command, 0, 0, *params, x, y, z)
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            ack = self._arrived("COMMAND_ACK", left, GIMBAL)
            if ack is not None and ack.command == command:
                return int(ack.result)
        return None


@dataclass
class Rig:
    controller: ServeController
    endpoint: MavlinkEndpoint
    peer: Peer
    port: int


@contextmanager
def mavlink_rig(home: tuple[float, float, float] | None = None,
                component: int = GIMBAL, config: GimbalConfig | None = None) -> Iterator[Rig]:
    """A stepped serve of ``config`` (the built-in gimbal's by default) speaking MAVLink
    to a peer, once its first HEARTBEAT has come."""
    port = free_udp_port()
    settings = MavlinkConfig(f"udpout:127.0.0.1:{port}", component_id=component, home=home)
    with running_controller(replace(config or default_config(), mavlink=settings),
                            stepped=True) as controller:
        peer = Peer(port, clock=gated(controller))
        endpoint = MavlinkEndpoint(controller, settings)
        endpoint.start()
        try:
            assert peer.receive("HEARTBEAT", component=component) is not None
            yield Rig(controller, endpoint, peer, port)
        finally:
            endpoint.close()
            peer.close()


@pytest.fixture
def rig() -> Iterator[Rig]:
    with mavlink_rig(home=(47.0, 8.0, 500.0)) as r:
        yield r


def test_heartbeat_says_gimbal_in_mavlink_2(rig: Rig) -> None:
    beat = rig.peer.receive("HEARTBEAT")
    assert (beat.type, beat.autopilot) == (ML.MAV_TYPE_GIMBAL, ML.MAV_AUTOPILOT_INVALID)
    assert beat.system_status == ML.MAV_STATE_ACTIVE
    assert beat.get_srcSystem() == 1
    assert rig.peer.conn.WIRE_PROTOCOL_VERSION == "2.0"


def test_informations_on_request_carry_the_limits(rig: Rig) -> None:
    assert rig.peer.command(ML.MAV_CMD_REQUEST_MESSAGE, 283) == ML.MAV_RESULT_ACCEPTED
    info = rig.peer.receive("GIMBAL_DEVICE_INFORMATION")
    assert info.vendor_name == "gimbalctl"
    # the config's name (35 bytes) does not fit MAVLink's 32: what the rig is built of
    assert len(default_config().name.encode()) > 32
    assert info.model_name == "ZYX, 3x XM430-W350"
    # pan ±180° is yaw ±180°; tilt -120..120 mirrored; roll -90..90.
    assert (info.yaw_min, info.yaw_max) == pytest.approx((-math.pi, math.pi))
    assert (info.pitch_min, info.pitch_max) == pytest.approx((R(-120), R(120)))
    assert (info.roll_min, info.roll_max) == pytest.approx((R(-90), R(90)))
    for cap in (ML.GIMBAL_DEVICE_CAP_FLAGS_HAS_NEUTRAL, ML.GIMBAL_DEVICE_CAP_FLAGS_HAS_YAW_AXIS):
        assert info.cap_flags & cap
    # A pan of ±180° turns no further: a yaw rate stops at its limit, it never winds on.
    assert not info.cap_flags & ML.GIMBAL_DEVICE_CAP_FLAGS_SUPPORTS_INFINITE_YAW
    assert info.cap_flags2 & 0xFFFF == info.cap_flags
    assert info.gimbal_device_id == 0
    assert rig.peer.command(ML.MAV_CMD_REQUEST_MESSAGE, 280) == ML.MAV_RESULT_ACCEPTED
    manager = rig.peer.receive("GIMBAL_MANAGER_INFORMATION")
    assert manager.gimbal_device_id == GIMBAL
    assert manager.pitch_min == pytest.approx(R(-120))
    assert rig.peer.command(ML.MAV_CMD_REQUEST_MESSAGE, 33) == ML.MAV_RESULT_UNSUPPORTED
    assert rig.peer.command(ML.MAV_CMD_DO_SET_SERVO, 1, 1500) == ML.MAV_RESULT_UNSUPPORTED


ESTIMATOR_ATTITUDE = 1


def autopilot_state(peer: Peer, vehicle: Any, *, delay_us: int = 0,
                    estimator: int = ESTIMATOR_ATTITUDE, source: tuple[int, int] = (1, 1),
                    yaw_rate: float = NAN) -> None:
    """AUTOPILOT_STATE_FOR_GIMBAL_DEVICE with the vehicle's attitude (NED <- FRD), as the
    autopilot (system 1, component 1: whom the serve trusts by default) sends it."""
    mav = peer.mav
    before = (mav.srcSystem, mav.srcComponent)
    mav.srcSystem, mav.srcComponent = source
    try:
        mav.autopilot_state_for_gimbal_device_send(
            1, GIMBAL, 0, list(vehicle.as_wxyz()), delay_us, NAN, NAN, NAN, 0, yaw_rate,
            estimator, 0)
    finally:
        mav.srcSystem, mav.srcComponent = before


def sync(rig: Rig) -> None:
    """Once this returns, the serve has acted on every message sent before: they are read
    and acted on in order, and this one's ACK comes after."""
    assert rig.peer.command(ML.MAV_CMD_REQUEST_MESSAGE, 33) == ML.MAV_RESULT_UNSUPPORTED


def settle(rig: Rig) -> tuple[float, float, float]:
    sync(rig)
    return still(rig.controller)


def assert_attitude_matches_joints(rig: Rig) -> None:
    """The streamed attitude is the joints' orientation, in MAVLink's frame."""
    rig.peer.drain()
    status = rig.peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS")
    sent = frames.setpoint(list(status.q))
    assert sent is not None
    base = rig.controller.gimbal.model.forward(rig.controller.pose.joints)
    assert sent.angle_to(frames.to_mavlink(base)) < R(1.0)
    assert status.flags & frames.YAW_IN_VEHICLE_FRAME


def test_pitchyaw_command_goes_through_the_frame_table(rig: Rig) -> None:
    # MAVLink pitch -30° (down) is tilt +30°; yaw +20° (right) is pan -20°.
    result = rig.peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -30, 20, NAN, NAN, 0, 0,
                              GIMBAL)
    assert result == ML.MAV_RESULT_ACCEPTED
    assert settle(rig) == pytest.approx((-20.0, 30.0, 0.0), abs=0.6)
    assert_attitude_matches_joints(rig)
    # A NaN yaw keeps the yaw where it is.
    assert rig.peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 10, NAN, NAN, NAN
                            ) == ML.MAV_RESULT_ACCEPTED
    assert settle(rig) == pytest.approx((-20.0, -10.0, 0.0), abs=0.6)


def test_set_attitude_messages_move_the_camera(rig: Rig) -> None:
    q = frames.pitch_yaw(R(10), R(-40))
    rig.peer.mav.gimbal_device_set_attitude_send(1, GIMBAL, 0, list(q.as_wxyz()),
                                                 NAN, NAN, NAN)
    assert settle(rig) == pytest.approx((40.0, -10.0, 0.0), abs=0.6)
    q = frames.pitch_yaw(R(-45), R(0))
    rig.peer.mav.gimbal_manager_set_attitude_send(1, GIMBAL, 0, GIMBAL, list(q.as_wxyz()),
                                                  NAN, NAN, NAN)
    assert settle(rig) == pytest.approx((0.0, 45.0, 0.0), abs=0.6)
    rig.peer.mav.gimbal_manager_set_pitchyaw_send(1, GIMBAL, 0, 0, R(5), R(60), NAN, NAN)
    assert settle(rig) == pytest.approx((-60.0, -5.0, 0.0), abs=0.6)
    assert_attitude_matches_joints(rig)


def test_nothing_moves_for_nan_zero_or_foreign_setpoints(rig: Rig) -> None:
    peer = rig.peer
    peer.mav.gimbal_device_set_attitude_send(1, GIMBAL, 0, [NAN] * 4, NAN, NAN, NAN)
    peer.mav.gimbal_device_set_attitude_send(1, GIMBAL, 0, [0.0] * 4, NAN, NAN, NAN)
    peer.mav.gimbal_device_set_attitude_send(1, GIMBAL, 0, [1.0, NAN, 0.0, 0.0], NAN, NAN, NAN)
    q = list(frames.pitch_yaw(R(-30), R(30)).as_wxyz())
    peer.mav.gimbal_device_set_attitude_send(1, 171, 0, q, NAN, NAN, NAN)  # another gimbal
    peer.mav.gimbal_device_set_attitude_send(7, GIMBAL, 0, q, NAN, NAN, NAN)  # another system
    peer.mav.gimbal_manager_set_attitude_send(1, GIMBAL, 0, 171, q, NAN, NAN, NAN)
    peer.mav.gimbal_manager_set_pitchyaw_send(1, GIMBAL, 0, 0, NAN, NAN, NAN, NAN)
    assert peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, NAN, NAN, NAN, NAN
                        ) == ML.MAV_RESULT_DENIED
    assert peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 10, 10, NAN, NAN, 0, 0, 171
                        ) == ML.MAV_RESULT_DENIED
    # A joint limit: pitch 150° up is out of the tilt range; the command fails, nothing moves.
    assert peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 150, 0, NAN, NAN
                        ) == ML.MAV_RESULT_DENIED
    # A command for another component gets no answer from this one.
    assert peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 10, 10, component=171,
                        timeout=2.0) is None
    assert settle(rig) == pytest.approx((0.0, 0.0, 0.0), abs=0.05)


def test_rate_setpoints_turn_then_lapse(rig: Rig) -> None:
    # Yaw right at 0.5 rad/s: pan turns negative, then the command lapses and it brakes.
    rig.peer.mav.gimbal_manager_set_pitchyaw_send(1, GIMBAL, 0, 0, NAN, NAN, NAN, 0.5)
    sync(rig)
    pass_time(rig.controller, 0.3)
    assert joints_deg(rig.controller)[0] < -1.0
    turned = math.degrees(0.5 * RATE_LAPSE_S)  # its sender sends no heartbeat
    assert settle(rig)[0] == pytest.approx(-turned, abs=3.0)
    # Angular velocity in GIMBAL_DEVICE_SET_ATTITUDE: pitch up, so tilt goes negative.
    assert rig.peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, 0, NAN, NAN
                            ) == ML.MAV_RESULT_ACCEPTED
    assert settle(rig) == pytest.approx((0.0, 0.0, 0.0), abs=0.6)
    rig.peer.mav.gimbal_device_set_attitude_send(1, GIMBAL, 0, [NAN] * 4, NAN, 0.2, NAN)
    assert settle(rig)[1] == pytest.approx(-math.degrees(0.2 * RATE_LAPSE_S), abs=3.0)


def test_a_pitch_rate_pitches_whichever_way_the_camera_yaws(rig: Rig) -> None:
    # Yawed 90° right (pan -90°), pitch up at 0.2 rad/s: tilt goes negative and the camera
    # stays level (about the base's y it would roll instead).
    assert rig.peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, 90, NAN, NAN
                            ) == ML.MAV_RESULT_ACCEPTED
    assert settle(rig) == pytest.approx((-90.0, 0.0, 0.0), abs=0.6)
    rig.peer.mav.gimbal_manager_set_pitchyaw_send(1, GIMBAL, 0, 0, NAN, NAN, 0.2, NAN)
    pan, tilt, roll = settle(rig)
    assert tilt == pytest.approx(-math.degrees(0.2 * RATE_LAPSE_S), abs=3.0)
    assert (pan, roll) == pytest.approx((-90.0, 0.0), abs=0.6)


def heartbeat(rig: Rig, component: int = 190) -> None:
    rig.peer.mav.srcComponent = component
    rig.peer.mav.heartbeat_send(ML.MAV_TYPE_GCS, ML.MAV_AUTOPILOT_INVALID, 0, 0,
                                ML.MAV_STATE_ACTIVE)
    rig.peer.mav.srcComponent = 190


def test_a_rate_turns_on_while_its_senders_heartbeat_comes(rig: Rig) -> None:
    # One rate message, then only the sender's heartbeat at 1 Hz: it turns on for 6 s.
    rate = R(10.0)
    rig.peer.mav.gimbal_manager_set_pitchyaw_send(1, GIMBAL, 0, 0, NAN, NAN, NAN, rate)
    sync(rig)
    start = joints_deg(rig.controller)[0]
    for _ in range(6):
        pass_time(rig.controller, 1.0)
        heartbeat(rig)
        sync(rig)
    assert start - joints_deg(rig.controller)[0] == pytest.approx(60.0, abs=1.5)
    # Heartbeats from someone else do not keep it: it lapses RATE_LAPSE_S after the last.
    for _ in range(5):
        pass_time(rig.controller, 1.0)
        heartbeat(rig, component=191)
        sync(rig)
    pan = settle(rig)[0]
    assert start - pan == pytest.approx(60.0 + 10.0 * RATE_LAPSE_S, abs=2.0)
    # A stop is not undone by the sender's next heartbeat.
    rig.peer.mav.gimbal_manager_set_pitchyaw_send(1, GIMBAL, 0, 0, NAN, NAN, NAN, -rate)
    sync(rig)
    pass_time(rig.controller, 0.5)
    rig.controller.stop().result()
    stopped = settle(rig)[0]
    heartbeat(rig)
    sync(rig)
    pass_time(rig.controller, 1.0)
    assert settle(rig)[0] == pytest.approx(stopped, abs=0.05)


def test_primary_control_locks_out_the_others(rig: Rig) -> None:
    peer = rig.peer
    assert peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -2, -2, -1, -1, 0, 0, 0,
                        source=190) == ML.MAV_RESULT_ACCEPTED
    status = peer.receive("GIMBAL_MANAGER_STATUS")
    assert (status.primary_control_sysid, status.primary_control_compid) == (255, 190)
    assert status.gimbal_device_id == GIMBAL
    # Another component is denied, and its messages are ignored.
    assert peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -20, 0, NAN, NAN,
                        source=191) == ML.MAV_RESULT_DENIED
    peer.mav.gimbal_manager_set_pitchyaw_send(1, GIMBAL, 0, 0, R(-20), 0.0, NAN, NAN)
    assert settle(rig) == pytest.approx((0.0, 0.0, 0.0), abs=0.05)
    # The primary is obeyed; after it releases, anyone is again.
    assert peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -20, 0, NAN, NAN,
                        source=190) == ML.MAV_RESULT_ACCEPTED
    assert settle(rig)[1] == pytest.approx(20.0, abs=0.6)
    assert peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -3, -3, -1, -1,
                        source=190) == ML.MAV_RESULT_ACCEPTED
    assert peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, 0, NAN, NAN,
                        source=191) == ML.MAV_RESULT_ACCEPTED
    assert settle(rig)[1] == pytest.approx(0.0, abs=0.6)


def intervals_ms(peer: Peer, count: int) -> list[int]:
    stamps = [peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS").time_boot_ms for _ in range(count)]
    return [b - a for a, b in itertools.pairwise(stamps)]


def test_message_intervals_are_honoured(rig: Rig) -> None:
    peer = rig.peer
    assert peer.command(ML.MAV_CMD_SET_MESSAGE_INTERVAL, 285, 500_000) == ML.MAV_RESULT_ACCEPTED
    peer.drain()
    peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS")
    assert statistics.median(intervals_ms(peer, 4)) >= 450  # never faster than asked
    assert peer.command(ML.MAV_CMD_SET_MESSAGE_INTERVAL, 285, 50_000) == ML.MAV_RESULT_ACCEPTED
    peer.drain()
    peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS")
    fast = intervals_ms(peer, 21)
    assert min(fast) >= 0 and statistics.median(fast) < 300
    assert peer.command(ML.MAV_CMD_SET_MESSAGE_INTERVAL, 285, -1) == ML.MAV_RESULT_ACCEPTED
    pass_time(rig.controller, 0.2)
    peer.drain()  # what was already on its way
    assert peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS", timeout=1.5) is None
    assert peer.command(ML.MAV_CMD_SET_MESSAGE_INTERVAL, 285, 0) == ML.MAV_RESULT_ACCEPTED
    assert peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS", timeout=3) is not None
    assert peer.command(ML.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 100_000
                        ) == ML.MAV_RESULT_UNSUPPORTED


def test_region_of_interest_then_neutral_then_retract(rig: Rig) -> None:
    lat0, lon0, alt0 = 47.0, 8.0, 500.0
    east = math.degrees(200.0 / (frames.EARTH_RADIUS_M * math.cos(R(lat0))))
    # 200 m east at the gimbal's altitude: look level to the right (pan -90°).
    assert rig.peer.command(ML.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, lat0, lon0 + east,
                            alt0) == ML.MAV_RESULT_ACCEPTED
    assert settle(rig) == pytest.approx((-90.0, 0.0, 0.0), abs=0.6)
    assert rig.peer.command(ML.MAV_CMD_DO_SET_ROI_NONE) == ML.MAV_RESULT_ACCEPTED
    assert settle(rig) == pytest.approx((0.0, 0.0, 0.0), abs=0.6)
    q = list(frames.pitch_yaw(R(-30), 0.0).as_wxyz())
    rig.peer.mav.gimbal_device_set_attitude_send(1, GIMBAL, frames.RETRACT, q, NAN, NAN, NAN)
    sync(rig)
    pass_time(rig.controller, 0.5)
    assert not any(s.torque_on for s in rig.controller.status().servos)
    rig.peer.drain()
    status = rig.peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS")
    assert status.flags & frames.RETRACT
    # The next setpoint takes hold again.
    rig.peer.mav.gimbal_device_set_attitude_send(1, GIMBAL, 0, q, NAN, NAN, NAN)
    assert settle(rig) == pytest.approx((0.0, 30.0, 0.0), abs=0.6)


def test_roi_needs_a_home_position() -> None:
    with mavlink_rig(home=None) as rig:
        assert rig.peer.command(ML.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, 0, 0, 47.0, 8.0, 500.0
                                ) == ML.MAV_RESULT_DENIED
        assert settle(rig) == pytest.approx((0.0, 0.0, 0.0), abs=0.05)


def test_earth_frame_yaw_uses_the_autopilot_heading(rig: Rig) -> None:
    vehicle = frames.pitch_yaw(0.0, R(30))  # heading 30° east of north
    autopilot_state(rig.peer, vehicle)
    sync(rig)
    pass_time(rig.controller, 0.3)
    q = list(frames.pitch_yaw(0.0, R(50)).as_wxyz())  # 50° east of north
    rig.peer.mav.gimbal_device_set_attitude_send(1, GIMBAL, frames.YAW_IN_EARTH_FRAME, q,
                                                 NAN, NAN, NAN)
    assert settle(rig) == pytest.approx((-20.0, 0.0, 0.0), abs=0.6)
    rig.peer.drain()
    status = rig.peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS")
    assert status.delta_yaw == pytest.approx(R(30), abs=1e-4)
    # The legacy rule: YAW_LOCK without YAW_IN_VEHICLE_FRAME is earth frame too.
    rig.peer.mav.gimbal_device_set_attitude_send(1, GIMBAL, frames.YAW_LOCK, q, NAN, NAN, NAN)
    assert settle(rig) == pytest.approx((-20.0, 0.0, 0.0), abs=0.6)
    rig.peer.mav.gimbal_device_set_attitude_send(
        1, GIMBAL, frames.YAW_LOCK | frames.YAW_IN_VEHICLE_FRAME, q, NAN, NAN, NAN)
    assert settle(rig) == pytest.approx((-50.0, 0.0, 0.0), abs=0.6)


def test_a_restarted_peer_is_served_again(rig: Rig) -> None:
    rig.peer.close()
    pass_time(rig.controller, 0.5)  # the serve keeps sending into the void meanwhile
    rig.peer = Peer(rig.port, clock=rig.peer.clock)
    assert rig.peer.receive("HEARTBEAT") is not None
    assert rig.peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, -45, NAN, NAN
                            ) == ML.MAV_RESULT_ACCEPTED
    assert settle(rig) == pytest.approx((45.0, 0.0, 0.0), abs=0.6)


def test_two_gimbals_on_one_port_steered_by_component() -> None:
    """Two serves send to one UDP port; a router-like peer forwards to both."""
    port = free_udp_port()
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", port))
    peer.settimeout(0.5)
    encoder: Any = ML.MAVLink(None, srcSystem=255, srcComponent=190)
    decoder: Any = ML.MAVLink(None)
    decoder.robust_parsing = True
    with running_controller(stepped=True) as first, running_controller(stepped=True) as second:
        endpoints = [MavlinkEndpoint(ctl, MavlinkConfig(f"udpout:127.0.0.1:{port}",
                                                        component_id=component))
                     for ctl, component in ((first, 154), (second, 171))]
        for endpoint in endpoints:
            endpoint.start()
        try:
            senders: dict[int, tuple[str, int]] = {}
            acks: list[int] = []

            def pump(seconds: float, until: Callable[[], bool]) -> None:
                """Read what comes for ``seconds`` and until ``until()``, at most 10 s."""
                start = time.monotonic()
                while (time.monotonic() < start + seconds or not until()) and \
                        time.monotonic() < start + 10.0:
                    try:
                        data, address = peer.recvfrom(4096)
                    except TimeoutError:
                        continue
                    for message in decoder.parse_buffer(data) or []:
                        senders[message.get_srcComponent()] = address
                        if message.get_type() == "COMMAND_ACK":
                            acks.append(message.get_srcComponent())

            # Their first messages go out at once; no more come while their time stands still.
            pump(0.0, lambda: set(senders) == {154, 171})
            assert set(senders) == {154, 171}
            command = encoder.command_long_encode(1, 171, 1000, 0, -30, 0, NAN, NAN, 0, 0, 0)
            for address in senders.values():  # as a router forwards to every endpoint
                peer.sendto(command.pack(encoder), address)
            pump(0.5, lambda: 171 in acks)
            assert acks == [171]
            assert still(second) == pytest.approx((0.0, 30.0, 0.0), abs=0.6)
            assert still(first) == pytest.approx((0.0, 0.0, 0.0), abs=0.05)
        finally:
            for endpoint in endpoints:
                endpoint.close()
            peer.close()


class _HandingOver(MavlinkEndpoint):
    """An endpoint whose wait for the loop to carry a command out is the test's: it hands
    the command over and returns (as it does a streamed setpoint); ``carried_out`` then
    judges it as the endpoint would."""

    handed: Future[Any] | None = None

    def _wait(self, future: Future[Any]) -> bool:
        self.handed = future
        return True

    _sent = _wait

    def carried_out(self) -> bool:
        future, self.handed = self.handed, None
        assert future is not None and future.done(), "the loop did not take the command up"
        return super()._wait(future)


@pytest.mark.timeout(600)  # simulated time runs as fast as the machine lets it
def test_an_hour_of_rate_commands_in_simulated_time_does_not_drift() -> None:
    """A ground station re-sends a slow yaw rate every 0.5 s for an hour of simulated time
    (the loop at 4 Hz): the pan ends where the rate says, to within the tolerance.  Each
    command is handed in at its time, while simulated time stands still, and carried out
    before the next (this thread sends them all; no thread to start and wait for each)."""
    from firmware_sim import state
    from gimbalctl.gimbal import Gimbal
    from gimbalctl.orientation.targets import JointAngles

    base = default_config()
    name = f"soak{free_udp_port()}"
    config = replace(base, control=replace(base.control, rate_hz=4.0)).with_port(
        f"sim://{name}?state=none&clock=manual&timing=none")
    with Gimbal.open(config) as gimbal:
        clock = GatedClock(state.open_link(name).clock)
        gimbal.clock = clock
        # The servos' health read once a minute, not at every cycle of 4 Hz: reading it
        # takes no simulated time, so it cannot change where the pan goes, only the cost.
        controller = ServeController(gimbal, status_hz=1 / 60)
        controller.start()
        endpoint = _HandingOver(controller, MavlinkConfig(
            f"udpout:127.0.0.1:{free_udp_port()}"))  # messages are handed in directly
        encoder: Any = ML.MAVLink(None, srcSystem=255, srcComponent=190)
        decoder: Any = ML.MAVLink(None)
        try:
            moved = controller.move(lambda g: g.plan(JointAngles((-90.0, 0.0, 0.0),
                                                                 degrees=True)))
            t0 = clock.monotonic()
            clock.run_to(t0 + 10.0)
            moved.result()
            assert joints_deg(controller)[0] == pytest.approx(-90.0, abs=0.6)
            yaw_rate = R(-0.05)  # yaw left at 0.05°/s: pan turns +180° in the hour
            start = clock.monotonic()
            message = decoder.decode(bytearray(encoder.gimbal_manager_set_pitchyaw_encode(
                1, GIMBAL, 0, 0, NAN, NAN, NAN, yaw_rate).pack(encoder)))
            for k in range(7200):
                endpoint.handle(message)  # the command waits for the loop: now let it run
                clock.run_to(start + 0.5 * (k + 1))
                assert endpoint.carried_out()
            turned = clock.monotonic() - start
            clock.run_to(clock.monotonic() + 10.0)  # the last command lapses, brakes
            pan = joints_deg(controller)[0]
            # Where the rate says (the lapse adds at most RATE_LAPSE_S at the end).
            assert (-90.0 + 0.05 * turned - 0.5 < pan
                    < -90.0 + 0.05 * (turned + RATE_LAPSE_S) + 0.5)
            assert controller.fault is None
        finally:
            clock.release()
            endpoint.close()
            controller.close()


def test_failure_and_limit_flags_in_the_attitude_status(rig: Rig) -> None:
    from firmware_sim import state

    assert rig.peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, -179.9, NAN, NAN
                            ) == ML.MAV_RESULT_ACCEPTED
    assert settle(rig)[0] == pytest.approx(179.9, abs=0.6)
    rig.peer.drain()
    flags = rig.peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS").failure_flags
    assert flags == ML.GIMBAL_DEVICE_ERROR_FLAGS_AT_YAW_LIMIT
    tilt = state.open_link(bus_name(rig.controller.gimbal)).bus.servo(2)
    assert tilt is not None
    tilt.raise_hardware_error("overheating")
    pass_time(rig.controller, 0.5)  # the servos' health is read at the status rate
    rig.peer.drain()
    flags = rig.peer.receive("GIMBAL_DEVICE_ATTITUDE_STATUS").failure_flags
    assert flags & ML.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR


@pytest.mark.parametrize(("name", "shown"), [
    ("tripod head", b"tripod head"), ("x" * 32, b"x" * 32),
    ("a name well past the thirty-two bytes", b"ZYX, 3x XM430-W350")])
def test_the_model_name_is_the_configs_where_it_fits(name: str, shown: bytes) -> None:
    from gimbalctl.serve.mavlink import model_name

    assert model_name(replace(default_config(), name=name)) == shown


@pytest.mark.parametrize("params", [
    (ML.MAV_CMD_SET_MESSAGE_INTERVAL, NAN, 1e5),
    (ML.MAV_CMD_SET_MESSAGE_INTERVAL, ATTITUDE_STATUS := 285, math.inf),
    (ML.MAV_CMD_REQUEST_MESSAGE, math.inf),
    (ML.MAV_CMD_REQUEST_MESSAGE, -math.inf),
    (ML.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 300, 1, -1, -1),
    (ML.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -5, 1, -1, -1),
    (ML.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 1.5, 1, -1, -1),
    (ML.MAV_CMD_DO_SET_ROI_LOCATION, math.inf, 0, 0, 0, 47.0, 8.0, 500.0),
])
def test_a_malformed_command_is_denied_and_mavlink_keeps_running(
        rig: Rig, params: tuple[float, ...]) -> None:
    command, *values = params
    assert rig.peer.command(int(command), *values) == ML.MAV_RESULT_DENIED
    rig.peer.drain()
    assert rig.peer.receive("HEARTBEAT") is not None
    assert rig.peer.receive("GIMBAL_MANAGER_STATUS") is not None
    assert rig.peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, -45, NAN, NAN
                            ) == ML.MAV_RESULT_ACCEPTED
    assert settle(rig) == pytest.approx((45.0, 0.0, 0.0), abs=0.6)


def test_command_int_reads_a_location_in_its_frame() -> None:
    """DO_SET_ROI_LOCATION in COMMAND_INT: the altitude in its frame (relative to home, as
    MAVSDK sends it, or above sea level); terrain frames are denied (no elevation data)."""
    home = (47.0, 8.0, 500.0)
    east = math.degrees(100.0 * math.sqrt(2) / (frames.EARTH_RADIUS_M * math.cos(R(home[0]))))
    lat, lon = round(home[0] * 1e7), round((home[1] + east) * 1e7)
    with mavlink_rig(home=home) as rig:
        # 141 m east and 100 m below the gimbal: pan -90°, 35.3° down (atan(1/√2)).
        down = math.degrees(math.atan(1 / math.sqrt(2)))
        for frame, z in ((ML.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, -100.0),
                         (ML.MAV_FRAME_GLOBAL_RELATIVE_ALT, -100.0),
                         (ML.MAV_FRAME_GLOBAL_INT, 400.0)):
            rig.controller.move(lambda g: g.plan(frames.pitch_yaw(0.0, 0.0))).result()
            assert rig.peer.command_int(ML.MAV_CMD_DO_SET_ROI_LOCATION, frame, (0, 0, 0, 0),
                                        lat, lon, z) == ML.MAV_RESULT_ACCEPTED
            assert settle(rig) == pytest.approx((-90.0, down, 0.0), abs=0.6)
        for frame in (ML.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, ML.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                      ML.MAV_FRAME_LOCAL_NED):
            assert rig.peer.command_int(ML.MAV_CMD_DO_SET_ROI_LOCATION, frame, (0, 0, 0, 0),
                                        lat, lon, 50.0) == ML.MAV_RESULT_DENIED


def test_command_int_reads_a_command_without_location_unscaled(rig: Rig) -> None:
    """DO_GIMBAL_MANAGER_PITCHYAW's flags travel in x: read as they are (ArduPilot does),
    not divided by 1e7 as a latitude would be."""
    vehicle = frames.pitch_yaw(0.0, R(30))  # heading 30° east of north
    autopilot_state(rig.peer, vehicle)
    sync(rig)
    assert rig.peer.command_int(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, ML.MAV_FRAME_MISSION,
                                (0, 50, NAN, NAN), frames.YAW_IN_EARTH_FRAME, 0, 0
                                ) == ML.MAV_RESULT_ACCEPTED
    assert settle(rig) == pytest.approx((-20.0, 0.0, 0.0), abs=0.6)
