"""The Gimbal: open a configured gimbal and move its camera, safely (the Python API).

``Gimbal.open(config)`` opens the bus, checks every servo and reads where the
joints are; nothing moves until told.  A move is planned (``plan``: how long it
takes, how fast each joint turns) from the joints' state now, moving or not, and
carried out (``goto``) by the control loop (gimbalctl.control): one sync read of
the positions, then one sync write of the goals, per cycle, every goal taken at
the measured time.  A streamed setpoint or a rate (``follow``) is tracked by the
same loop, driven by the caller (``step``) or from a thread of its own
(``running``).

Threads: commands may come from any thread.  They only swap what drives the joints,
under the loop's lock, and each bus transaction holds the bus lock; one thread at a
time runs the loop (``goto``, ``play`` and ``step`` in the caller's, or the
background loop).

Safety: no goal outside a joint's limits is written (the loop keeps every goal
inside them and the bus refuses one); a servo fault, a lost servo, too large a
following error or Ctrl-C stops every axis from its actual motion within its
acceleration limit, and then raises.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from gimbalctl.bus.joints import JointBus
from gimbalctl.config.rig import GimbalConfig, load_config, resolve_config
from gimbalctl.debuglog import DebugLog
from gimbalctl.mechanism.kinematics import GimbalModel

if TYPE_CHECKING:  # the rest is imported where it is used: a status needs none of it
    from pathlib import Path

    from typing_extensions import TypeIs

    from gimbalctl.bus.joints import ServoStatus
    from gimbalctl.bus.stats import BusStats
    from gimbalctl.control.background import BackgroundLoop
    from gimbalctl.control.clock import Clock
    from gimbalctl.control.driver import Driver
    from gimbalctl.control.recording import Recording
    from gimbalctl.control.timing import LoopStats
    from gimbalctl.mechanism.kinematics import Joints
    from gimbalctl.motion.keyframes import Keyframe, PlayProgress
    from gimbalctl.motion.tracking import Vector
    from gimbalctl.motion.trajectory import JointState, Plan
    from gimbalctl.orientation.quaternion import Quaternion
    from gimbalctl.orientation.targets import Rate, Setpointable, Target

log = DebugLog(__name__)


@dataclass(frozen=True, slots=True)
class GimbalStatus:
    """A snapshot: where the camera points, the joints, the servos, the loop."""

    orientation: Quaternion
    euler: tuple[float, float, float]  # radians, in the mechanism's sequence
    sequence: str
    joints: dict[str, float]  # radians by axis name
    lock_distance: float  # radians between the middle joint and gimbal lock
    servos: list[ServoStatus]
    loop: LoopStats
    bus: BusStats
    name: str = ""  # the rig's, as its config names it
    recording: str | None = None  # the file the loop's telemetry is written to
    recording_error: str | None = None  # why the last recording stopped by itself
    stabilise: str = "off"  # what the stabiliser does (gimbalctl.motion.stabilise.STATES)
    earth: Quaternion | None = None  # the camera in the earth frame, with a fresh base feed
    stabilise_axes: dict[str, str] = field(default_factory=dict)  # roll/pitch/yaw: lock...
    pointing: tuple[float, float] = (0.0, 0.0)  # the optical axis: azimuth, elevation (rad)
    roll_residual: float = 0.0  # rad: the target's roll about it that a head cannot give


def where_joints_put(model: GimbalModel, joints: Joints) -> dict[str, Any]:
    """The GimbalStatus fields that the joints decide: the camera's orientation (a head's
    free roll left out), its Euler angles, the driven joints by name, the lock distance,
    the pointing and the roll residual."""
    q = model.camera(joints)
    x, y, z = q.rotate((1.0, 0.0, 0.0))
    return {"orientation": q, "euler": q.as_euler(model.sequence.text),
            "sequence": model.sequence.text,
            "joints": dict(zip(model.names, joints[:model.driven], strict=True)),
            "lock_distance": model.lock_distance(joints),
            "pointing": (math.atan2(y, x), math.atan2(z, math.hypot(x, y))),
            "roll_residual": model.roll_residual(joints)}


class Stoppable(Protocol):
    """Something under way that ``stop`` ends (a recording)."""

    def stop(self) -> None: ...


class GimbalLike(Protocol):
    """What the commands use of a gimbal: the Gimbal here, or one a running serve holds
    (gimbalctl.serve.remote)."""

    config: GimbalConfig
    model: GimbalModel

    @property
    def joints(self) -> Joints: ...
    @property
    def orientation(self) -> Quaternion: ...
    @property
    def moving(self) -> bool: ...
    @property
    def following(self) -> bool: ...
    @property
    def tracking_error(self) -> float | None: ...
    def status(self) -> GimbalStatus: ...
    def plan(self, target: Target, *, speed: float | None = None,
             duration: float | None = None, path: str | None = None) -> Plan: ...
    def goto(self, target: Target | Plan, *, speed: float | None = None,
             duration: float | None = None, path: str | None = None, wait: bool = True,
             progress: Callable[[float], None] | None = None) -> Plan: ...
    def play(self, keyframes: Sequence[Keyframe], *, loops: int = 1,
             progress: PlayProgress | None = None) -> Plan: ...
    def follow(self, target: Setpointable | Rate,
               angular_velocity: Sequence[float] | None = None, frame: str = "base", *,
               timeout: float | None = None) -> bool: ...
    def stop(self) -> None: ...
    def torque(self, on: bool) -> None: ...
    def stabilise(self, on: bool | None = None, yaw: str | None = None) -> str: ...
    def step(self, seconds: float, interrupt: threading.Event | None = None) -> None: ...
    def record(self, path: str | Path) -> Stoppable: ...
    def close(self) -> None: ...
    def __enter__(self) -> GimbalLike: ...
    def __exit__(self, *exc: object) -> None: ...


class Gimbal:
    """A three-axis gimbal, or a two-axis pan-tilt head, on a servo bus."""

    def __init__(self, config: GimbalConfig, bus: JointBus, clock: Clock | None = None) -> None:
        self.config = config
        self.bus = bus
        self.model = GimbalModel.from_config(config)
        self._clock = clock
        self._driver: Driver | None = None  # made on first use: see _drive
        self._making = threading.Lock()
        self._recording: Recording | None = None

    @classmethod
    def open(cls, config: GimbalConfig | str | Path | None = None, *, port: str | None = None,
             clock: Clock | None = None) -> Gimbal:
        """Open the gimbal of ``config`` (a GimbalConfig, a path, or None: the default).

        Every servo must answer with its configured model and report its
        position before this returns; nothing is moved.
        """
        if isinstance(config, GimbalConfig):
            cfg = config
        else:
            cfg = resolve_config(None, None) if config is None else load_config(config)
        cfg = cfg.with_port(port) if port else cfg
        bus = JointBus.open(cfg)
        log.debug("every servo of %s answered on %s", cfg.name, cfg.bus.port)
        try:
            return cls(cfg, bus, clock)
        except BaseException:
            bus.close()
            raise

    def __enter__(self) -> Gimbal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """End a background loop (braking first), stop recording, close the bus.
        Idempotent.  Torque is left as it is."""
        if self._driver is not None:
            self._driver.end_background()
        if self._recording is not None:
            self._recording.stop()
        self.bus.close()

    @property
    def _drive(self) -> Driver:
        """The control loop and what carries commands out, made the first time something
        needs them (a command may come from any thread, hence the lock), from the servos
        as they are then: a one-shot status neither imports them nor reads the bus."""
        if self._driver is None:
            with self._making:
                if self._driver is None:
                    from gimbalctl.control.clock import SystemClock
                    from gimbalctl.control.driver import Driver

                    # A port in simulated time brings its clock: moves take no wall time.
                    clock = self._clock or self.bus.bus.port_clock or SystemClock()
                    self._driver = Driver(self.model, self.bus, self.config.control, clock,
                                          self.bus.telemetry(),  # a faulted one reports
                                          self.config.stabilise)
        return self._driver

    @property
    def clock(self) -> Clock:
        """The clock the control loop runs on (real time, or a simulator's)."""
        return self._drive.control.clock

    @clock.setter
    def clock(self, clock: Clock) -> None:
        self._drive.control.clock = clock

    # -- where it is -------------------------------------------------------------------

    @property
    def joints(self) -> Joints:
        """The joints as last measured, radians (on a head the third is its free roll:
        the roll residual of the target it went to)."""
        return self._drive.control.measured

    @property
    def orientation(self) -> Quaternion:
        """The camera orientation of the measured joints (on a head, without the roll it
        cannot give)."""
        return self.model.camera(self._drive.control.measured)

    @property
    def commanded(self) -> JointState:
        """The joints' commanded position, velocity and acceleration now."""
        return self._drive.control.current()

    @property
    def moving(self) -> bool:
        """True while a started move (or a stop) has not yet settled."""
        return self._drive.control.moving

    @property
    def following(self) -> bool:
        """True while a setpoint or a rate is tracked (not yet lapsed)."""
        return self._drive.control.setpoint is not None

    @property
    def tracking_error(self) -> float | None:
        """Radians between the tracked setpoint now and the measured orientation (on a
        head, between their optical axes: ``GimbalModel.miss``)."""
        setpoint = self._drive.control.setpoint
        if setpoint is None:
            return None
        return self.model.miss(self._drive.control.measured, setpoint.at(self.clock.monotonic()))

    def status(self) -> GimbalStatus:
        """Read the servos and report where everything is (faults included, not raised).

        The joints are the servos' positions as their telemetry reports them.  Before
        anything needed the control loop there is none to make for this: the loop's
        figures are then those of one that has not run.
        """
        with self._making:  # no loop is made meanwhile
            control = self._driver.control if self._driver is not None else None
            with control.bus_lock if control is not None else contextlib.nullcontext():
                servos = self.bus.telemetry()
            joints, _ = self.bus.joints_of(servos)
            if control is not None:
                control.measured = joints
        q = self.model.camera(joints)
        earth, stabilise = None, "waiting" if self.config.stabilise.enabled else "off"
        if control is not None:
            loop = control.timer.stats()
            with control.lock:
                now = control.clock.monotonic()
                earth = control.stabiliser.earth(q, now)
                stabilise = control.stabiliser.state(now)
                axes = control.stabiliser.axes()
        else:
            from gimbalctl.control.timing import LoopTimer

            loop = LoopTimer(self.config.control.rate_hz).stats()
            axes = self.config.stabilise.axes(rolls=not self.model.two_axis)
        recording = self._recording
        return GimbalStatus(
            **where_joints_put(self.model, joints), servos=servos, loop=loop,
            bus=self.bus.stats, name=self.config.name,
            recording=str(recording.path) if recording and recording.active else None,
            recording_error=recording.error if recording else None, stabilise=stabilise,
            stabilise_axes=axes, earth=earth)

    # -- moving ------------------------------------------------------------------------

    def start_state(self) -> JointState:
        """Where a move planned now starts: the commanded motion, or the servos' own."""
        return self._drive.servos.start_state()

    def plan(self, target: Target, *, speed: float | None = None,
             duration: float | None = None, path: str | None = None) -> Plan:
        """Plan a move to ``target`` from the joints' state now; nothing moves.

        ``target``: a Quaternion, Euler or JointAngles, a LookAt point, a Turn (a jog),
        HOME.  ``speed`` caps the camera's angular speed (rad/s), ``duration``
        stretches the move, ``path`` is auto, orientation or joint (default: the
        config's).  A move planned while the joints move starts from their motion.
        """
        return self._drive.plan(target, speed, duration, path)

    def goto(self, target: Target | Plan, *, speed: float | None = None,
             duration: float | None = None, path: str | None = None, wait: bool = True,
             progress: Callable[[float], None] | None = None) -> Plan:
        """Move to ``target`` (or carry out a plan) and, by default, wait until there.

        ``progress`` hears the fraction of the planned time gone, every cycle.  With
        ``wait=False`` the move is handed over and this returns at once: to the control
        loop when one runs on (``running``, or your ``step`` calls), else to the servos,
        whose own motion profiles carry it out (it survives this process).  Raises
        MoveTimeoutError when the servos do not settle in time, and the bus's error
        after a controlled stop on any fault or Ctrl-C.
        """
        plan = target if is_plan(target) else self.plan(target, speed=speed,
                                                          duration=duration, path=path)
        self._drive.carry_out(plan, wait, progress)
        return plan

    def play(self, keyframes: Sequence[Keyframe], *, loops: int = 1,
             progress: PlayProgress | None = None) -> Plan:
        """Fly through keyframes smoothly (continuous angular velocity), ``loops`` times.

        The camera first moves to the first keyframe at its own time or speed (else the
        keyframes' default pace); each pass then runs the spline through all of them
        with their times (stretched where the joint limits need longer) and dwells.
        ``progress(pass, keyframe, fraction)``: see ``PlayProgress``.
        """
        return self._drive.play(keyframes, loops, progress)

    def follow(self, target: Setpointable | Rate,
               angular_velocity: Sequence[float] | None = None, frame: str = "base", *,
               timeout: float | None = None) -> bool:
        """Track ``target`` (a Quaternion, Euler, JointAngles, LookAt) from the next cycle,
        turning at ``angular_velocity`` (rad/s about the base's or camera's axes: the loop
        leads instead of lagging), until ``timeout`` s (default: the config's) pass without
        a new one; or turn at a Rate, without drift, until it lapses.  A joint limit stops
        either.  False only for a Rate renewal that found nothing to renew."""
        return self._drive.follow(target, angular_velocity, frame, timeout)

    def stop(self) -> None:
        """Decelerate every joint to a standstill within its acceleration limit, from the
        commanded motion (a move the servos carry out themselves: their measured one)."""
        self._drive.stop()

    def torque(self, on: bool) -> None:
        """Switch every servo's torque on or off (on: holding where each joint is)."""
        self._drive.servos.torque(on)

    # -- a moving base -----------------------------------------------------------------

    def base(self, attitude: Quaternion, angular_velocity: Sequence[float] | None = None,
             stamp: float | None = None) -> bool:
        """A sample of the base's attitude: its orientation in the earth frame (z up, x
        along the feed's zero heading), turning at ``angular_velocity`` (rad/s about the
        earth's axes; None: differenced from the samples), true at ``stamp`` (on
        ``clock``; None: now).  While samples keep coming (within the config's
        ``stabilise.stale_after_s``) targets are held in the earth frame per the
        ``[stabilise]`` table (see gimbalctl.motion.stabilise).  False for a sample no
        newer than the last; ValueError for one that is no orientation."""
        from gimbalctl.motion.tracking import vector

        if not (math.isfinite(attitude.norm()) and attitude.norm() > 0.0):
            raise ValueError("the base's attitude is not an orientation (zero or not finite)")
        rate = None if angular_velocity is None else vector(angular_velocity,
                                                            "the base's angular velocity")
        control = self._drive.control
        t = control.clock.monotonic() if stamp is None else stamp
        if not math.isfinite(t):
            raise ValueError(f"the base's attitude stamp must be finite, not {t}")
        return control.base(attitude, rate, t)

    def base_attitude(self) -> tuple[str, Quaternion | None, Vector]:
        """What the stabiliser does now (one of gimbalctl.motion.stabilise.STATES), the
        base's attitude now while the feed is fresh (else None) and its angular velocity."""
        control = self._drive.control
        with control.lock:
            now = control.clock.monotonic()
            stabiliser = control.stabiliser
            fresh = stabiliser.fresh(now)
            return (stabiliser.state(now), stabiliser.attitude(now) if fresh else None,
                    stabiliser.rate(now))

    def stabilise(self, on: bool | None = None, yaw: str | None = None) -> str:
        """Switch holding the camera in the earth frame on or off, and its yaw to "follow"
        (turning with the base) or "lock" (held to the feed's zero heading); None leaves
        either as it is.  Returns what the stabiliser does now (one of
        gimbalctl.motion.stabilise.STATES)."""
        from gimbalctl.config.rig import AXIS_MODES

        if yaw is not None and yaw not in AXIS_MODES:
            raise ValueError(f"yaw {yaw!r} is not one of {', '.join(AXIS_MODES)}")
        control = self._drive.control
        control.stabilise(on, yaw)
        return control.stabiliser.state(control.clock.monotonic())

    # -- running the loop --------------------------------------------------------------

    def step(self, seconds: float, interrupt: threading.Event | None = None) -> None:
        """Run the control loop for ``seconds``: a move, a setpoint, a rate, or holding.

        Call it repeatedly from one thread to drive the gimbal.  The time between two
        calls counts in the loop's periods (``status().loop``): the servos get no goal
        meanwhile.  ``interrupt``: return sooner, once it is set, when the next cycle is
        due, after one cycle at least (the caller has work to do between two cycles).
        """
        background = self._drive.background
        if background is not None and not background.here:
            raise RuntimeError("the control loop runs in the background (running)")
        self._drive.step(seconds, interrupt)

    def running(self, *, between: Callable[[], None] | None = None,
                cycling: Callable[[], bool] | None = None,
                on_fault: Callable[[Exception], None] | None = None,
                wake: threading.Event | None = None) -> AbstractContextManager[BackgroundLoop]:
        """The control loop in a thread of its own while the ``with`` block runs: moves
        (``goto(wait=False)``), setpoints and rates are carried out as they come, from
        any thread.  At the end it brakes, then stops.

        A fault brakes and stops the cycling: the loop's ``error`` holds it, and the next
        command (or the end of the block) raises it.  An owner with work of its own
        between cycles (the serve) gives ``between``, ``cycling``, ``on_fault`` and
        ``wake``: see gimbalctl.control.background.
        """
        return self._drive.running(between, cycling, on_fault, wake)

    # -- telemetry ---------------------------------------------------------------------

    def record(self, path: str | Path) -> Recording:
        """Write one row per control cycle to ``path`` (.csv, or JSON lines; a regular
        file only: OSError otherwise) until the handle's ``stop`` (or ``close``).  A
        recording that fails stops itself; the status says why (``recording_error``)."""
        from gimbalctl.control.recording import Recording

        if self._recording is not None:
            self._recording.stop()
        self._recording = Recording(path, self.model, self.bus, self._drive.control)
        return self._recording


def is_plan(target: Target | Plan) -> TypeIs[Plan]:
    """True for a plan (what ``goto`` carries out as it is), False for a target;
    TypeError for anything else."""
    from gimbalctl.orientation.quaternion import Quaternion
    from gimbalctl.orientation.targets import Euler, JointAngles, LookAt, Turn

    if isinstance(target, Quaternion | Euler | JointAngles | LookAt | Turn):
        return False
    if not callable(getattr(target, "state", None)):
        raise TypeError(f"goto takes a target or a plan, not {type(target).__name__}")
    return True


GIMBAL_IS_GIMBAL_LIKE: type[GimbalLike] = Gimbal  # (mypy proves the Gimbal complete)
