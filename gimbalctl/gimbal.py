"""The Gimbal: open a configured gimbal and move its camera, safely (the Python API).

``Gimbal.open(config)`` opens the bus, checks every servo and reads where the
joints are; nothing moves until told.  Moves are planned first (the plan says
how long it takes and how fast each joint turns) from the joints' current
state, moving or not, then carried out by the control loop
(gimbalctl.control.loop): one sync read of the positions, then one sync write of
the goals, per cycle, every goal taken at the measured time.  A streamed
setpoint (``follow``) or a rate command (``jog_rate``) is tracked by the same
loop, run for a while (``run_for``) or in the background (``start_loop``).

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
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from gimbalctl.bus.joints import JointBus
from gimbalctl.config.rig import GimbalConfig, load_config, resolve_config
from gimbalctl.debuglog import DebugLog
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.orientation.quaternion import Quaternion

if TYPE_CHECKING:  # the rest is imported where it is used: a status needs none of it
    from pathlib import Path

    from gimbalctl.bus.joints import ServoStatus
    from gimbalctl.bus.stats import BusStats
    from gimbalctl.control.loop import Clock, Controller, SystemClock
    from gimbalctl.control.telemetry import Recorder
    from gimbalctl.control.timing import LoopStats
    from gimbalctl.mechanism.kinematics import Joints
    from gimbalctl.motion.keyframes import Keyframe
    from gimbalctl.motion.planning import PathMove
    from gimbalctl.motion.trajectory import JointState, Plan
    from gimbalctl.orientation.targets import Setpointable, Target

log = DebugLog(__name__)

PlayProgress = Callable[[int, int, float], None]
"""(pass, keyframe index, fraction of the pass): see ``Gimbal.play``."""

__all__ = ["Clock", "Gimbal", "GimbalStatus", "Plan", "Setpointable", "SystemClock", "Target"]
_ELSEWHERE = {"Clock": "gimbalctl.control.loop", "SystemClock": "gimbalctl.control.loop",
              "Plan": "gimbalctl.motion.trajectory", "Target": "gimbalctl.orientation.targets",
              "Setpointable": "gimbalctl.orientation.targets"}


def __getattr__(name: str) -> Any:
    """The names this module hands on (``Clock``, ``SystemClock``, ``Plan``, ``Target``...),
    imported when first asked for: opening a gimbal for a status needs none of them."""
    if name not in _ELSEWHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(_ELSEWHERE[name]), name)


def _joints(servos: Sequence[ServoStatus]) -> Joints:
    """The joint angles the servos' telemetry reports, axis order."""
    return servos[0].position_rad, servos[1].position_rad, servos[2].position_rad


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


class Gimbal:
    """A three-axis gimbal on a servo bus."""

    def __init__(self, config: GimbalConfig, bus: JointBus, clock: Clock | None = None) -> None:
        self.config = config
        self.bus = bus
        self.model = GimbalModel.from_config(config)
        self._hold_tolerance = math.radians(config.control.singular_tolerance_deg)
        self._recorder: Recorder | None = None
        self._recording_error: str | None = None  # the last recording's failure
        self._record_t0 = 0.0
        self._clock = clock
        self._controller: Controller | None = None  # made on first use: see _control
        self._making = threading.Lock()
        self._torque_on = False  # both read from the servos when the loop is made
        self._servo_run = False
        self._profile: str | None = None
        self._planned: tuple[Plan, float] | None = None

    @property
    def _control(self) -> Controller:
        """The control loop, made the first time something needs it (a command may come
        from any thread, hence the lock), from the servos' torque, motion and joints as
        they are then: a one-shot status neither imports it nor reads the bus for it."""
        if self._controller is None:
            with self._making:
                if self._controller is None:
                    self._controller = self._make_controller()
        return self._controller

    def _make_controller(self) -> Controller:
        from gimbalctl.control.loop import Controller, SystemClock
        from gimbalctl.motion.trajectory import JointState

        servos = self.bus.telemetry()  # a faulted gimbal can still report
        self._torque_on = all(servo.torque_on for servo in servos)
        self._servo_run = any(servo.velocity_rad_s != 0.0 for servo in servos)
        # A port in simulated time brings its clock: moves then take no wall time.
        clock = self._clock or self.bus.bus.port_clock or SystemClock()
        return Controller(self.model, self.bus, self.config.control, clock,
                          JointState(_joints(servos)))

    @classmethod
    def open(cls, config: GimbalConfig | str | Path | None = None, *, port: str | None = None,
             clock: Clock | None = None) -> Gimbal:
        """Open the gimbal of ``config`` (a GimbalConfig, a path, or None: the default).

        Every servo must answer with its configured model and report its
        position before this returns; nothing is moved.
        """
        if isinstance(config, GimbalConfig):
            cfg = config.with_port(port) if port else config
        elif config is None:
            cfg = resolve_config(None, port)
        else:
            cfg = load_config(config)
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

        Idempotent.  Torque is left as it is.
        """
        if self._controller is not None:
            self._controller.stop_background()
        self.stop_recording()
        self.bus.close()

    @property
    def clock(self) -> Clock:
        """The clock the control loop runs on (real time, or a simulator's)."""
        return self._control.clock

    @clock.setter
    def clock(self, clock: Clock) -> None:
        self._control.clock = clock

    # -- where it is -------------------------------------------------------------

    @property
    def joints(self) -> Joints:
        """The joints as last measured, radians."""
        return self._control.measured

    @property
    def orientation(self) -> Quaternion:
        """The camera orientation of the measured joints."""
        return self.model.forward(self._control.measured)

    @property
    def commanded(self) -> JointState:
        """The joints' commanded position, velocity and acceleration now."""
        return self._control.current()

    def status(self) -> GimbalStatus:
        """Read the servos and report where everything is (faults included, not raised).

        The joints are the servos' positions as their telemetry reports them (read with
        it, not again).  Before anything needed the control loop, there is none to make
        for this: the loop's figures are those of one that has not run.
        """
        with self._making:  # no loop is made meanwhile
            control = self._controller
            with control.bus_lock if control is not None else contextlib.nullcontext():
                servos = self.bus.telemetry()
            joints = _joints(servos)
            if control is not None:
                control.measured = joints
        if control is not None:
            loop = control.timer.stats()
        else:
            from gimbalctl.control.timing import LoopTimer

            loop = LoopTimer(self.config.control.rate_hz).stats()
        q = self.model.forward(joints)
        return GimbalStatus(
            orientation=q, euler=q.as_euler(self.model.sequence.text),
            sequence=self.model.sequence.text,
            joints=dict(zip(self.model.names, joints, strict=True)),
            lock_distance=self.model.lock_distance(joints),
            servos=servos, loop=loop, bus=self.bus.stats, name=self.config.name,
            **self._recording_state())

    def _recording_state(self) -> dict[str, str | None]:
        """The status's ``recording`` and ``recording_error``."""
        recorder = self._recorder
        if recorder is None:
            return {"recording": None, "recording_error": self._recording_error}
        if recorder.error is not None:
            return {"recording": None, "recording_error": recorder.error}
        return {"recording": str(recorder.path), "recording_error": None}

    # -- planning ------------------------------------------------------------------

    def plan(self, target: Target, *, speed: float | None = None,
             duration: float | None = None, path: str | None = None) -> Plan:
        """Plan a move to ``target`` from the joints' state now; nothing moves.

        The plan gives the duration and peak joint rates.  ``speed`` caps the
        camera's angular speed (rad/s), ``duration`` stretches the move,
        ``path`` is auto, orientation or joint (default: the config's).  A
        move planned while the joints move starts from their motion and
        blends (on the joint path: the geodesic starts from rest).
        """
        now = self.clock.monotonic()
        plan = self.plan_from(self.start_state(), target, speed=speed, duration=duration,
                              path=path)
        self._planned = (plan, now)
        return plan

    def plan_from(self, start: JointState, target: Target, *, speed: float | None = None,
                  duration: float | None = None, path: str | None = None) -> Plan:
        """Plan as ``plan`` does, from ``start`` (a state ``start_state`` gave): nothing is
        read or changed, so it can be done in any thread."""
        from gimbalctl.motion.planning import plan_to

        return plan_to(self.model, start, target, mode=path or self.config.control.path,
                       hold_tolerance=self._hold_tolerance, speed=speed, duration=duration)

    def start_state(self) -> JointState:
        """Where a move planned now starts: the commanded motion, or the servos as
        measured (read from the bus when at rest)."""
        control = self._control
        if control.busy or not control.state.at_rest:
            return control.current(self.clock.monotonic())
        with control.bus_lock:
            if self._servo_run:  # the servos run a move of their own: take their motion
                servos = self.bus.telemetry()
                position = (servos[0].position_rad, servos[1].position_rad,
                            servos[2].position_rad)
                velocity = (servos[0].velocity_rad_s, servos[1].velocity_rad_s,
                            servos[2].velocity_rad_s)
            else:
                position, velocity = self.bus.read_joints(), (0.0, 0.0, 0.0)
        control.reset(position, velocity)
        return control.state

    # -- moving ------------------------------------------------------------------------

    def goto(self, target: Target, *, speed: float | None = None, duration: float | None = None,
             path: str | None = None, wait: bool = True,
             progress: Callable[[float], None] | None = None) -> Plan:
        """Move the camera to ``target`` and (by default) wait until it is there.

        With ``wait=False`` the move is handed over and this returns at once:
        to the background loop when it runs (``start_loop``), else to the
        servos, whose own motion profiles carry it out.
        """
        plan = self.plan(target, speed=speed, duration=duration, path=path)
        if wait:
            self.execute(plan, progress)
        elif self._control.in_background:
            self.start(plan)
        else:
            self.send(plan)
        return plan

    def send(self, plan: Plan) -> None:
        """Hand ``plan``'s final goal to the servos and return at once.

        The servos' own motion profiles, set to the plan's peak speed and
        acceleration of each joint, carry the move out; it survives this process.
        The path is the servos' own (each joint on its own trapezoid).
        """
        self._engage()
        self._use_profile("servo", plan)
        with self._control.bus_lock:
            self.bus.write_joints(plan.final)
        self._servo_run = True
        self._control.reset(plan.final)

    def jog(self, angle: float, axis: str | Sequence[float] = "pan", *,
            frame: str = "operator", speed: float | None = None, wait: bool = True,
            progress: Callable[[float], None] | None = None) -> Plan:
        """Turn the camera by ``angle`` (rad) about an axis, relative to where it is.

        ``axis`` is pan, tilt, roll or (in the camera and base frames) any
        3-vector; ``frame`` is the operator's (pan about the vertical, tilt about
        the camera's horizontal axis, roll about the optical axis: the horizon
        stays level), the camera's own or the base's (see ``jog_frames``).
        """
        return self.goto(self.turned(angle, axis, frame=frame), speed=speed, wait=wait,
                         progress=progress)

    def turned(self, angle: float, axis: str | Sequence[float] = "pan", *,
               frame: str = "operator") -> Quaternion:
        """The orientation ``angle`` (rad) about ``axis`` from where the camera is (see jog).

        At most half a turn: an orientation cannot tell a turn of 190° from one of
        -170°, so a bigger jog would silently go the other way round.
        """
        if not abs(angle) <= math.pi:
            raise ValueError(f"a jog turns at most 180° at a time, not "
                             f"{math.degrees(angle):g}°: jog in steps, or goto --joints")
        from gimbalctl.orientation.frames import turned

        now = self.model.forward(self.start_state().position)
        return turned(now, angle, axis, frame)

    def look_at(self, point: Sequence[float], *, speed: float | None = None,
                duration: float | None = None, wait: bool = True) -> Plan:
        """Point the optical axis at ``point`` (base frame, any unit), horizon level."""
        from gimbalctl.orientation.targets import LookAt

        now = self.model.forward(self.start_state().position)
        return self.goto(LookAt((point[0], point[1], point[2])).quaternion(now), speed=speed,
                         duration=duration, wait=wait)

    def home(self, *, speed: float | None = None, wait: bool = True,
             progress: Callable[[float], None] | None = None) -> Plan:
        """All joints to zero: the camera looks along the base's x axis."""
        from gimbalctl.orientation.targets import JointAngles

        return self.goto(JointAngles((0.0, 0.0, 0.0)), speed=speed, wait=wait,
                         progress=progress)

    def play(self, keyframes: Sequence[Keyframe], *, loops: int = 1,
             progress: PlayProgress | None = None) -> Plan:
        """Fly through keyframes smoothly (continuous angular velocity), ``loops`` times.

        The camera first moves to the first keyframe by a planned move at the
        keyframe's own time or speed (else the keyframes' default pace); each pass
        then runs the spline through all of them with their times (stretched where
        the joint limits need longer) and dwells.  ``progress(pass, keyframe,
        fraction)`` is called every cycle: pass 0 is the approach, keyframe the index
        of the one the camera heads for, fraction the part of this pass done.
        """
        from gimbalctl.motion.keyframes import arrivals, heading_for

        if not keyframes:
            raise ValueError("no keyframes to play")

        def approach(pass_number: int) -> None:
            self.execute(self.plan_approach(keyframes),
                         progress and (lambda f: progress(pass_number, 0, f)))

        approach(0)
        plan = self.plan_pass(keyframes)
        times = arrivals(plan, keyframes)
        for n in range(1, loops + 1):
            def report(fraction: float, n: int = n) -> None:
                assert progress is not None
                progress(n, heading_for(times, fraction * plan.duration), fraction)

            self.execute(plan, report if progress else None)
            if len(keyframes) > 1 and n < loops:
                approach(n + 1)
        return plan

    def plan_approach(self, keyframes: Sequence[Keyframe]) -> Plan:
        """The move to the first keyframe that begins a keyframe run (and each pass after
        the first): at that keyframe's own time or speed, else the keyframes' default pace."""
        from gimbalctl.motion.keyframes import default_speed

        first = keyframes[0]
        return self.plan(first.orientation, duration=first.time,
                         speed=None if first.time else first.speed or default_speed(self.model))

    def plan_pass(self, keyframes: Sequence[Keyframe]) -> PathMove:
        """One pass of a keyframe run: the spline through ``keyframes`` from the commanded
        joints (the first keyframe, once the approach is done)."""
        from gimbalctl.motion.keyframes import plan_keyframes

        return plan_keyframes(self.model, self._control.state.position, keyframes,
                              self._hold_tolerance)

    def torque(self, on: bool) -> None:
        """Switch every servo's torque on or off (on: holding where each joint is)."""
        with self._control.bus_lock:
            joints = self.bus.read_joints()
            if on:
                self.bus.write_joints(joints)  # no jump to a stale goal
            self.bus.torque(on)
        self._torque_on = on
        self._servo_run = False
        self._control.reset(joints)

    # -- streaming ---------------------------------------------------------------------

    def follow(self, target: Setpointable, angular_velocity: Sequence[float] | None = None,
               frame: str = "base", *, timeout: float | None = None) -> None:
        """Set the latest setpoint to track and return at once.

        ``target`` is a Quaternion, Euler angles, JointAngles or a LookAt point;
        ``angular_velocity`` (rad/s, about the ``frame``'s axes: base or camera)
        is how the target turns, so the loop can lead instead of lag.  The loop
        (``run_for``, or the background loop) tracks the latest setpoint with
        the joints inside their limits and their velocity continuous; after
        ``timeout`` s (default: the config's follow_timeout_s) without a new
        one the gimbal slows to a stop and holds.
        """
        from gimbalctl.motion.tracking import Setpoint
        from gimbalctl.orientation.targets import Euler, JointAngles, LookAt

        now = self.clock.monotonic()
        if isinstance(target, LookAt):
            q = target.quaternion(self.model.forward(self._control.current(now).position))
        elif isinstance(target, Euler):
            q = target.quaternion(self.model.sequence.text)
        elif isinstance(target, JointAngles):
            q = self.model.forward(target.radians)
        else:
            q = target
        setpoint = Setpoint.make(q, angular_velocity, frame, now,
                                 self._timeout(timeout))
        self._start_streaming()
        self._control.follow(setpoint)

    def jog_rate(self, rate: Sequence[float], *, frame: str = "camera",
                 timeout: float = 0.3) -> None:
        """Turn the camera at ``rate`` (rad/s about x, y, z) while the loop runs.

        The reference orientation turns exactly at the commanded rate and the
        joints track it, so the camera does not drift.  A repeated command
        carries on from the same reference.  It lapses ``timeout`` s after it
        was given (the joints then slow to a stop), so a lost client cannot
        leave the gimbal turning; a joint limit stops the turn without winding up.
        """
        from gimbalctl.motion.tracking import Setpoint, check_frame

        check_frame(frame)
        now = self.clock.monotonic()
        running = self._control.rate_reference()
        if running is not None and running.frame == frame:
            start = running.at(now)
        else:
            start = self.model.forward(self._control.current(now).position)
        setpoint = Setpoint.make(start, rate, frame, now, self._timeout(timeout))
        self._start_streaming()
        self._control.follow(setpoint, integrate=True)

    def renew_rate(self, rate: Sequence[float], *, frame: str = "camera",
                   timeout: float = 0.3) -> bool:
        """Let the running rate command turn on for ``timeout`` s from now, if it is still
        ``rate`` in ``frame`` (its sender is still there, though it sends no new rate).
        False, and nothing changes, when it lapsed, was stopped or was replaced."""
        running = self._control.rate_reference()
        asked = tuple(float(r) for r in rate)
        if running is None or running.frame != frame or running.rate != asked:
            return False
        if running.lapses >= self.clock.monotonic() + timeout:
            return True
        self.jog_rate(rate, frame=frame, timeout=timeout)
        return True

    @property
    def following(self) -> bool:
        """True while a setpoint or a rate command is tracked (not yet lapsed)."""
        return self._control.setpoint is not None

    @property
    def tracking_error(self) -> float | None:
        """Radians between the tracked setpoint now and the measured orientation."""
        setpoint = self._control.setpoint
        if setpoint is None:
            return None
        return setpoint.at(self.clock.monotonic()).angle_to(self.orientation)

    def _timeout(self, timeout: float | None) -> float:
        value = self.config.control.follow_timeout_s if timeout is None else timeout
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"a setpoint timeout must be a positive number of seconds, "
                             f"not {value}")
        return value

    def _start_streaming(self) -> None:
        """Before tracking: the servos' own move (if any) taken over, servos set to stream."""
        self._raise_loop_error()
        if not self._control.busy:
            self.start_state()
        self._engage()

    # -- the control loop ------------------------------------------------------------

    def start(self, plan: Plan) -> None:
        """Begin carrying out ``plan``; the loop (``run_for``, ``wait``) does it."""
        self._raise_loop_error()
        self._engage()
        planned = self._planned
        # A plan from a moving start is timed from when that motion was measured (it went
        # on meanwhile); one from rest starts now, whatever setting the servos took.
        moving = planned is not None and planned[0] is plan and not plan.state(0.0).at_rest
        t0 = planned[1] if moving and planned is not None else self.clock.monotonic()
        self._control.begin(plan, t0)

    @property
    def moving(self) -> bool:
        """True while a started move (or a stop) has not yet settled."""
        return self._control.moving

    def execute(self, plan: Plan, progress: Callable[[float], None] | None = None) -> None:
        """Carry out a planned move and wait until the servos settle on its goal.

        ``progress`` is called every cycle with the fraction of the planned
        time gone.  Raises MoveTimeoutError when the servos do not settle
        within the move timeout, and the bus's error after a controlled stop
        on any fault or Ctrl-C.
        """
        self.start(plan)
        self.wait(progress)

    def wait(self, progress: Callable[[float], None] | None = None) -> None:
        """Run the loop (or, with a background loop, wait) until the move has settled."""
        control = self._control
        if control.in_background:
            while control.moving and control.in_background:
                control.clock.sleep(control.period)  # a look per cycle, on the loop's clock
            self._raise_loop_error()
            return
        self._engage()
        control.run(lambda: control.moving, progress)

    def run_for(self, seconds: float, interrupt: threading.Event | None = None) -> None:
        """Run the control loop for ``seconds``: a move, a setpoint, a rate command, or holding.

        Call it repeatedly from one thread to drive the gimbal; commands
        (``follow``, ``jog_rate``, ``stop``...) may come from other threads.  The time
        between two calls counts in the loop's periods (``status().loop``): the servos
        get no goal meanwhile.  ``interrupt``: return sooner, once it is set, when the
        next cycle is due, after one cycle at least (the caller has work to do between
        two cycles, and work that keeps coming must not keep the loop from them).
        """
        control = self._control
        if control.in_background:
            raise RuntimeError("the control loop runs in the background (start_loop)")
        self._engage()
        end = self.clock.monotonic() + seconds
        first = control.timer.cycles + 1

        def running() -> bool:
            if interrupt is not None and interrupt.is_set() and control.timer.cycles >= first:
                return False
            return self.clock.monotonic() < end
        control.run(running, continuing=True)

    def start_loop(self) -> None:
        """Run the control loop in a background thread until ``stop_loop`` or ``close``.

        Moves (``goto(wait=False)``), setpoints and rate commands are then
        carried out as they come, from any thread.  A fault stops the loop
        after a controlled stop; the next command or ``stop_loop`` raises it.
        """
        self._engage()
        self._control.start_background()

    def stop_loop(self) -> None:
        """Brake, end the background loop, and raise the fault that ended it, if any."""
        self._control.stop_background()
        self._raise_loop_error()

    @property
    def loop_error(self) -> BaseException | None:
        """The fault that ended the background loop, if one did."""
        return self._control.error

    def _raise_loop_error(self) -> None:
        error = self._control.error
        if error is not None:
            self._control.error = None
            raise error

    def stop(self) -> None:
        """Decelerate every joint to a standstill within its acceleration limit.

        From the commanded motion of a streamed move or setpoint; a move the
        servos carry out themselves (``wait=False``) is braked from their
        measured motion.
        """
        control = self._control
        if control.in_background:
            control.brake()
            while control.moving and control.in_background:
                control.clock.sleep(control.period)
            self._raise_loop_error()
            return
        if self._servo_run and not control.busy:
            self.start_state()
        if control.current().at_rest and not control.busy:
            return
        self._engage()
        control.stop()

    # -- telemetry ---------------------------------------------------------------------

    def record(self, path: str | Path) -> None:
        """Write one row per control cycle to ``path`` (.csv, or JSON lines; a regular
        file only: OSError otherwise).  A recording that fails stops itself; the status
        says why (``recording_error``)."""
        from gimbalctl.control.telemetry import Recorder

        self.stop_recording()
        self._recording_error = None
        recorder = self._recorder = Recorder(path, self.model.names, self.bus.health)
        t0 = self._record_t0 = self.clock.monotonic()
        model = self.model

        def write(now: float, meant: Quaternion, goal: Joints, measured: Joints) -> None:
            recorder.write(now - t0, meant, goal, measured,
                           model.forward(measured).angle_to(meant),
                           model.lock_distance(measured))

        self._control.record = write

    def stop_recording(self) -> None:
        """Close the telemetry file, if any."""
        if self._controller is not None:
            self._controller.record = None
        if self._recorder is not None:
            self._recorder.close()
            self._recording_error = self._recorder.error
            self._recorder = None

    # -- internals ---------------------------------------------------------------------

    def _engage(self) -> None:
        """Torque on before a move, if it is off, and the servos set for streaming.

        Under the bus lock, so two threads engaging at once (a streaming command while
        ``run_for`` starts) switch torque on once: a second switch would reset the
        controller and drop the setpoint the first thread had just given.
        """
        with self._control.bus_lock:
            if not self._torque_on:
                self.torque(True)
            self._use_profile("stream")
            self._servo_run = False

    def _use_profile(self, kind: str, plan: Plan | None = None) -> None:
        """Set the servos' own motion profile for how the next move is carried out.

        Streaming: a velocity cap a little above the joint limit as a safety net,
        no servo-side acceleration ramp (the loop already shapes it, and a
        second ramp would lag).  A servo-run move: each joint's peak speed and
        acceleration in ``plan`` (so a slower plan stays slow), never above its limits.
        """
        if kind == "stream" and self._profile == kind:
            return
        speeds = [j.max_speed for j in self.model.joints]
        with self._control.bus_lock:
            if kind == "stream":
                self.bus.set_profile([1.25 * v for v in speeds], None)
            else:
                assert plan is not None
                # A joint that does not move keeps its limits (0 would mean "unlimited").
                self.bus.set_profile(
                    [min(v, j.max_speed) if v > 0 else j.max_speed
                     for v, j in zip(plan.peak_rates, self.model.joints, strict=True)],
                    [min(a, j.max_accel) if a > 0 else j.max_accel
                     for a, j in zip(plan.peak_accels, self.model.joints, strict=True)])
        self._profile = kind
