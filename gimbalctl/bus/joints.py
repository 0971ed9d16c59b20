"""JointBus: the gimbal's three joints in radians, over a ServoBus.

Above this module nothing knows ticks, addresses or SDK codes.  A joint angle maps to servo
ticks by the axis config (``zero_ticks``, ``direction``, the model's degrees per tick) plus
a whole number of turns found at start-up, so a multi-turn servo resting at -30° reads -30°
and not 330°.  No goal outside a joint's limits is ever sent.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from types import TracebackType
from typing import NamedTuple

from gimbalctl.config.rig import AxisConfig, GimbalConfig
from gimbalctl.errors import ConfigError, ServoFaultError
from gimbalctl.mechanism import limits
from gimbalctl.mechanism.kinematics import Joints

from .base import ServoBus, SyncWrite, open_bus
from .port import sim_bus_config
from .stats import BusStats

EXTENDED_POSITION_MODE = 4  # X-series Operating_Mode (e-Manual control_table_mx_opmode_2.md)


_DEG = 180.0 / math.pi  # math.degrees and math.radians as products: the same rounding
_RAD = math.pi / 180.0


class _Conversion(NamedTuple):
    """One axis's joint-angle <-> tick constants, worked out once for the control loop."""

    name: str
    servo_id: int
    low: float  # rad, the joint limits
    high: float
    zero: int  # zero_ticks minus the whole turns found at start-up
    direction: int
    deg_per_tick: float
    tick_min: int | None  # the clamp of a single-turn servo; None on a multi-turn axis
    tick_max: int

    @classmethod
    def of(cls, axis: AxisConfig, offset: int) -> _Conversion:
        model = axis.servo.servo_model
        low, high = limits.axis_limits(axis)
        return cls(axis.name, axis.servo.id, low, high, axis.zero_ticks - offset,
                   axis.direction, model.deg_per_tick,
                   None if axis.needs_multi_turn else model.tick_min, model.tick_max)

    def ticks(self, angle: float) -> int:
        """The goal in ticks for joint angle ``angle`` (rad); UnreachableError past a limit."""
        if not self.low - limits.LIMIT_SLACK_RAD <= angle <= self.high + limits.LIMIT_SLACK_RAD:
            raise limits.limit_error(self.name, angle, self.low, self.high)
        ticks = round(self.zero + self.direction * (angle * _DEG) / self.deg_per_tick)
        if self.tick_min is not None:
            # A range of a whole turn ends one tick past the servo's last: the same pose.
            ticks = min(max(ticks, self.tick_min), self.tick_max)
        return ticks

    def angle(self, ticks: int) -> float:
        """The joint angle (rad) at servo position ``ticks``."""
        return (ticks - self.zero) * self.direction * self.deg_per_tick * _RAD


class ServoStatus(NamedTuple):
    """One axis servo's state, in SI units and joint sign."""

    axis: str
    servo_id: int
    model: str
    position_rad: float
    velocity_rad_s: float
    temperature_c: float
    voltage_v: float
    load_pct: float
    moving: bool
    torque_on: bool
    hardware_errors: tuple[str, ...]


def _turn_offset(axis: AxisConfig, ticks: int) -> int:
    """The whole turns (in ticks) to add to ``ticks`` to land in the joint's range.

    The reading itself is kept when it lies in range; otherwise the copy nearest the range.
    """
    per_turn = round(axis.servo.servo_model.ticks_per_rev)
    lo, hi = sorted((axis.ticks(axis.min_deg), axis.ticks(axis.max_deg)))
    if lo <= ticks <= hi:
        return 0

    def distance(turns: int) -> float:
        t = ticks + turns * per_turn
        return max(lo - t, t - hi, 0.0)
    near = round(((lo + hi) / 2 - ticks) / per_turn)
    return per_turn * min((near - 1, near, near + 1), key=lambda n: (distance(n), abs(n)))


class JointBus:
    """The axes of a gimbal as joints: read and write radians, torque, profile, health."""

    def __init__(self, config: GimbalConfig, bus: ServoBus) -> None:
        self.config = config
        self.bus = bus
        names = tuple(axis.name for axis in config.axes)
        if len(names) not in (2, 3):
            raise ConfigError(f"{config.source}: a gimbal has 3 axes (2 for pan-tilt), "
                              f"not {len(names)}")
        self.names = names
        self._ids = tuple(axis.servo.id for axis in config.axes)
        self._offsets = [0] * len(names)
        # A two-axis head's third joint is free (no servo): it stands where it was sent,
        # and the goals made last carry it (``goals``, then the write that sends them).
        self._free: float | None = 0.0 if len(names) == 2 else None
        self._free_goal = 0.0
        self._convert()

    def _convert(self) -> None:
        """Work out the per-axis conversions (again after the turn offsets are known)."""
        self._conversions = tuple(
            _Conversion.of(axis, offset)
            for axis, offset in zip(self.config.axes, self._offsets, strict=True))

    def joints_of(self, servos: Sequence[ServoStatus]) -> tuple[Joints, Joints]:
        """(positions, velocities) of the joints the servos' telemetry reports: three on
        every rig, a head's free roll where it was last sent, at rest."""
        if self._free is None:
            a, b, c = servos
            return ((a.position_rad, b.position_rad, c.position_rad),
                    (a.velocity_rad_s, b.velocity_rad_s, c.velocity_rad_s))
        a, b = servos
        return ((a.position_rad, b.position_rad, self._free),
                (a.velocity_rad_s, b.velocity_rad_s, 0.0))

    @classmethod
    def open(cls, config: GimbalConfig) -> JointBus:
        """Open the bus, check every axis servo, and find the whole turns a multi-turn axis
        is from its reading.

        Nothing that moves a servo is written; torque is touched only to put a multi-turn
        axis into extended position mode, and restored after.
        """
        bus = open_bus(sim_bus_config(config))
        try:
            joints = cls(config, bus)
            joints._start()
        except BaseException:
            bus.close()
            raise
        return joints

    def _start(self) -> None:
        for axis in self.config.axes:
            self._check_servo(axis)
        # Only a multi-turn axis can be a whole turn away from its reading.
        if not any(axis.needs_multi_turn for axis in self.config.axes):
            return
        positions = self.bus.sync_read("Present_Position", self._ids, alerts=False)
        self._offsets = [_turn_offset(axis, positions[axis.servo.id])
                         if axis.needs_multi_turn else 0 for axis in self.config.axes]
        self._convert()

    def _check_servo(self, axis: AxisConfig) -> None:
        servo_id, model = axis.servo.id, axis.servo.servo_model
        self.bus.attach(servo_id, model.name, axis.name)
        found = self.bus.ping(servo_id)
        if found != model.model_number:
            name = self.bus.model_name(found) or "an unknown model"
            raise ConfigError(f"axis {axis.name}: servo {servo_id} is {name} (model number "
                              f"{found}), the config says {model.name}")
        self.bus.attach(servo_id, model.name, axis.name, self.bus.firmware(servo_id))
        if not axis.needs_multi_turn:  # the config allows it only on multi-turn models
            return
        if self.bus.read(servo_id, "Operating_Mode", alerts=False) != EXTENDED_POSITION_MODE:
            if self.bus.read(servo_id, "Torque_Enable", alerts=False):
                # The switch is an EEPROM write, which needs the torque off: that would
                # let the joint drop, so it is the user's call, not a side effect of opening.
                raise ConfigError(
                    f"axis {axis.name}: servo {servo_id} is in single-turn position mode, "
                    f"but {axis.min_deg:g}..{axis.max_deg:g}° needs extended position mode; "
                    f"switching needs its torque off first (gimbalctl servo write {servo_id} "
                    "Torque_Enable 0, which lets the joint go limp)")
            self.bus.write(servo_id, "Operating_Mode", EXTENDED_POSITION_MODE)

    # ---- joints ----------------------------------------------------------------------------

    def read_joints(self, *, alerts: bool = True,
                    meanwhile: Callable[[], None] | None = None) -> tuple[float, float, float]:
        """The joint angles in radians, axis order (one sync read); ``meanwhile`` runs while
        the positions are on the wire (``ServoBus.sync_read``).

        A servo in hardware alert raises ServoFaultError, unless ``alerts`` is False
        (to report where a faulted gimbal stands).
        """
        return self._angles(self.bus.sync_read("Present_Position", self._ids, alerts=alerts,
                                               meanwhile=meanwhile))

    def _angles(self, ticks: dict[int, int]) -> tuple[float, float, float]:
        if self._free is not None:
            a, b = self._conversions
            return a.angle(ticks[a.servo_id]), b.angle(ticks[b.servo_id]), self._free
        a, b, c = self._conversions
        return (a.angle(ticks[a.servo_id]), b.angle(ticks[b.servo_id]),
                c.angle(ticks[c.servo_id]))

    def write_joints(self, joints: Sequence[float] | SyncWrite) -> None:
        """Send goal angles (radians), or the goals ``goals`` made; UnreachableError before
        anything is sent if any joint lies outside its limits."""
        self.bus.send(joints if isinstance(joints, SyncWrite) else self.goals(joints))
        if self._free is not None:
            self._free = self._free_goal

    def goals(self, joints: Sequence[float]) -> SyncWrite:
        """The Sync Write of goal angles ``joints`` (radians), checked and encoded, to send
        later; UnreachableError if any joint lies outside its limits."""
        if len(joints) != 3:
            raise ValueError(f"expected 3 joint angles, got {len(joints)}")
        if self._free is not None:  # a head: two goals, and the free roll stands there
            a, b = self._conversions
            ta, tb = a.ticks(joints[0]), b.ticks(joints[1])
            if not math.isfinite(joints[2]):
                raise ValueError(f"the free roll must be finite, got {joints[2]}")
            self._free_goal = float(joints[2])
            return self.bus.prepare_sync_write("Goal_Position", {a.servo_id: ta,
                                                                 b.servo_id: tb})
        a, b, c = self._conversions
        # Every goal is checked before the dict is built, so nothing is sent past a limit.
        ta, tb, tc = a.ticks(joints[0]), b.ticks(joints[1]), c.ticks(joints[2])
        return self.bus.prepare_sync_write("Goal_Position",
                                           {a.servo_id: ta, b.servo_id: tb, c.servo_id: tc})

    def cycle(self, joints: Sequence[float] | SyncWrite,
              meanwhile: Callable[[], None] | None = None) -> tuple[float, float, float]:
        """One control-loop step: one sync read of the positions, then at once one sync
        write of the goals (angles, or what ``goals`` made of them); the positions read.

        The goals are checked and encoded first (UnreachableError before anything is sent),
        so only the write stands between the last reply and the goals going out, and what
        the caller does next happens while they are on the wire.  ``meanwhile`` runs while
        the positions are (``read_joints``).
        """
        packet = joints if isinstance(joints, SyncWrite) else self.goals(joints)
        positions = self.read_joints(meanwhile=meanwhile)
        self.write_joints(packet)
        return positions

    # ---- servo settings and health --------------------------------------------------------

    def torque(self, on: bool) -> None:
        """Torque on or off on every axis (off works on a faulted servo too)."""
        self.bus.torque(on, self._ids)

    def set_profile(self, speed_rad_s: Sequence[float] | None,
                    accel_rad_s2: Sequence[float] | None) -> None:
        """The servo-side motion profile per axis; None is unlimited (firmware default)."""
        for n, servo_id in enumerate(self._ids):
            speed = None if speed_rad_s is None else math.degrees(speed_rad_s[n])
            accel = None if accel_rad_s2 is None else math.degrees(accel_rad_s2[n])
            self.bus.set_profile(servo_id, speed, accel)

    def telemetry(self) -> list[ServoStatus]:
        """The state of every axis servo, axis order."""
        statuses = []
        for axis, conversion in zip(self.config.axes, self._conversions, strict=True):
            t = self.bus.telemetry(axis.servo.id)
            statuses.append(ServoStatus(
                axis=axis.name, servo_id=axis.servo.id, model=axis.servo.model,
                position_rad=conversion.angle(t.position_ticks),
                velocity_rad_s=math.radians(t.velocity_dps) * axis.direction,
                temperature_c=t.temperature_c, voltage_v=t.voltage_v, load_pct=t.load_pct,
                moving=t.moving, torque_on=t.torque_on, hardware_errors=t.hardware_errors))
        return statuses

    def health(self, index: int) -> tuple[float, float]:
        """(load in %, temperature in °C) of the servo of axis ``index``."""
        t = self.bus.telemetry(self._ids[index])
        return t.load_pct, t.temperature_c

    def check_faults(self) -> None:
        """ServoFaultError naming the servo, axis and bits of the first axis in alert."""
        for axis in self.config.axes:
            if bits := self.bus.hardware_errors(axis.servo.id):
                raise ServoFaultError(f"{self.bus.where(axis.servo.id)} hardware error: "
                                      f"{', '.join(bits)}", servo_id=axis.servo.id,
                                      axis=axis.name, bits=bits)

    @property
    def stats(self) -> BusStats:
        """Transactions, retries, timeouts and corrupt replies, total and per servo."""
        return self.bus.stats

    def recover(self) -> None:
        """Make the bus usable again after a transaction was interrupted (Ctrl-C)."""
        self.bus.recover()

    def close(self) -> None:
        """Close the bus; idempotent."""
        self.bus.close()

    def __enter__(self) -> JointBus:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()
