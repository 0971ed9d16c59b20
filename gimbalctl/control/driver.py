"""What the Gimbal is told, carried out in whichever mode drives the joints.

The Gimbal's verbs come here once the control loop exists: a plan started on the loop
(run by the caller or in the background) or handed to the servos, a setpoint or a
rate tracked, a stop, the loop run for a while, a keyframe run.  The execution mode
itself is the servo side's (gimbalctl.control.servos).
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable, Iterator, Sequence

from gimbalctl.bus.joints import JointBus, ServoStatus
from gimbalctl.config.rig import ControlConfig, StabiliseConfig
from gimbalctl.control.background import BackgroundLoop
from gimbalctl.control.clock import Clock
from gimbalctl.control.loop import Controller
from gimbalctl.control.servos import Mode, ServoSide
from gimbalctl.errors import UnreachableError
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.motion import keyframes as runs
from gimbalctl.motion.planning import aimed_from, plan_to
from gimbalctl.motion.tracking import Setpoint
from gimbalctl.motion.trajectory import JointState, Plan
from gimbalctl.orientation.targets import Euler, JointAngles, LookAt, Rate, Setpointable, Target

Progress = Callable[[float], None]


class Driver:
    """The control loop, the servo side and a background loop of one gimbal."""

    def __init__(self, model: GimbalModel, bus: JointBus, config: ControlConfig,
                 clock: Clock, servos: Sequence[ServoStatus],
                 stabilise: StabiliseConfig | None = None) -> None:
        self.model = model
        self.config = config
        joints, _ = bus.joints_of(servos)
        self.control = Controller(model, bus, config, clock, JointState(joints), stabilise)
        self.servos = ServoSide(model, bus, self.control, servos)
        self.background: BackgroundLoop | None = None
        self._planned: tuple[Plan, float] | None = None  # the last plan, and when
        self._hold = math.radians(config.singular_tolerance_deg)

    @property
    def clock(self) -> Clock:
        return self.control.clock

    @property
    def _elsewhere(self) -> bool:
        """True when a background loop runs and this is not its thread: wait for it to do
        the cycling (its own thread, running a job between cycles, cycles itself)."""
        return self.background is not None and not self.background.here

    # -- moves -------------------------------------------------------------------------

    def plan(self, target: Target, speed: float | None, duration: float | None,
             path: str | None) -> Plan:
        """A move to ``target`` from the joints' state now (see ``Gimbal.plan``)."""
        now = self.clock.monotonic()
        start = self._framed(self.servos.start_state(), now)
        goal = aimed_from(self.model, target, start.position)
        plan = plan_to(self.model, start, goal, mode=path or self.config.path,
                       hold_tolerance=self._hold, speed=speed, duration=duration)
        self._planned = (plan, now)
        return plan

    def _framed(self, start: JointState, now: float) -> JointState:
        """Where a move planned at ``now`` starts from: ``start``, or while stabilising the
        joints that would put the camera where it is in the stabiliser's frame, at rest
        (the move is a path in that frame: see gimbalctl.control.loop)."""
        stabiliser = self.control.stabiliser
        with self.control.lock:
            if not stabiliser.active(now):
                return start
            framed = stabiliser.to_frame(self.model.forward(start.position), now)
        try:
            return JointState(self.model.solve(framed, start.position, tolerance=self._hold))
        except UnreachableError:  # outside the joints' limits: from the base's joints
            return JointState(start.position)

    def carry_out(self, plan: Plan, wait: bool, progress: Progress | None) -> None:
        """Carry ``plan`` out: waited for, or handed to the background loop or the servos."""
        if wait:
            self._start(plan)
            self._wait(progress)
        elif self.servos.looping:
            self._start(plan)
        else:
            self.servos.hand_over(plan)

    def play(self, keyframes: Sequence[runs.Keyframe], loops: int,
             progress: runs.PlayProgress | None) -> Plan:
        """A keyframe run (see ``Gimbal.play``): its legs in order, each waited for."""
        through: Plan | None = None
        for leg in runs.legs(keyframes, loops):
            if leg.through:
                if through is None:  # from the first keyframe, where every approach ends
                    through = runs.plan_keyframes(self.model, self.control.state.position,
                                                  keyframes, self._hold)
                plan = through
            else:
                duration, speed = runs.approach_pace(self.model, keyframes[0])
                plan = self.plan(keyframes[0].orientation, speed, duration, None)
            self.carry_out(plan, True, runs.leg_progress(leg, plan, keyframes, progress))
        assert through is not None
        return through

    def _start(self, plan: Plan) -> None:
        self.raise_loop_error()
        self.servos.engage()
        planned = self._planned
        # A plan from a moving start is timed from when that motion was measured (it went
        # on meanwhile); one from rest starts now, whatever setting the servos took.
        moving = planned is not None and planned[0] is plan and not plan.state(0.0).at_rest
        t0 = planned[1] if moving and planned is not None else self.clock.monotonic()
        self.control.begin(plan, t0)

    def _wait(self, progress: Progress | None) -> None:
        """Until the move has settled: the loop run here, or a background loop watched."""
        control = self.control
        if self.background is not None and self._elsewhere:
            while control.moving and self.background.alive and self.background.error is None:
                control.clock.sleep(control.period)  # a look per cycle, on the loop's clock
            self.raise_loop_error()
            return
        self.servos.engage()
        control.run(lambda: control.moving, progress)

    # -- setpoints and rates -----------------------------------------------------------

    def follow(self, target: Setpointable | Rate, angular_velocity: Sequence[float] | None,
               frame: str, timeout: float | None) -> bool:
        """Track ``target`` or turn at a Rate (see ``Gimbal.follow``)."""
        self.raise_loop_error()
        now = self.clock.monotonic()
        if isinstance(target, Rate):
            return self._rate(target, now)
        # (A point to look at from where the joints are now, as a move's: ``aimed_from``.)
        goal = (aimed_from(self.model, target, self.control.current(now).position)
                if isinstance(target, LookAt) else target)
        if isinstance(goal, Euler):
            q = goal.quaternion(self.model.sequence.text)
        elif isinstance(goal, JointAngles):
            q = self.model.forward(self.model.goal_of(goal.radians))
        else:
            q = goal
        setpoint = Setpoint.make(q, angular_velocity, frame, now, self._lapse(timeout)).after(
            self.control.setpoint)
        if self.model.two_axis:
            setpoint = setpoint.pointing()
        self._start_streaming()
        self.control.follow(setpoint)
        return True

    def _rate(self, rate: Rate, now: float) -> bool:
        """Turn at ``rate`` from the reference orientation of the running one (if in the
        same frame), else from the commanded joints; a renewal only extends that one."""
        running = self.control.rate_reference()
        same = running is not None and running.frame == rate.frame
        if rate.renewal:
            if running is None or not same or running.rate != rate.rate:
                return False
            if running.lapses >= now + rate.timeout:
                return True
        if running is not None and same:
            start = running.at(now)
        else:
            start = self.model.forward(self.control.current(now).position)
        setpoint = Setpoint.make(start, rate.rate, rate.frame, now, self._lapse(rate.timeout))
        self._start_streaming()
        self.control.follow(setpoint, integrate=True)
        return True

    def _lapse(self, timeout: float | None) -> float:
        value = self.config.follow_timeout_s if timeout is None else timeout
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"a setpoint timeout must be a positive number of seconds, "
                             f"not {value}")
        return value

    def _start_streaming(self) -> None:
        """Before tracking: the servos' own move (if any) taken over, servos set to stream."""
        if not self.control.busy:
            self.servos.start_state()
        self.servos.engage()

    # -- stopping and running ----------------------------------------------------------

    def stop(self) -> None:
        """Brake every joint to a standstill (see ``Gimbal.stop``)."""
        control = self.control
        if self.background is not None and self._elsewhere:
            control.brake()
            while control.moving and self.background.alive:
                control.clock.sleep(control.period)
        else:
            if self.servos.mode is Mode.SERVOS and not control.busy:
                self.servos.start_state()  # their measured motion, to brake from
            if control.current().at_rest and not control.busy:
                return
            self.servos.engage()
            control.stop()
        self.raise_loop_error()

    def step(self, seconds: float, interrupt: threading.Event | None) -> None:
        """Run the loop for ``seconds`` (see ``Gimbal.step``)."""
        control = self.control
        self.servos.engage(Mode.BACKGROUND if self.background is not None else Mode.STEPPED)
        end = self.clock.monotonic() + seconds
        first = control.timer.cycles + 1

        def running() -> bool:
            if interrupt is not None and interrupt.is_set() and control.timer.cycles >= first:
                return False
            return self.clock.monotonic() < end
        control.run(running, continuing=True)

    @contextlib.contextmanager
    def running(self, between: Callable[[], None] | None, cycling: Callable[[], bool] | None,
                on_fault: Callable[[Exception], None] | None,
                wake: threading.Event | None) -> Iterator[BackgroundLoop]:
        """The loop in a thread of its own while the block runs (see ``Gimbal.running``)."""
        if self.background is not None:
            raise RuntimeError("the control loop already runs in the background")
        self.servos.enter(Mode.BACKGROUND)  # torque as it is: the first cycle engages
        self.background = loop = BackgroundLoop(self.step, self.clock, cycling=cycling,
                                                on_fault=on_fault, between=between, wake=wake)
        loop.start()
        try:
            yield loop
        finally:
            self.end_background()
        if (error := loop.take_error()) is not None:
            raise error

    def end_background(self) -> None:
        """Brake, then end the background loop, if one runs."""
        loop = self.background
        if loop is None:
            return
        loop.close(self.control.brake, lambda: self.control.moving)
        self.background = None  # (only now: until the thread ends, commands go to it)
        self.servos.enter(Mode.IDLE)

    def raise_loop_error(self) -> None:
        """Raise the fault that stopped the background loop's cycling (once)."""
        if self.background is not None and (error := self.background.take_error()) is not None:
            raise error
