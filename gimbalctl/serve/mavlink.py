"""MAVLink Gimbal Protocol v2 with pymavlink: the serve as gimbal device and gimbal manager.

Always MAVLink 2 (the gimbal messages have ids above 255), whatever the
environment says.  One thread reads messages and acts on them: the
informations on MAV_CMD_REQUEST_MESSAGE, a COMMAND_ACK for every command
addressed to it.  Another sends the streams, each when it is due on the
Gimbal's clock (real time, or a simulator's stepped time under test): HEARTBEAT
at 1 Hz (MAV_TYPE_GIMBAL), GIMBAL_DEVICE_ATTITUDE_STATUS and
GIMBAL_MANAGER_STATUS at the status rate (MAV_CMD_SET_MESSAGE_INTERVAL changes
it), so they keep their rate while a command waits for the control loop.
A rate alone turns on while its sender's HEARTBEAT comes, and lapses
RATE_LAPSE_S after the last rate or heartbeat from it.
Any controller is obeyed until one takes primary control with
MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE; then only the primary and secondary ones.
Setpoints that are NaN throughout, zero quaternions and messages for another
component move nothing.  Frames: see :mod:`gimbalctl.serve.frames`.

AUTOPILOT_STATE_FOR_GIMBAL_DEVICE from the autopilot (the config's ``autopilot``
system and component, no other) with a good attitude estimate (ESTIMATOR_ATTITUDE) is
the base's attitude feed: stamped at its arrival less its declared delay, turning at
the body rates of the autopilot's ATTITUDE or ATTITUDE_QUATERNION when they come
(else at the turning between its samples, the vertical from its yaw rate when given).
"""

from __future__ import annotations

import logging
import math
import os
import threading
from collections.abc import Callable
from concurrent.futures import Future
from functools import partial
from typing import Any, ClassVar

from gimbalctl import __version__
from gimbalctl.config.rig import GimbalConfig, MavlinkConfig
from gimbalctl.errors import BusError, GimbalError, MoveTimeoutError
from gimbalctl.gimbal import Gimbal
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.motion.tracking import Vector, turning
from gimbalctl.motion.trajectory import Plan
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.targets import HOME, JointAngles, LookAt, Rate, Target
from gimbalctl.serve import frames
from gimbalctl.serve.controller import LoopControl

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported: its v1 dialect has no gimbals
from pymavlink import mavutil

log = logging.getLogger(__name__)
mavutil.set_dialect("common")
ML: Any = mavutil.mavlink

HEARTBEAT, MANAGER_INFORMATION, MANAGER_STATUS = 0, 280, 281
DEVICE_INFORMATION, ATTITUDE_STATUS = 283, 285
STREAMS = (HEARTBEAT, MANAGER_STATUS, ATTITUDE_STATUS)
MAX_STREAM_HZ = 50.0
# A rate alone turns on (common.xml) until RATE_LAPSE_S after the last word from its
# sender, a rate or a HEARTBEAT (ArduPilot zeroes a rate after 3 s without an update): a
# lost client cannot leave the gimbal turning, a live one need not repeat itself.
RATE_LAPSE_S = 3.0
_RECEIVE_S = 0.05  # the longest wait for a message: how soon a close is noticed
_BATCH = 500  # the most messages read before they are acted on
# Streams of which only the newest matters: setpoints (each of the vehicle's attitudes
# counts: its turning is read off them).
_SUPERSEDED = ("GIMBAL_DEVICE_SET_ATTITUDE", "GIMBAL_MANAGER_SET_ATTITUDE",
               "GIMBAL_MANAGER_SET_PITCHYAW")
_MAX_DELAY_S = 1.0  # an attitude declared older than this is no attitude to steer by
_IDLE_S = 1.0  # how long the streams sleep with every one of them off (a change wakes them)

# Capabilities: retract, neutral, every axis following the vehicle, earth-frame yaw
# (with the autopilot's heading), pointing at a location.  Never SUPPORTS_INFINITE_YAW
# (2048): every joint has limits, and a yaw rate stops at the pan's.
CAP_FLAGS = (1 | 2 | 4 | 8 | 32 | 64 | 256 | 512 | 1024 | 4096 | 131072)
ROLL_CAPS = 4 | 8  # HAS_ROLL_AXIS, HAS_ROLL_FOLLOW: not a pan-tilt head's
# Failure flags from the servos' hardware errors.
_FAILURES = {"overheating": 32, "input voltage": 16, "overload": 32, "overcurrent": 32,
             "electrical shock": 16, "encoder": 8}  # MOTOR 32, POWER 16, ENCODER 8
_AT_LIMIT = {"x": 1, "y": 2, "z": 4}
_COMMS, _SOFTWARE = 128, 64
_LIMIT_MARGIN = math.radians(0.5)
_LOCATION_COMMANDS = (195,)  # MAV_CMD_DO_SET_ROI_LOCATION: x, y, z are a location
_ABOVE_SEA_LEVEL = (0, 5)  # MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT
_ABOVE_HOME = (3, 6)  # MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


MODEL_NAME_BYTES = 32  # GIMBAL_DEVICE_INFORMATION.model_name is char[32]


def model_name(config: GimbalConfig) -> bytes:
    """The rig's name as MAVLink's 32 bytes carry it: the config's name where it fits; else
    what it is built of (the axis order and the servo models, "ZYX, 3x XM430-W350"), not a
    name cut off mid-word."""
    name = config.name.encode()
    if len(name) <= MODEL_NAME_BYTES:
        return name
    models = sorted({axis.servo.model for axis in config.axes})
    built = ", ".join([config.sequence, *(
        f"{sum(a.servo.model == m for a in config.axes)}x {m}" for m in models)])
    return built.encode()[:MODEL_NAME_BYTES]


def cap_flags(model: GimbalModel) -> int:
    """What the gimbal can do (CAP_FLAGS), less the roll on a pan-tilt head."""
    return CAP_FLAGS & ~ROLL_CAPS if model.two_axis else CAP_FLAGS


def _version(text: str) -> int:
    """``1.2.3`` packed as MAVLink wants firmware versions: Dev<<24|Patch<<16|Minor<<8|Major."""
    parts = [int(p) if p.isdigit() else 0 for p in text.split(".")[:3]] + [0, 0, 0]
    return parts[2] << 16 | parts[1] << 8 | parts[0]


def _valid(value: float) -> bool:
    return math.isfinite(value)


def connect(connection: str, system: int, component: int) -> Any:
    """A pymavlink connection speaking MAVLink 2 as ``system``/``component``."""
    return mavutil.mavlink_connection(connection, source_system=system,
                                      source_component=component, autoreconnect=True)


class MavlinkEndpoint:
    """Gimbal Protocol v2 on one pymavlink connection, for one controller."""

    def __init__(self, controller: LoopControl, settings: MavlinkConfig) -> None:
        assert settings.connection is not None
        self.controller = controller
        self.settings = settings
        self.system_id = settings.system_id
        self.component_id = settings.component_id
        self.link = connect(settings.connection, settings.system_id, settings.component_id)
        self.mav: Any = self.link.mav
        self._sending = threading.Lock()  # one frame at a time: the streams' and the replies'
        send = self.mav.send

        def send_one(*args: Any, **kwargs: Any) -> Any:
            with self._sending:
                return send(*args, **kwargs)
        self.mav.send = send_one
        self.clock = controller.clock
        self._t0 = self.clock.monotonic()
        default = 1.0 / settings.status_hz
        self._default = {HEARTBEAT: 1.0, MANAGER_STATUS: default, ATTITUDE_STATUS: default}
        self._interval: dict[int, float | None] = dict(self._default)
        self._due = dict.fromkeys(STREAMS, self._t0)
        self._schedule = threading.Lock()  # the intervals and due times
        self._rescheduled = threading.Event()  # an interval changed (or closing): look again
        self.primary = (0, 0)
        self.secondary = (0, 0)
        self.heading = 0.0
        self._heading_known = False
        self._flags = frames.YAW_IN_VEHICLE_FRAME
        self._rate: tuple[tuple[int, int], tuple[float, float, float]] | None = None
        self._autopilot = settings.autopilot_ids
        self._mount = frames.mount(settings.mount_deg)
        self._stale_after = controller.config.stabilise.stale_after_s
        self._last_base: tuple[Quaternion, float] | None = None  # its last sample, stamp
        self._body_rates: tuple[Vector, float] | None = None  # from ATTITUDE: FLU, arrival
        self._yaw = "follow"  # the stabilised yaw the setpoints last asked for
        self._ignored: set[str] = set()  # why autopilot states were ignored, said once
        self._closing = threading.Event()
        self._threads = (
            threading.Thread(target=self._receive, name="gimbalctl-serve-mavlink", daemon=True),
            threading.Thread(target=self._stream, name="gimbalctl-serve-mavlink-streams",
                             daemon=True))
        self._limits = frames.limits(controller.config.axes)

    def describe(self) -> str:
        """Where and as whom it speaks, for the serve's ready line."""
        return (f"mavlink {self.settings.connection} as system {self.system_id} "
                f"component {self.component_id}")

    def start(self) -> None:
        """Start the threads that read and stream."""
        for thread in self._threads:
            thread.start()

    def close(self) -> None:
        """Stop the threads and close the connection (idempotent)."""
        self._closing.set()
        self._rescheduled.set()
        for thread in self._threads:
            if thread.is_alive():
                thread.join()
        self.link.close()

    # -- the threads ------------------------------------------------------------------

    def _receive(self) -> None:
        """Read messages and act on them until closed: all that have arrived at once, of
        which a streamed setpoint a newer one of the same kind from the same sender
        replaces is passed over (it would be replaced before the loop took it up)."""
        while not self._closing.is_set():
            try:
                batch = [self.link.recv_match(blocking=True, timeout=_RECEIVE_S)]
                while batch[-1] is not None and len(batch) < _BATCH:
                    batch.append(self.link.recv_match(blocking=False))
            except OSError as exc:  # a peer that went away: keep listening
                log.debug("mavlink receive: %s", exc)
                continue
            for message in _newest_setpoints([m for m in batch if m is not None]):
                self.handle(message)

    def _stream(self) -> None:
        """Send each stream when it is due on the clock, and sleep until the next is; a
        late one is sent once, not caught up in a burst."""
        clock = self.clock
        while not self._closing.is_set():
            self._rescheduled.clear()
            now = clock.monotonic()
            with self._schedule:
                due = [m for m in STREAMS
                       if self._interval[m] is not None and now >= self._due[m]]
                for message_id in due:
                    interval = self._interval[message_id]
                    assert interval is not None
                    self._due[message_id] = max(self._due[message_id] + interval, now)
                upcoming = min((self._due[m] for m in STREAMS if self._interval[m] is not None),
                               default=now + _IDLE_S)
            for message_id in due:
                self._send(message_id)
            clock.wait(self._rescheduled, upcoming - clock.monotonic())

    def handle(self, message: Any) -> None:
        """Act on one received message (what is not for this gimbal is ignored)."""
        kind = message.get_type()
        source = (message.get_srcSystem(), message.get_srcComponent())
        if source == (self.system_id, self.component_id) or kind == "BAD_DATA":
            return
        handler = self._HANDLERS.get(kind)
        if handler is not None and self._for_me(message):
            try:
                handler(self, message, source)
            except OSError as exc:
                log.debug("mavlink send: %s", exc)
            except Exception as exc:  # a field no handler foresaw: MAVLink keeps running
                log.warning("mavlink %s from %s ignored: %s", kind, source, exc)

    def _for_me(self, message: Any) -> bool:
        target_system = getattr(message, "target_system", 0)
        target_component = getattr(message, "target_component", 0)
        device = getattr(message, "gimbal_device_id", 0)
        return (target_system in (0, self.system_id) and
                target_component in (0, self.component_id) and
                device in (0, self.component_id))

    def _in_control(self, source: tuple[int, int]) -> bool:
        return self.primary == (0, 0) or source in (self.primary, self.secondary)

    # -- sending ----------------------------------------------------------------------

    def _ms(self) -> int:
        return int((self.clock.monotonic() - self._t0) * 1000) & 0xFFFFFFFF

    def _send(self, message_id: int) -> None:
        try:
            self._SENDERS[message_id](self)
        except OSError as exc:  # nobody listening yet (udpout, tcp): try again next time
            log.debug("mavlink send: %s", exc)
        except Exception as exc:  # never the end of the streams (the heartbeat among them)
            log.warning("mavlink message %d not sent: %s", message_id, exc)

    def _heartbeat(self) -> None:
        state = ML.MAV_STATE_CRITICAL if self.controller.fault else ML.MAV_STATE_ACTIVE
        self.mav.heartbeat_send(ML.MAV_TYPE_GIMBAL, ML.MAV_AUTOPILOT_INVALID, 0, 0, state)

    def attitude(self) -> Quaternion:
        """The camera's attitude in MAVLink's vehicle frame (the earth's turned to the
        heading, with a fresh attitude feed; else the base's), from the last cycle."""
        ctl = self.controller
        pose = ctl.pose
        return frames.in_vehicle_frame(ctl.model.camera(pose.joints), pose.base)

    def _failure_flags(self) -> int:
        ctl = self.controller
        flags = _COMMS if ctl.fault else 0
        for servo in ctl.status().servos:
            for error in servo.hardware_errors:
                flags |= _FAILURES.get(error, _SOFTWARE)
        driven = ctl.model.driven  # (a head's free roll has no limit to be at)
        for axis, joint, angle in zip(ctl.config.axes, ctl.model.joints[:driven],
                                      ctl.pose.joints[:driven], strict=True):
            if angle <= joint.min_rad + _LIMIT_MARGIN or angle >= joint.max_rad - _LIMIT_MARGIN:
                flags |= _AT_LIMIT[axis.axis]
        return flags

    def _attitude_status(self) -> None:
        ctl = self.controller
        pose = ctl.pose
        camera = ctl.model.camera(pose.joints)  # the roll it has (a head's target's: not)
        q = frames.in_vehicle_frame(camera, pose.base)
        ahead = ctl.model.camera(frames.step_ahead(pose.joints, pose.velocity))
        (wx, wy, wz), yaw_rate = frames.camera_rates(camera, ahead, pose.base, pose.base_rate)
        if pose.base is not None:
            delta_yaw = frames.heading_of(frames.relabel(pose.base))
        else:
            delta_yaw = self.heading if self._heading_known else math.nan
        self.mav.gimbal_device_attitude_status_send(
            0, 0, self._ms(), self._flags | self._locks(pose.stabilise), list(q.as_wxyz()),
            wx, wy, wz, self._failure_flags(), delta_yaw=delta_yaw,
            delta_yaw_velocity=yaw_rate, gimbal_device_id=0)

    def _locks(self, stabilise: str) -> int:
        """The lock flags the stabiliser holds to while it does (never the roll on a
        pan-tilt head: it cannot level the image)."""
        if stabilise != "on":
            return 0
        config = self.controller.config.stabilise
        rolls = config.roll == "lock" and not self.controller.model.two_axis
        return ((frames.ROLL_LOCK if rolls else 0)
                | (frames.PITCH_LOCK if config.pitch == "lock" else 0)
                | (frames.YAW_LOCK if self._yaw == "lock" else 0))

    def _stabilising(self) -> bool:
        """Whether setpoints go to the stabiliser's frame (it turns them to the heading,
        and holds them in the earth frame while its feed is fresh): unless switched off."""
        return self.controller.pose.stabilise != "off"

    def _manager_status(self) -> None:
        self.mav.gimbal_manager_status_send(self._ms(), self._flags, self.component_id,
                                            *self.primary, *self.secondary)

    def _device_information(self) -> None:
        lim, caps = self._limits, cap_flags(self.controller.model)
        self.mav.gimbal_device_information_send(
            self._ms(), b"gimbalctl", model_name(self.controller.config), b"",
            _version(__version__), 0, 0, caps & 0xFFFF, 0,
            lim["roll_min"], lim["roll_max"], lim["pitch_min"], lim["pitch_max"],
            lim["yaw_min"], lim["yaw_max"], gimbal_device_id=0, cap_flags2=caps)

    def _manager_information(self) -> None:
        lim = self._limits
        self.mav.gimbal_manager_information_send(
            self._ms(), cap_flags(self.controller.model), self.component_id,
            lim["roll_min"], lim["roll_max"], lim["pitch_min"], lim["pitch_max"],
            lim["yaw_min"], lim["yaw_max"])

    _SENDERS: ClassVar[dict[int, Callable[[MavlinkEndpoint], None]]] = {
        HEARTBEAT: _heartbeat, ATTITUDE_STATUS: _attitude_status,
        MANAGER_STATUS: _manager_status, DEVICE_INFORMATION: _device_information,
        MANAGER_INFORMATION: _manager_information}

    # -- acting -------------------------------------------------------------------------

    def _wait(self, future: Future[Any]) -> bool:
        """Whether the controller carried out a command (failures are logged, not raised)."""
        try:
            future.result()
        except (BusError, MoveTimeoutError) as exc:
            log.warning("mavlink setpoint: %s", exc)
            return False
        except (GimbalError, ValueError) as exc:  # out of reach: nothing moved
            log.info("mavlink setpoint refused: %s", exc)
            return False
        return True

    def _sent(self, future: Future[Any]) -> bool:
        """A streamed setpoint handed to the loop, not waited for: the next message is
        read at once (a newer setpoint replaces it if the loop has not taken it up yet),
        and how it went is logged when it is known."""
        def outcome(done: Future[Any]) -> None:
            if (exc := done.exception()) is not None:
                log.info("mavlink setpoint not followed: %s", exc)
        future.add_done_callback(outcome)
        return True

    def _aim(self, target: Quaternion | JointAngles | LookAt, flags: int, *, once: bool,
             angular_velocity: tuple[float, float, float] | None = None,
             yaw: str | None = None) -> bool:
        """Head for ``target``: a move for a one-off command (``once``), else a setpoint
        to track (streamed setpoints lapse unless renewed); ``yaw``: its yaw's frame while
        stabilising ("follow" the heading, "lock" to north; None: not stabilising).  The
        lock flags it asked for are the status's, but a roll lock on a pan-tilt head."""
        locks = frames.PITCH_LOCK | frames.YAW_LOCK
        if not self.controller.model.two_axis:
            locks |= frames.ROLL_LOCK
        self._flags = frames.YAW_IN_VEHICLE_FRAME | (flags & locks)
        self._rate = None
        if yaw is not None:
            self._yaw = yaw
        if once:
            return self._wait(self.controller.move(partial(_plan_with_yaw, target=target,
                                                           yaw=yaw)))
        return self._sent(self.controller.follow(target, angular_velocity, yaw=yaw))

    def _attitude_setpoint(self, flags: int, q: list[float],
                           rates: tuple[float, float, float], source: tuple[int, int], *,
                           once: bool = False) -> bool:
        """An attitude and/or angular velocity setpoint (284, 282); False: nothing moved."""
        if flags & frames.RETRACT:
            self._flags = frames.RETRACT
            return self._wait(self.controller.command(_retract, holds=False))
        if flags & frames.NEUTRAL:
            moved = self._aim(HOME, 0, once=once)  # every joint at zero, on any rig
            self._flags = frames.NEUTRAL
            return moved
        target = frames.setpoint(q)
        spin = frames.rates_to_base(*(r if _valid(r) else 0.0 for r in rates)) \
            if any(_valid(r) for r in rates) else None
        if target is not None:
            earth = frames.yaw_in_earth_frame(flags)
            if self._stabilising():
                return self._aim(frames.relabel(target), flags, once=once,
                                 angular_velocity=spin, yaw="lock" if earth else "follow")
            base = frames.to_base(target, earth=earth, heading=self.heading)
            return self._aim(base, flags, once=once, angular_velocity=spin)
        if spin is not None:
            self._rate = (source, spin)
            rate = self.controller.command(
                partial(Gimbal.follow, target=Rate(spin, "base", RATE_LAPSE_S)),
                kind="setpoint")
            return self._wait(rate) if once else self._sent(rate)
        return False

    def _pitch_yaw(self, flags: int, pitch: float, yaw: float, pitch_rate: float,
                   yaw_rate: float, source: tuple[int, int], *, once: bool) -> bool:
        """Pitch and/or yaw (rad) or their rates (rad/s); a NaN angle keeps where it is."""
        if _valid(pitch) or _valid(yaw):
            now_pitch, now_yaw = frames.pitch_yaw_of(self.attitude())
            earth, stabilising = frames.yaw_in_earth_frame(flags), self._stabilising()
            if earth and _valid(yaw) and not stabilising:
                yaw -= self.heading  # into the base's frame, the base taken as level
            if earth and not _valid(yaw) and stabilising:
                now_yaw += self.heading  # where it looks, from north
            target = frames.pitch_yaw(pitch if _valid(pitch) else now_pitch,
                                      yaw if _valid(yaw) else now_yaw)
            mode = ("lock" if earth else "follow") if stabilising else None
            return self._aim(frames.to_base(target, earth=False, heading=0.0), flags,
                             once=once, yaw=mode)
        if _valid(pitch_rate) or _valid(yaw_rate):
            _, now_yaw = frames.pitch_yaw_of(self.attitude())
            return self._attitude_setpoint(0, [math.nan] * 4, frames.pitch_yaw_rates(
                pitch_rate if _valid(pitch_rate) else 0.0,
                yaw_rate if _valid(yaw_rate) else 0.0, now_yaw), source, once=once)
        return False

    def _on_device_set_attitude(self, m: Any, source: tuple[int, int]) -> None:
        if self._in_control(source):
            self._attitude_setpoint(m.flags, list(m.q), (m.angular_velocity_x,
                                                         m.angular_velocity_y,
                                                         m.angular_velocity_z), source)

    def _on_manager_set_attitude(self, m: Any, source: tuple[int, int]) -> None:
        self._on_device_set_attitude(m, source)

    def _on_set_pitchyaw(self, m: Any, source: tuple[int, int]) -> None:
        if self._in_control(source):
            self._pitch_yaw(m.flags, m.pitch, m.yaw, m.pitch_rate, m.yaw_rate, source,
                            once=False)

    def _on_heartbeat(self, m: Any, source: tuple[int, int]) -> None:
        """The sender of the running rate is still there: the rate turns on."""
        if self._rate is not None and self._rate[0] == source:
            spin = self._rate[1]
            self.controller.submit(
                partial(Gimbal.follow, target=Rate(spin, "base", RATE_LAPSE_S, renewal=True)))

    def _on_autopilot_state(self, m: Any, source: tuple[int, int]) -> None:
        """The vehicle's attitude: the base's attitude feed (see the module)."""
        vehicle = frames.setpoint(list(m.q))
        if source != self._autopilot:
            return self._ignore(f"from {source[0]}/{source[1]}, not the autopilot "
                                f"{self._autopilot[0]}/{self._autopilot[1]} (mavlink.autopilot)")
        if vehicle is None or not m.estimator_status & frames.ESTIMATOR_ATTITUDE:
            return self._ignore("its attitude is not valid (estimator_status, or NaN)")
        now = self.clock.monotonic()
        stamp = now - min(m.q_estimated_delay_us / 1e6, _MAX_DELAY_S)
        self.heading = frames.heading_of(vehicle)
        self._heading_known = True
        base = frames.base_of(vehicle, self._mount)
        rate = self._base_rate(vehicle, base, m, now, stamp)
        self._last_base = (base, stamp)
        self.controller.base(base, rate, stamp).add_done_callback(_said_if_failed)
        return None

    def _base_rate(self, vehicle: Quaternion, base: Quaternion, m: Any, now: float,
                   stamp: float) -> Vector | None:
        """The base's angular velocity (earth frame): the autopilot's body rates if they
        are fresh; else the turning since the last sample, its vertical from the yaw rate
        given (NaN or 0: unknown); else None (the loop differences the samples)."""
        body = self._body_rates
        if body is not None and now - body[1] <= self._stale_after:
            return frames.relabel(vehicle).rotate(body[0])
        yaw_rate = getattr(m, "angular_velocity_z", math.nan)
        if not (_valid(yaw_rate) and yaw_rate != 0.0):
            yaw_rate = m.feed_forward_angular_velocity_z
        last = self._last_base
        if not _valid(yaw_rate) or last is None or not 0.0 < stamp - last[1] <= self._stale_after:
            return None
        x, y, _ = turning(last[0], base, stamp - last[1])
        return x, y, -yaw_rate

    def _on_attitude(self, m: Any, source: tuple[int, int]) -> None:
        """ATTITUDE or ATTITUDE_QUATERNION from the autopilot: its body rates."""
        if source == self._autopilot and all(
                _valid(v) for v in (m.rollspeed, m.pitchspeed, m.yawspeed)):
            self._body_rates = (frames.rates_to_base(m.rollspeed, m.pitchspeed, m.yawspeed),
                                self.clock.monotonic())

    def _ignore(self, why: str) -> None:
        """An autopilot state not taken: said once for each reason."""
        if why not in self._ignored:
            self._ignored.add(why)
            log.warning("mavlink AUTOPILOT_STATE_FOR_GIMBAL_DEVICE ignored: %s", why)

    def _on_command_long(self, m: Any, source: tuple[int, int]) -> None:
        params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._command(m.command, params, source)

    def _on_command_int(self, m: Any, source: tuple[int, int]) -> None:
        """COMMAND_INT as the definitions read it: x and y are a location (degrees × 1e7)
        and z an altitude in ``frame`` only for a command with a location; for any other
        command they are its fifth to seventh parameters as they are."""
        if m.command not in _LOCATION_COMMANDS:
            self._command(m.command, (m.param1, m.param2, m.param3, m.param4, float(m.x),
                                      float(m.y), m.z), source)
            return
        altitude = self._altitude(m.frame, m.z)
        if altitude is None:  # terrain frames: no elevation data here
            self.mav.command_ack_send(m.command, ML.MAV_RESULT_DENIED, 0, 0, *source)
            return
        self._command(m.command, (m.param1, m.param2, m.param3, m.param4, m.x / 1e7,
                                  m.y / 1e7, altitude), source)

    def _altitude(self, frame: int, z: float) -> float | None:
        """The altitude above mean sea level of ``z`` in a global ``frame`` (relative-alt
        frames count from home); None for terrain and non-global frames."""
        if frame in _ABOVE_SEA_LEVEL:
            return z
        if frame in _ABOVE_HOME:
            home = self.settings.home
            return None if home is None else home[2] + z
        return None

    def _command(self, command: int, p: tuple[float, ...], source: tuple[int, int]) -> None:
        handler = self._COMMANDS.get(command)
        try:
            result = ML.MAV_RESULT_UNSUPPORTED if handler is None else handler(self, p, source)
        except (ValueError, OverflowError) as exc:  # NaN, ±Inf or out of range: nothing done
            log.info("mavlink command %d denied: %s", command, exc)
            result = ML.MAV_RESULT_DENIED
        self.mav.command_ack_send(command, result, 0, 0, *source)
        if command == ML.MAV_CMD_REQUEST_MESSAGE and result == ML.MAV_RESULT_ACCEPTED:
            self._send(int(p[0]))

    def _request_message(self, p: tuple[float, ...], source: tuple[int, int]) -> int:
        if int(p[0]) in self._SENDERS:
            return int(ML.MAV_RESULT_ACCEPTED)
        return int(ML.MAV_RESULT_UNSUPPORTED)

    def _set_interval(self, p: tuple[float, ...], source: tuple[int, int]) -> int:
        message_id, micros = int(p[0]), p[1]
        if message_id not in STREAMS or not _valid(micros):
            return int(ML.MAV_RESULT_UNSUPPORTED if message_id not in STREAMS
                       else ML.MAV_RESULT_DENIED)
        with self._schedule:
            if micros < 0:
                self._interval[message_id] = None
            else:
                self._interval[message_id] = (self._default[message_id] if micros == 0 else
                                              max(micros / 1e6, 1.0 / MAX_STREAM_HZ))
                self._due[message_id] = self.clock.monotonic()
        self._rescheduled.set()
        return int(ML.MAV_RESULT_ACCEPTED)

    def _manager_pitchyaw(self, p: tuple[float, ...], source: tuple[int, int]) -> int:
        if not self._device(p[6]):
            return int(ML.MAV_RESULT_DENIED)
        if not self._in_control(source):
            return int(ML.MAV_RESULT_DENIED)
        pitch, yaw, pitch_rate, yaw_rate = (math.radians(v) for v in p[:4])
        moved = self._pitch_yaw(int(p[4]) if _valid(p[4]) else 0, pitch, yaw, pitch_rate,
                                yaw_rate, source, once=True)
        return int(ML.MAV_RESULT_ACCEPTED if moved else ML.MAV_RESULT_DENIED)

    def _configure(self, p: tuple[float, ...], source: tuple[int, int]) -> int:
        if not self._device(p[6]):
            return int(ML.MAV_RESULT_DENIED)
        self.primary = _control(self.primary, p[0], p[1], source)
        self.secondary = _control(self.secondary, p[2], p[3], source)
        self._send(MANAGER_STATUS)
        return int(ML.MAV_RESULT_ACCEPTED)

    def _roi_location(self, p: tuple[float, ...], source: tuple[int, int]) -> int:
        home = self.settings.home
        if home is None or not self._device(p[0]) or not self._in_control(source) or not all(
                _valid(v) for v in p[4:7]):
            return int(ML.MAV_RESULT_DENIED)
        direction = frames.roi_direction(home, (p[4], p[5], p[6]), self.heading)
        if not any(direction):
            return int(ML.MAV_RESULT_DENIED)
        # A move to the point, resolved as any look-at is (on a head: pointed, no residual).
        moved = self._aim(LookAt(direction), 0, once=True)
        return int(ML.MAV_RESULT_ACCEPTED if moved else ML.MAV_RESULT_FAILED)

    def _roi_none(self, p: tuple[float, ...], source: tuple[int, int]) -> int:
        if not self._device(p[0]) or not self._in_control(source):
            return int(ML.MAV_RESULT_DENIED)
        moved = self._attitude_setpoint(frames.NEUTRAL, [math.nan] * 4, (math.nan,) * 3,
                                        source, once=True)
        return int(ML.MAV_RESULT_ACCEPTED if moved else ML.MAV_RESULT_FAILED)

    def _device(self, value: float) -> bool:
        """Whether a command's gimbal device id (0: all) means this gimbal."""
        return not _valid(value) or int(value) in (0, self.component_id)

    _HANDLERS: ClassVar[dict[str, Callable[[MavlinkEndpoint, Any, tuple[int, int]], None]]] = {
        "GIMBAL_DEVICE_SET_ATTITUDE": _on_device_set_attitude,
        "GIMBAL_MANAGER_SET_ATTITUDE": _on_manager_set_attitude,
        "GIMBAL_MANAGER_SET_PITCHYAW": _on_set_pitchyaw,
        "AUTOPILOT_STATE_FOR_GIMBAL_DEVICE": _on_autopilot_state,
        "ATTITUDE": _on_attitude,
        "ATTITUDE_QUATERNION": _on_attitude,
        "HEARTBEAT": _on_heartbeat,
        "COMMAND_LONG": _on_command_long,
        "COMMAND_INT": _on_command_int,
    }
    _COMMANDS: ClassVar[dict[int, Callable[
        [MavlinkEndpoint, tuple[float, ...], tuple[int, int]], int]]] = {
        512: _request_message,  # MAV_CMD_REQUEST_MESSAGE
        511: _set_interval,  # MAV_CMD_SET_MESSAGE_INTERVAL
        1000: _manager_pitchyaw,  # MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
        1001: _configure,  # MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE
        195: _roi_location,  # MAV_CMD_DO_SET_ROI_LOCATION
        197: _roi_none,  # MAV_CMD_DO_SET_ROI_NONE
    }


def _newest_setpoints(batch: list[Any]) -> list[Any]:
    """``batch`` in order, less each streamed message that a later one of the same kind
    from the same sender supersedes."""
    seen: set[tuple[str, int, int]] = set()
    kept = []
    for message in reversed(batch):
        kind = message.get_type()
        if kind in _SUPERSEDED:
            key = (kind, message.get_srcSystem(), message.get_srcComponent())
            if key in seen:
                continue
            seen.add(key)
        kept.append(message)
    kept.reverse()
    return kept


def _said_if_failed(done: Future[Any]) -> None:
    if (exc := done.exception()) is not None:
        log.info("mavlink attitude of the base not taken: %s", exc)


def _plan_with_yaw(gimbal: Gimbal, target: Target, yaw: str | None) -> Plan:
    """The move to ``target``, its yaw in the stabiliser's frame ``yaw`` (None: as it is)."""
    if yaw is not None:
        gimbal.stabilise(yaw=yaw)
    return gimbal.plan(target)


def _retract(gimbal: Gimbal) -> None:
    """RETRACT: a controlled stop, then torque off (no stabilisation) until the next setpoint."""
    gimbal.stop()
    gimbal.torque(False)


def _control(now: tuple[int, int], sysid: float, compid: float,
             sender: tuple[int, int]) -> tuple[int, int]:
    """Who is in control after a CONFIGURE: -1 unchanged, -2 the sender, -3 release if it
    is the sender, else the ids given (0: nobody); ValueError for ids that are not MAVLink
    ids (0 to 255)."""
    if not (_valid(sysid) and _valid(compid)) or sysid == -1:
        return now
    if sysid == -2:
        return sender
    if sysid == -3:
        return (0, 0) if now == sender else now
    if not (sysid == int(sysid) and compid == int(compid)
            and 0 <= sysid <= 255 and 0 <= compid <= 255):
        raise ValueError(f"control by {sysid:g}/{compid:g}: not MAVLink ids (0 to 255)")
    return int(sysid), int(compid)
