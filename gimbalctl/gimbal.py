"""The Gimbal: open a configured gimbal and move its camera, safely.

``Gimbal.open(config)`` opens the bus, checks every servo and reads where the
joints are; nothing moves until told.  Moves are planned first (the plan says
how long it takes and how fast each joint turns), then streamed by a
fixed-rate control loop: one sync write of the goals and one sync read of the
positions per cycle, on a monotonic clock.  The last goal of every move is the
target's exact solution, and the move is done when the servos are within the
tolerance of it.

Safety: no goal outside a joint's limits is written (the planner never makes
one and the bus refuses one); a servo fault, a lost servo, too large a
following error or Ctrl-C stops every axis with a controlled deceleration and
then raises.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from gimbalctl.bus.joints import JointBus, ServoStatus
from gimbalctl.bus.stats import BusStats
from gimbalctl.config import GimbalConfig, load_config, resolve_config
from gimbalctl.errors import BusError, GimbalError, MoveTimeoutError, ServoFaultError
from gimbalctl.jog_frames import turned
from gimbalctl.keyframes import Keyframe, arrivals, default_speed, plan_keyframes
from gimbalctl.kinematics import GimbalModel, Joints
from gimbalctl.motion import Trajectory, plan_joint_move, plan_move
from gimbalctl.quaternion import Quaternion
from gimbalctl.targets import Euler, JointAngles, look_at_orientation
from gimbalctl.telemetry import LoopStats, LoopTimer, Recorder

log = logging.getLogger(__name__)

PlayProgress = Callable[[int, int, float], None]
"""(pass, keyframe index, fraction of the pass): see ``Gimbal.play``."""

Target = Quaternion | Euler | JointAngles



@dataclass(frozen=True, slots=True)
class _Move:
    """A move being streamed: its plan, when it started, when it must have settled."""

    plan: Trajectory
    t0: float
    deadline: float


class Clock(Protocol):
    """What the control loop needs of a clock (the simulator's clocks fit)."""

    def monotonic(self) -> float: ...

    def sleep(self, dt: float) -> None: ...


class SystemClock:
    """Real time."""

    def monotonic(self) -> float:
        return time.monotonic()

    def sleep(self, dt: float) -> None:
        if dt > 0:
            time.sleep(dt)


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


class Gimbal:
    """A three-axis gimbal on a servo bus."""

    def __init__(self, config: GimbalConfig, bus: JointBus, clock: Clock | None = None) -> None:
        self.config = config
        self.bus = bus
        self.model = GimbalModel.from_config(config)
        self.clock: Clock = clock or SystemClock()
        self._period = 1.0 / config.control.rate_hz
        self._hold_tolerance = math.radians(config.control.singular_tolerance_deg)
        self._tolerance = math.radians(config.control.tolerance_deg)
        self._following = math.radians(config.control.following_error_deg)
        self._timer = LoopTimer(config.control.rate_hz)
        self._recorder: Recorder | None = None
        self._record_t0 = 0.0
        self._joints = bus.read_joints(alerts=False)  # a faulted gimbal can still report
        self._goal: Joints = self._joints
        self._velocity: Joints = (0.0, 0.0, 0.0)
        self._rate: tuple[tuple[float, float, float], str, float] | None = None
        self._move: _Move | None = None
        self._torque_on = all(servo.torque_on for servo in bus.telemetry())
        self._profile: str | None = None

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
        """Stop recording and close the bus (idempotent).  Torque is left as it is."""
        self.stop_recording()
        self.bus.close()

    # -- where it is -------------------------------------------------------------

    @property
    def joints(self) -> Joints:
        """The joints as last measured, radians."""
        return self._joints

    @property
    def orientation(self) -> Quaternion:
        """The camera orientation of the measured joints."""
        return self.model.forward(self._joints)

    def status(self) -> GimbalStatus:
        """Read the servos and report where everything is (faults included, not raised)."""
        self._joints = self.bus.read_joints(alerts=False)
        q = self.model.forward(self._joints)
        return GimbalStatus(
            orientation=q, euler=q.as_euler(self.model.sequence.text),
            sequence=self.model.sequence.text,
            joints=dict(zip(self.model.names, self._joints, strict=True)),
            lock_distance=self.model.lock_distance(self._joints),
            servos=self.bus.telemetry(), loop=self._timer.stats(), bus=self.bus.stats)

    # -- planning ------------------------------------------------------------------

    def plan(self, target: Target, *, speed: float | None = None,
             duration: float | None = None, path: str | None = None) -> Trajectory:
        """Plan a move to ``target`` from where the joints are now; nothing moves.

        The plan gives the duration and peak joint rates.  ``speed`` caps the
        camera's angular speed (rad/s), ``duration`` stretches the move,
        ``path`` is auto, orientation or joint (default: the config's).
        """
        start = self.bus.read_joints()
        self._joints = start
        if isinstance(target, JointAngles):
            return plan_joint_move(self.model, start, target.radians, speed=speed,
                                   duration=duration)
        q = target.quaternion(self.model.sequence.text) if isinstance(target, Euler) else target
        return plan_move(self.model, start, q, mode=path or self.config.control.path,
                         speed=speed, duration=duration, hold_tolerance=self._hold_tolerance)

    # -- moving ------------------------------------------------------------------------

    def goto(self, target: Target, *, speed: float | None = None, duration: float | None = None,
             path: str | None = None, wait: bool = True,
             progress: Callable[[float], None] | None = None) -> Trajectory:
        """Move the camera to ``target`` and (by default) wait until it is there.

        With ``wait=False`` the final goal is handed to the servos, whose own
        motion profiles (each joint at its speed and acceleration limit) carry
        out the move while this returns at once.
        """
        plan = self.plan(target, speed=speed, duration=duration, path=path)
        if wait:
            self.execute(plan, progress)
        else:
            self.send(plan)
        return plan

    def send(self, plan: Trajectory) -> None:
        """Hand ``plan``'s final goal to the servos and return at once.

        The servos' own motion profiles, set to the plan's peak speed and
        acceleration of each joint, carry the move out; it survives this process.
        The path is the servos' own (each joint on its own trapezoid).
        """
        self._engage()
        self._use_profile("servo", plan)
        self.bus.write_joints(plan.final)
        self._goal = plan.final

    def jog(self, angle: float, axis: str | Sequence[float] = "pan", *,
            frame: str = "operator", speed: float | None = None, wait: bool = True,
            progress: Callable[[float], None] | None = None) -> Trajectory:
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
        return turned(self.model.forward(self.bus.read_joints()), angle, axis, frame)

    def look_at(self, point: Sequence[float], *, speed: float | None = None,
                duration: float | None = None, wait: bool = True) -> Trajectory:
        """Point the optical axis at ``point`` (base frame, any unit), horizon level."""
        target = look_at_orientation(point, self.model.forward(self.bus.read_joints()))
        return self.goto(target, speed=speed, duration=duration, wait=wait)

    def home(self, *, speed: float | None = None, wait: bool = True,
             progress: Callable[[float], None] | None = None) -> Trajectory:
        """All joints to zero: the camera looks along the base's x axis."""
        return self.goto(JointAngles((0.0, 0.0, 0.0)), speed=speed, wait=wait,
                         progress=progress)

    def play(self, keyframes: Sequence[Keyframe], *, loops: int = 1,
             progress: PlayProgress | None = None) -> Trajectory:
        """Fly through keyframes smoothly (continuous angular velocity), ``loops`` times.

        The camera first moves to the first keyframe by a planned move at the
        keyframe's own time or speed (else the keyframes' default pace); each pass
        then runs the spline through all of them with their times (stretched where
        the joint limits need longer) and dwells.  ``progress(pass, keyframe,
        fraction)`` is called every cycle: pass 0 is the approach, keyframe the index
        of the one the camera heads for, fraction the part of this pass done.
        """
        if not keyframes:
            raise ValueError("no keyframes to play")
        first = keyframes[0]

        def approach(pass_number: int) -> None:
            plan = self.plan(first.orientation, duration=first.time,
                             speed=None if first.time else first.speed or default_speed(
                                 self.model))
            self.execute(plan, progress and (lambda f: progress(pass_number, 0, f)))

        approach(0)
        plan = plan_keyframes(self.model, self._joints, keyframes, self._hold_tolerance)
        times = arrivals(plan, keyframes)
        for n in range(1, loops + 1):
            def report(fraction: float, n: int = n) -> None:
                assert progress is not None
                now = fraction * plan.duration
                progress(n, next((i for i, t in enumerate(times) if t >= now),
                                 len(times) - 1), fraction)

            self.execute(plan, report if progress else None)
            if len(keyframes) > 1 and n < loops:
                approach(n + 1)
        return plan

    def torque(self, on: bool) -> None:
        """Switch every servo's torque on or off (on: holding where each joint is)."""
        self._joints = self.bus.read_joints()
        if on:
            self.bus.write_joints(self._joints)  # no jump to a stale goal
        self.bus.torque(on)
        self._torque_on = on
        self._goal = self._joints
        self._velocity = (0.0, 0.0, 0.0)

    # -- the control loop ------------------------------------------------------------

    def start(self, plan: Trajectory) -> None:
        """Begin streaming ``plan``; the loop (``run_for``, ``wait``) carries it out."""
        self._engage()
        now = self.clock.monotonic()
        self._rate = None
        # A plan starts at rest where the joints were measured, whatever was last sent.
        self._goal = plan.joints[0]
        self._velocity = (0.0, 0.0, 0.0)
        self._move = _Move(plan, now, now + plan.duration + self.config.control.move_timeout_s)

    @property
    def moving(self) -> bool:
        """True while a started move has not yet settled on its goal."""
        return self._move is not None

    def execute(self, plan: Trajectory,
                progress: Callable[[float], None] | None = None) -> None:
        """Stream a planned move and wait until the servos settle on its goal.

        ``progress`` is called every cycle with the fraction of the planned
        time gone.  Raises MoveTimeoutError when the servos do not settle
        within the move timeout, and the bus's error after a controlled stop
        on any fault or Ctrl-C.
        """
        self.start(plan)
        self.wait(progress)

    def wait(self, progress: Callable[[float], None] | None = None) -> None:
        """Run the loop until the started move has settled."""
        self._loop(lambda: self._move is not None, progress)

    def jog_rate(self, rate: Sequence[float], *, frame: str = "camera",
                 timeout: float = 0.3) -> None:
        """Turn the camera at ``rate`` (rad/s about x, y, z) while the loop runs.

        The command lapses on its own ``timeout`` seconds after it was given,
        and the joints then slow to a stop, so a lost client cannot leave the
        gimbal turning.  A joint limit stops the turn without winding up.
        """
        if frame not in ("camera", "base"):
            raise ValueError(f"unknown frame {frame!r}: use camera or base")
        wx, wy, wz = (float(v) for v in rate)
        self._move = None
        self._rate = ((wx, wy, wz), frame, self.clock.monotonic() + timeout)

    def run_for(self, seconds: float) -> None:
        """Run the control loop for ``seconds``: a started move, a rate jog, or holding."""
        end = self.clock.monotonic() + seconds
        self._loop(lambda: self.clock.monotonic() < end)

    def stop(self) -> None:
        """Decelerate every joint to a standstill within its acceleration limit.

        A move the servos carry out themselves (``wait=False``) is braked too:
        each joint's goal becomes the point where it can stop.
        """
        self._move = None
        self._rate = None
        if self._velocity == (0.0, 0.0, 0.0):
            self._brake_servos()
            return
        for goal in self._stopping_goals():
            self._cycle(goal, self.model.forward(goal))
            self._sleep_until(self.clock.monotonic() + self._period)
        self._velocity = (0.0, 0.0, 0.0)

    # -- telemetry ---------------------------------------------------------------------

    def record(self, path: str | Path) -> None:
        """Write one row per control cycle to ``path`` (.csv, or JSON lines)."""
        self.stop_recording()
        self._recorder = Recorder(path, self.model.names, self.bus.health)
        self._record_t0 = self.clock.monotonic()

    def stop_recording(self) -> None:
        """Close the telemetry file, if any."""
        if self._recorder is not None:
            self._recorder.close()
            self._recorder = None

    # -- internals ---------------------------------------------------------------------

    def _cycle(self, goal: Joints, meant: Quaternion) -> Joints:
        """One control cycle: write the goals, read the positions, check, record."""
        now = self.clock.monotonic()
        self._timer.tick(now)
        measured = self.bus.cycle(goal)
        self._velocity = ((goal[0] - self._goal[0]) / self._period,
                          (goal[1] - self._goal[1]) / self._period,
                          (goal[2] - self._goal[2]) / self._period)
        self._goal = goal
        self._joints = measured
        for name, g, m in zip(self.model.names, goal, measured, strict=True):
            if abs(g - m) > self._following:
                axis = self.config.axes[self.model.names.index(name)]
                raise ServoFaultError(
                    f"{name} (servo {axis.servo.id}) lags its goal by "
                    f"{math.degrees(abs(g - m)):.1f}° (more than the "
                    f"{self.config.control.following_error_deg:g}° allowed)",
                    servo_id=axis.servo.id, axis=name, bits=("following error",))
        if self._recorder is not None:
            error = self.model.forward(measured).angle_to(meant)
            self._recorder.write(now - self._record_t0, meant, goal, measured, error,
                                 self.model.lock_distance(measured))
        return measured

    def _loop(self, running: Callable[[], bool],
              progress: Callable[[float], None] | None = None) -> None:
        """Cycle at the loop rate while ``running()``; guarded by the controlled stop."""
        self._engage()
        self._timer.restart()
        start = self.clock.monotonic()
        with self._guarded():
            k = 0
            while running():
                self._step()
                if progress is not None and self._move is not None:
                    move = self._move
                    progress(min(1.0, (self.clock.monotonic() - move.t0) / max(
                        move.plan.duration, 1e-9)))
                k += 1
                self._sleep_until(start + k * self._period)

    def _step(self) -> None:
        """One cycle of whatever drives the joints: a move, a rate jog, or holding."""
        move = self._move
        if move is None:
            goal = self._rate_goal()
            self._cycle(goal, self.model.forward(goal))
            return
        t = self.clock.monotonic() - move.t0
        measured = self._cycle(move.plan.sample(t), move.plan.orientation(t))
        if t < move.plan.duration:
            return
        final = move.plan.final
        off = max(abs(a - b) for a, b in zip(measured, final, strict=True))
        if off <= self._tolerance:
            self._move = None
            self._velocity = (0.0, 0.0, 0.0)
        elif self.clock.monotonic() >= move.deadline:
            self._move = None
            worst = max(range(3), key=lambda i: abs(measured[i] - final[i]))
            raise MoveTimeoutError(
                f"{self.model.names[worst]} did not reach its goal within "
                f"{self.config.control.move_timeout_s:g} s after the move "
                f"(off by {math.degrees(off):.2f}°)")

    def _brake_servos(self) -> None:
        """Goals where each joint, moving on its own profile, can come to rest."""
        goals = []
        for servo, joint in zip(self.bus.telemetry(), self.model.joints, strict=True):
            v = servo.velocity_rad_s
            goals.append(_clamp(servo.position_rad + v * abs(v) / (2 * joint.max_accel),
                                joint.min_rad, joint.max_rad))
        self.bus.write_joints(goals)
        self._goal = (goals[0], goals[1], goals[2])

    def _engage(self) -> None:
        """Torque on before a move, if it is off, and the servos set for streaming."""
        if not self._torque_on:
            self.torque(True)
        self._use_profile("stream")

    def _use_profile(self, kind: str, plan: Trajectory | None = None) -> None:
        """Set the servos' own motion profile for how the next move is carried out.

        Streaming: a velocity cap a little above the joint limit as a safety net,
        no servo-side acceleration ramp (the planner already shapes it, and a
        second ramp would lag).  A servo-run move: each joint's peak speed and
        acceleration in ``plan`` (so a slower plan stays slow), never above its limits.
        """
        if kind == "stream" and self._profile == kind:
            return
        speeds = [j.max_speed for j in self.model.joints]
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

    def _sleep_until(self, t: float) -> None:
        self.clock.sleep(t - self.clock.monotonic())

    @contextmanager
    def _guarded(self) -> Iterator[None]:
        """Run a loop; on Ctrl-C or a bus fault, stop every axis first, then re-raise."""
        try:
            yield
        except KeyboardInterrupt:
            self.bus.recover()  # the interrupt may have cut a transaction short
            try:
                self.stop()
            except GimbalError:
                self._emergency_stop()
            raise
        except (BusError, MoveTimeoutError):
            self.bus.recover()
            self._emergency_stop()
            raise

    def _emergency_stop(self) -> None:
        """Decelerate what still answers, writing goals only (a servo may be gone)."""
        self._move = None
        for goal in self._stopping_goals():
            try:
                self.bus.write_joints(goal)
            except BusError:
                break
            self._goal = goal
            self._sleep_until(self.clock.monotonic() + self._period)
        self._velocity = (0.0, 0.0, 0.0)
        self._rate = None

    def _stopping_goals(self) -> list[Joints]:
        """Goals, a cycle apart, that bring the commanded joints from their velocity to rest."""
        pos, vel = self._goal, self._velocity
        accel = [j.max_accel for j in self.model.joints]
        stop_time = max(abs(v) / a for v, a in zip(vel, accel, strict=True))
        goals: list[Joints] = []
        t = self._period
        while True:
            p = [_clamp(_braked(p0, v, a, t), j.min_rad, j.max_rad)
                 for p0, v, a, j in zip(pos, vel, accel, self.model.joints, strict=True)]
            goals.append((p[0], p[1], p[2]))
            if t >= stop_time:
                return goals
            t += self._period

    def _rate_goal(self) -> Joints:
        """The next goal of a rate jog: the commanded turn, slowed to the joint limits."""
        if self._rate is None:
            return self._goal
        (wx, wy, wz), frame, lapse = self._rate
        if self.clock.monotonic() > lapse:
            # Lapsed: slow to a stop within the acceleration limits.
            goals = self._stopping_goals()
            if len(goals) <= 1:
                self._rate = None
            return goals[0]
        dt = self._period
        spin = math.sqrt(wx * wx + wy * wy + wz * wz)
        if spin == 0.0:
            return self._goal
        turn = Quaternion.from_axis_angle((wx, wy, wz), spin * dt)
        now = self.model.forward(self._goal)
        target = now * turn if frame == "camera" else turn * now
        try:
            wanted = self.model.solve(target, self._goal, tolerance=self._hold_tolerance)
        except ValueError:
            wanted = self._goal  # at a limit: stop there instead of winding up
        goal = []
        for g, w, v, j in zip(self._goal, wanted, self._velocity, self.model.joints,
                              strict=True):
            rate = max(-j.max_speed, min(j.max_speed, (w - g) / dt))
            rate = max(v - j.max_accel * dt, min(v + j.max_accel * dt, rate))
            # No faster than the joint can still brake, a cycle at a time, before its limit.
            rate = min(rate, _braking_rate(j.max_rad - g, j.max_accel, dt))
            rate = max(rate, -_braking_rate(g - j.min_rad, j.max_accel, dt))
            goal.append(_clamp(g + rate * dt, j.min_rad, j.max_rad))
        return goal[0], goal[1], goal[2]


def _braking_rate(distance: float, accel: float, dt: float) -> float:
    """The fastest rate from which steps of ``dt``, each ``accel * dt`` slower, stop
    within ``distance`` (v²/2a + v dt/2 <= distance)."""
    if distance <= 0.0:
        return 0.0
    return accel * (math.sqrt(0.25 * dt * dt + 2.0 * distance / accel) - 0.5 * dt)


def _braked(position: float, velocity: float, accel: float, t: float) -> float:
    """Where a joint is ``t`` s into braking at ``accel`` from ``velocity`` (then at rest)."""
    t = min(t, abs(velocity) / accel)
    return position + velocity * t - 0.5 * math.copysign(accel, velocity) * t * t


def _clamp(value: float, lo: float, hi: float) -> float:
    return lo if value < lo else hi if value > hi else value
