"""The control loop on measured time: moves, streamed setpoints, rate commands, braking.

Each cycle reads the positions, then at once writes one set of goals.  Every
goal is the state of what drives the joints at the *measured* time of the
write (a plan sampled at its elapsed time, or a tracking step over the real
time since the previous write), so a late cycle, a retried reply or a stall
never makes a goal jump faster than the joints may move, and the commanded
velocity is always the real one.  A stop brakes from that commanded motion in
real time, so it ends within v²/2a (plus a cycle) at any link latency.

The goals are worked out while the positions are on the wire, for the time the
write is expected (as long after the cycle's start as the last write came), so
between the reply and the write there is only the write; the positions are
checked (following error, arrival) while the goals are on the wire.  They are
written only if nothing changed what drives the joints meanwhile and the
write comes so near that time that no joint can have moved a tenth of a
servo tick from them; else they are worked out again at the write.

The loop runs in the thread that calls ``run`` (the caller's, or a background loop's:
``background``).  Commands (``begin``, ``follow``, ``brake``) may come from any thread:
they only swap what drives the joints, under a lock.

On a moving base with a fresh attitude feed (``base``; see gimbalctl.motion.stabilise)
every target is held in the stabiliser's frame: each cycle it is turned into the base
at the base's attitude then, and tracked as a streamed target whose turning (the
feed-forward) is its own and the base's together: a setpoint, a planned move (its path
taken as the target's), and the orientation held between them.  A stop still brakes
the joints; the hold then goes on from where they stopped.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace

from gimbalctl.bus.base import SyncWrite
from gimbalctl.bus.joints import JointBus
from gimbalctl.config.rig import ControlConfig, StabiliseConfig
from gimbalctl.control.clock import Clock
from gimbalctl.control.telemetry import LoopTimer
from gimbalctl.errors import (
    BusError,
    GimbalError,
    MoveTimeoutError,
    ServoFaultError,
    UnreachableError,
)
from gimbalctl.mechanism.kinematics import GimbalModel, Joints
from gimbalctl.motion import braking, trajectory
from gimbalctl.motion.passage import Passage
from gimbalctl.motion.stabilise import Stabiliser
from gimbalctl.motion.tracking import Setpoint, Vector, joint_target, turning
from gimbalctl.motion.trajectory import JointState, Plan
from gimbalctl.orientation.quaternion import Quaternion

_STALL = 3.0  # a gap between writes this many usual cycles long is a stall
# Goals worked out ahead are written only if the write comes so near the time they were
# worked out for that no joint can have moved more than this fraction of a servo tick from
# them in between; otherwise they are worked out again.
_AHEAD_TICKS = 0.1
# A joint's goal this far from its last went round the back of a limit (a turn that meets
# the pan's -180° comes out at +180°): a rate command stops at the limit instead.
_WRAP = 1.5 * math.pi
_TURN_AHEAD_S = 0.01  # the step over which a stabilised target's turning is taken


@dataclass(frozen=True, slots=True)
class _Moving:
    """A planned move: started at ``t0``, must have settled by ``deadline``."""

    plan: Plan
    t0: float
    deadline: float


@dataclass(frozen=True, slots=True)
class _Braking:
    """A stop in progress; no joint goes past ``target`` (the braked move's goal)."""

    plan: Plan
    t0: float
    start: Joints
    target: Joints | None


@dataclass(frozen=True, slots=True)
class _Following:
    """A streamed setpoint; ``integrate``: a rate command whose reference moves on."""

    setpoint: Setpoint
    integrate: bool
    last: Joints | None = None  # the last reachable joint target
    passage: Passage | None = None  # how the stream passes the lock


Drive = _Moving | _Braking | _Following
CycleHook = Callable[[float, Quaternion, Joints, Joints], None]
"""(time, the orientation meant, the goals written, the joints measured) of a cycle."""


@dataclass(frozen=True, slots=True)
class _Ahead:
    """A cycle's goals, worked out while its positions were on the wire: for a write at
    ``t``, from ``state`` under ``drive``, which they turn into ``then``."""

    t: float
    drive: Drive | None
    state: JointState
    then: Drive | None
    want: JointState
    meant: Quaternion
    goals: SyncWrite  # ``want``'s positions, checked against the limits and encoded
    slack: float  # how far from ``t`` the write may come (see Controller._slack)


class Controller:
    """Drives the joints of ``bus`` cycle by cycle; thread-safe commands."""

    def __init__(self, model: GimbalModel, bus: JointBus, control: ControlConfig,
                 clock: Clock, start: JointState,
                 stabilise: StabiliseConfig | None = None) -> None:
        self.model = model
        self.bus = bus
        self.clock = clock
        self.period = 1.0 / control.rate_hz
        self.timer = LoopTimer(control.rate_hz)
        self.lock = threading.RLock()  # commands and the state they read
        self.bus_lock = threading.RLock()  # one transaction at a time on the port
        self.on_cycle: CycleHook | None = None  # told of every cycle (a recording)
        self._control = control
        self._hold = math.radians(control.singular_tolerance_deg)
        self._tolerance = math.radians(control.tolerance_deg)
        self._following = math.radians(control.following_error_deg)
        self.state = start
        self.measured: Joints = start.position
        # The last goals written, oldest first: a sync write has no reply, so a lost one
        # leaves the servo on the goal before it.
        self._given: tuple[Joints, ...] = (start.position,) * 3
        self._drive: Drive | None = None
        self._ahead: _Ahead | None = None
        self._tick_rad = tuple(math.radians(axis.servo.servo_model.deg_per_tick)
                               for axis in bus.config.axes)
        self._last_write: float | None = None
        self._usual_dt = self.period  # seconds between writes, smoothed: see _wait_out_stall
        self._due: float | None = None  # when the next cycle was due as the last run ended
        self._lag = 0.0  # how long after its cycle began the last write went out
        self._resumed = False  # the loop (re)started since the last write: see _wait_out_stall
        self.stabiliser = Stabiliser(stabilise or StabiliseConfig(), rolls=not model.two_axis)
        self._held: Quaternion | None = None  # the orientation held (stabiliser's frame)
        self._hold_passage = Passage()  # how a stabilised hold or move passes the lock

    # -- commands (any thread) --------------------------------------------------------

    @property
    def busy(self) -> bool:
        """True while a move, a stop or a streamed setpoint drives the joints."""
        return self._drive is not None

    @property
    def moving(self) -> bool:
        """True while a planned move or a stop has not yet settled."""
        return isinstance(self._drive, _Moving | _Braking)

    @property
    def progress(self) -> float:
        """The fraction of the planned move's time gone (1 when none)."""
        drive = self._drive
        if not isinstance(drive, _Moving):
            return 1.0
        return min(1.0, (self.clock.monotonic() - drive.t0) / max(drive.plan.duration, 1e-9))

    @property
    def setpoint(self) -> Setpoint | None:
        """The setpoint (or rate command's reference) being tracked, if any."""
        drive = self._drive
        return drive.setpoint if isinstance(drive, _Following) else None

    def current(self, now: float | None = None) -> JointState:
        """The commanded state at ``now``: where a new move must start from."""
        with self.lock:
            drive = self._drive
            t = self.clock.monotonic() if now is None else now
            if isinstance(drive, _Braking) or (isinstance(drive, _Moving)
                                               and not self.stabiliser.active(t)):
                return drive.plan.state(t - drive.t0)
            return self.state

    def reset(self, position: Joints, velocity: Joints = trajectory.ZERO) -> None:
        """Forget what drove the joints: they are at ``position`` (measured), moving so."""
        with self.lock:
            self._drive = None
            self._held = None
            self.state = JointState(position, velocity)
            self.measured = position
            self._given = (position,) * 3

    def begin(self, plan: Plan, t0: float) -> None:
        """Carry out ``plan``, which starts from the state at time ``t0``."""
        with self.lock:
            self._drive = _Moving(plan, t0, t0 + plan.duration + self._control.move_timeout_s)
            self._held = None

    def follow(self, setpoint: Setpoint, *, integrate: bool = False) -> None:
        """Track ``setpoint`` (replacing whatever drives the joints)."""
        with self.lock:
            drive = self._drive
            last, passage = ((drive.last, drive.passage) if isinstance(drive, _Following)
                             else (None, None))
            self._drive = _Following(setpoint, integrate, last, passage)
            self._held = None

    def base(self, attitude: Quaternion, rate: Vector | None, stamp: float) -> bool:
        """A sample of the base's attitude in the earth frame at ``stamp`` (this clock),
        turning at ``rate`` (rad/s about the earth's axes; None: from the samples); False
        for one no newer than the last."""
        with self.lock:
            return self.stabiliser.add(attitude, rate, stamp)

    def stabilise(self, enabled: bool | None = None, yaw: str | None = None) -> None:
        """Switch stabilising on or off, yaw to "follow" or "lock" (None: as it is); the
        orientation held stays where it is."""
        with self.lock:
            now = self.clock.monotonic()
            held = None if self._held is None else self.stabiliser.to_base(self._held, now)
            self.stabiliser.switch(enabled, yaw)
            self.stabiliser.update(now)
            if held is not None:
                self._held = self.stabiliser.to_frame(held, now)

    def rate_reference(self) -> Setpoint | None:
        """The running rate command, if one drives the joints."""
        drive = self._drive
        return drive.setpoint if isinstance(drive, _Following) and drive.integrate else None

    def brake(self) -> None:
        """Stop every joint from its commanded motion, as fast as its limits allow."""
        with self.lock:
            drive = self._drive
            if isinstance(drive, _Braking):
                return
            t0 = self._last_write if self._last_write is not None else self.clock.monotonic()
            state = self.current(t0) if isinstance(drive, _Moving) else self.state
            target = (drive.plan.final if isinstance(drive, _Moving)
                      and not self.stabiliser.active(t0) else None)  # (a stabilised move's
            # plan is of the frame's joints, not the base's: no joint goal to stop short of)
            self._held = None  # held anew where the brake leaves the joints
            if state.at_rest:
                self._drive = None
                return
            self._drive = _Braking(trajectory.braking(self.model, state), t0,
                                   state.position, target)

    # -- the loop ----------------------------------------------------------------------

    def cycle(self) -> Joints:
        """One control cycle: positions read; the goals at the measured time, written."""
        with self.bus_lock:
            began = self.clock.monotonic()
            measured = self.bus.read_joints(meanwhile=lambda: self._on_the_wire(began))
            with self.lock:
                # Never before the last write's time: goals worked out ahead may have put it
                # up to their slack past the clock (see _planned and _slack).
                written = self.clock.monotonic()
                if self._last_write is not None and written < self._last_write:
                    written = self._last_write
                self._wait_out_stall(written)
                now, want, meant, goals = self._planned(written)
            self.bus.write_joints(want.position if goals is None else goals)
            self._lag = written - began
            with self.lock:
                self._check_following(measured)
                self._given = (*self._given[1:], want.position)
                self.state = want
                self._last_write = now
                self.measured = measured
                self._settle(measured, now)
            if self.on_cycle is not None:
                self.on_cycle(now, meant, want.position, measured)
            return measured

    def run(self, running: Callable[[], bool],
            progress: Callable[[float], None] | None = None, *,
            continuing: bool = False) -> None:
        """Cycle at the loop rate while ``running()``; a controlled stop on any fault.

        ``continuing``: this run goes on from the last one (the loop driven in stretches,
        ``Gimbal.step``), so the time between them counts in the loop's periods; else
        the loop paused between moves, and that pause is no period."""
        if not continuing:
            self.timer.restart()
        with self.lock:
            self._resumed = True
        next_t = self.clock.monotonic()
        if continuing and self._due is not None and next_t - self._due < self.period:
            next_t = self._due  # on the last run's schedule: what ran between is no drift
        try:
            while running():
                self.cycle()
                if progress is not None and isinstance(self._drive, _Moving):
                    progress(self.progress)
                next_t += self.period
                now = self.clock.monotonic()
                if next_t < now - self.period:
                    next_t = now  # late (a stall): carry on from now, no burst
                self.clock.sleep(next_t - now)
            self._due = next_t
        except KeyboardInterrupt:
            self.bus.recover()  # the interrupt may have cut a transaction short
            try:
                self.stop()
            except GimbalError:
                self.emergency_stop()
            raise
        except (BusError, MoveTimeoutError):
            self.bus.recover()
            self.emergency_stop()
            raise

    def stop(self) -> None:
        """Brake to a standstill, cycling (writes and reads) until every joint is at rest."""
        self.brake()
        next_t = self.clock.monotonic()
        while self.moving:
            self.cycle()
            next_t += self.period
            self.clock.sleep(next_t - self.clock.monotonic())

    def emergency_stop(self) -> None:
        """Brake what still answers, writing goals only (a servo may be gone)."""
        self.brake()
        while True:
            with self.lock:
                drive = self._drive
                if not isinstance(drive, _Braking):
                    break
                now = self.clock.monotonic()
                want, _ = self._next(now)
            try:
                with self.bus_lock:
                    self.bus.write_joints(want.position)
            except BusError:
                break
            with self.lock:
                self.state = want
                self._last_write = now
                if now - drive.t0 >= drive.plan.duration:
                    self._drive = None
            self.clock.sleep(self.period)
        with self.lock:
            self._drive = None
            self.state = braking.at_rest(self.state.position)

    # -- internals ---------------------------------------------------------------------

    def _wait_out_stall(self, now: float) -> None:
        """After a stall (a retried reply, a lost frame, a starved thread, a pause between
        two runs of the loop) what drives the joints goes on from where it was, one usual
        cycle further, not from where the clock has got to: the servos had no new goal
        meanwhile, so a planned move or stop waits for them instead of leaping ahead, and a
        tracking step covers one usual cycle.  What is usual follows the link, so a link
        that is slow throughout still runs on the clock (its cycles are long, not stalled);
        a pause between two runs of the loop says nothing of the link and is not learnt."""
        if self._last_write is None:
            return
        drive = self._drive
        since = self._last_write
        if isinstance(drive, _Moving | _Braking):
            since = max(since, drive.t0)  # no goal of a drive is overdue before it began
        dt, usual = now - since, self._usual_dt
        if not self._resumed:
            self._usual_dt = 0.8 * usual + 0.2 * dt
        self._resumed = False
        if dt <= _STALL * usual:
            return
        shift = dt - usual
        if isinstance(drive, _Moving):
            self._drive = replace(drive, t0=drive.t0 + shift, deadline=drive.deadline + shift)
        elif isinstance(drive, _Braking):
            self._drive = replace(drive, t0=drive.t0 + shift)
        self._last_write = now - usual  # a tracking step (``_dt``) covers one usual cycle
        self._ahead = None  # worked out for the stalled timing

    def _planned(self, now: float) -> tuple[float, JointState, Quaternion, SyncWrite | None]:
        """The time of this write and the goals to write then, inside the joint limits: the
        goals worked out ahead, their time and their packet, if nothing has changed since
        and that time is near enough to now (``_slack``); else ``now`` and the goals at
        ``now`` (no packet yet)."""
        ahead, self._ahead = self._ahead, None
        if (ahead is not None and ahead.drive is self._drive and ahead.state is self.state
                and abs(now - ahead.t) <= ahead.slack):
            self._drive = ahead.then
            return ahead.t, ahead.want, ahead.meant, ahead.goals
        return (now, *self._limited(now), None)

    def _limited(self, now: float) -> tuple[JointState, Quaternion]:
        """``_next(now)``, each joint kept inside its limits and able to stop before them."""
        want, meant = self._next(now)
        return braking.within_limits(want, self.model.joints, self.period), meant

    def _on_the_wire(self, began: float) -> None:
        """What a cycle begun at ``began`` does while the positions are on the wire: count
        it in the loop's statistics, and work out its goals (``_work_ahead``) for as long
        after ``began`` as the last write came after its cycle's start."""
        self.timer.tick(began)
        self._work_ahead(began + self._lag)

    def _work_ahead(self, t: float) -> None:
        """While the positions are on the wire, work out the goals of the write expected at
        ``t``; what drives the joints stays as it is until they are used (``_planned``)."""
        with self.lock:
            drive = self._drive
            try:
                want, meant = self._limited(t)
                goals: SyncWrite | None = self.bus.goals(want.position)
            except Exception:  # worked out again at the write, and raised then
                goals = None
            then, self._drive = self._drive, drive
            if goals is not None:
                self._ahead = _Ahead(t, drive, self.state, then, want, meant, goals,
                                     self._slack(want))

    def _slack(self, state: JointState) -> float:
        """How far from the time of ``state`` a write of it may come: the time in which no
        joint, at its speed then and changing speed as fast as it may, moves more than
        _AHEAD_TICKS of a servo tick (|v| t + a t² / 2 <= that).  (A head's free roll
        has no servo, no ticks.)"""
        slack, driven = math.inf, self.model.driven
        for v, tick, joint in zip(state.velocity[:driven], self._tick_rad,
                                  self.model.joints[:driven], strict=True):
            room, speed = _AHEAD_TICKS * tick, abs(v)
            slack = min(slack, 2.0 * room / (speed + math.sqrt(speed * speed
                                                                + 2.0 * joint.max_accel * room)))
        return slack

    def _dt(self, now: float) -> float:
        return self.period if self._last_write is None else max(now - self._last_write, 0.0)

    def _next(self, now: float) -> tuple[JointState, Quaternion]:
        """What the joints should be doing at ``now``, and the orientation that means."""
        drive = self._drive
        stabiliser = self.stabiliser
        stabiliser.update(now)
        if isinstance(drive, _Moving):
            t = now - drive.t0
            if stabiliser.active(now):
                plan, t0 = drive.plan, drive.t0
                return self._held_in_frame(lambda u: plan.orientation(u - t0), now)
            return drive.plan.state(t), drive.plan.orientation(t)
        if isinstance(drive, _Braking):
            state = drive.plan.state(now - drive.t0)
            if drive.target is not None:
                state = braking.short_of(state, drive.start, drive.target)
            return state, self.model.forward(state.position)
        if isinstance(drive, _Following):
            return self._tracking(drive, now)
        if stabiliser.active(now):
            if self._held is None:
                self._held = stabiliser.to_frame(self.model.forward(self.state.position), now)
            held = self._held
            return self._held_in_frame(lambda u: held, now)
        self._held = None
        state = braking.at_rest(self.state.position)
        return state, self.model.forward(state.position)

    def _in_base(self, target_at: Callable[[float], Quaternion], now: float,
                 lapses: float) -> Setpoint:
        """The setpoint in the base of a target in the stabiliser's frame (``target_at``:
        where it is at a time), turning as the target and the base do together."""
        stabiliser = self.stabiliser
        here = stabiliser.to_base(target_at(now), now)
        then = stabiliser.to_base(target_at(now + _TURN_AHEAD_S), now + _TURN_AHEAD_S)
        return Setpoint(here, turning(here, then, _TURN_AHEAD_S), "base", now, lapses)

    def _aimed(self, setpoint: Setpoint, now: float) -> Setpoint:
        """``setpoint`` in the base at ``now``: itself unless stabilising."""
        if not self.stabiliser.active(now):
            return setpoint
        return self._in_base(setpoint.at, now, setpoint.lapses)

    def _held_in_frame(self, target_at: Callable[[float], Quaternion],
                       now: float) -> tuple[JointState, Quaternion]:
        """One step onto a target in the stabiliser's frame (a move's path, or the
        orientation held), as onto a streamed one."""
        setpoint = self._in_base(target_at, now, math.inf)
        near = self.state.position
        way = self._hold_passage.way_at(self.model, setpoint, now, near, self.state.velocity,
                                        self._hold, period=self.period)
        try:
            goal, rate = joint_target(self.model, setpoint, now, near, self._hold, way=way)
        except UnreachableError:  # beyond a limit: wait at the joints' last goal
            goal, rate = near, trajectory.ZERO
        return self._tracked(goal, rate, now), setpoint.orientation

    def _tracked(self, goal: Joints, rate: Joints, now: float) -> JointState:
        """The joints' next state chasing ``goal`` (kept inside the limits), turning at
        ``rate``, over the time since the last write."""
        goal = tuple(min(max(g, j.min_rad), j.max_rad)  # type: ignore[assignment]
                     for g, j in zip(goal, self.model.joints, strict=True))
        return trajectory.track(self.model, self.state, goal, rate, self._dt(now))

    def _tracking(self, drive: _Following, now: float) -> tuple[JointState, Quaternion]:
        """One step onto a streamed setpoint or a rate command's reference."""
        if now > drive.setpoint.lapses:
            self.brake()  # lapsed: hold, after slowing to a stop
            return self._next(now)
        setpoint = drive.setpoint.advanced(now) if drive.integrate else drive.setpoint
        aimed = self._aimed(setpoint, now)
        near, waits = self.state.position, not drive.integrate
        passage = drive.passage or Passage()
        way = passage.way_at(self.model, aimed, now, near, self.state.velocity, self._hold,
                             waits_at_limits=waits, period=self.period)
        try:
            goal, rate = joint_target(self.model, aimed, now, near, self._hold,
                                      waits_at_limits=waits, way=way)
            if drive.integrate and _round_the_back(goal, drive.last):
                raise UnreachableError("the turn meets a joint limit")
            self._drive = _Following(setpoint, drive.integrate, goal, passage)
        except UnreachableError:
            # Beyond a limit: stay at the last reachable target; a rate command stops
            # turning where its reference meets the limit, instead of winding up.
            goal, rate = drive.last or self.state.position, trajectory.ZERO
            self._drive = replace(drive, passage=passage)  # its rollouts go on, not anew
            if drive.integrate:
                goal = self._last_reachable(drive.setpoint, now, goal)
                frozen = Setpoint(self.stabiliser.to_frame(self.model.forward(goal), now),
                                  setpoint.rate, setpoint.frame, now, setpoint.lapses)
                self._drive = _Following(frozen, True, goal, passage)
        return self._tracked(goal, rate, now), aimed.at(now)

    def _last_reachable(self, reference: Setpoint, now: float, known: Joints) -> Joints:
        """The joints where ``reference``, turning on from its start to ``now``, meets a
        limit (to a fiftieth of the cycle's turn); ``known`` is reachable at its start."""
        lo, hi = reference.since, now
        for _ in range(6):
            mid = 0.5 * (lo + hi)
            try:
                solved = self.model.solve(self.stabiliser.to_base(reference.at(mid), mid),
                                          known, tolerance=self._hold)
            except UnreachableError:
                hi = mid
                continue
            if _round_the_back(solved, known):
                hi = mid
            else:
                known, lo = solved, mid
        return known

    def _check_following(self, measured: Joints) -> None:
        """A fault when a joint lags the goals the servo was actually given: outside the
        span of the last goals written (it spent the last cycles going from one to the next,
        and one of them may have been lost on the wire)."""
        g0, g1, g2 = self._given
        allowed = self._following
        for k in range(3):  # plain comparisons: this runs every cycle
            m, lo, hi = measured[k], min(g0[k], g1[k], g2[k]), max(g0[k], g1[k], g2[k])
            if lo - m > allowed or m - hi > allowed:
                self._drive = None
                name, servo_id = self.model.names[k], self.bus.config.axes[k].servo.id
                raise ServoFaultError(
                    f"{name} (servo {servo_id}) lags its goal by "
                    f"{math.degrees(max(lo - m, m - hi)):.1f}° "
                    f"(more than the {self._control.following_error_deg:g}° allowed)",
                    servo_id=servo_id, axis=name, bits=("following error",))

    def _settle(self, measured: Joints, now: float) -> None:
        """End a move once the servos are on its goal; a timeout if they never get there."""
        drive = self._drive
        if isinstance(drive, _Braking) and now - drive.t0 >= drive.plan.duration:
            self._drive = None
            self.state = braking.at_rest(self.state.position)
        if not isinstance(drive, _Moving) or now - drive.t0 < drive.plan.duration:
            return
        if self.stabiliser.active(now):
            self._settle_in_frame(drive, measured, now)
            return
        final = drive.plan.final
        off = max(abs(a - b) for a, b in zip(measured, final, strict=True))
        if off <= self._tolerance and self._given[-2] == final:  # had a cycle to get there
            self._drive = None
            self.state = braking.at_rest(final)
        elif now >= drive.deadline:
            self._drive = None
            worst = max(range(3), key=lambda i: abs(measured[i] - final[i]))
            raise MoveTimeoutError(
                f"{self.model.names[worst]} did not reach its goal within "
                f"{self._control.move_timeout_s:g} s after the move "
                f"(off by {math.degrees(off):.2f}°)")

    def _settle_in_frame(self, drive: _Moving, measured: Joints, now: float) -> None:
        """A stabilised move ends once the camera is on its end (within the tolerance), which
        is then held; a timeout if it never gets there."""
        end = drive.plan.orientation(drive.plan.duration)
        off = self.model.forward(measured).angle_to(self.stabiliser.to_base(end, now))
        if off <= self._tolerance:
            self._drive = None
            self._held = end
        elif now >= drive.deadline:
            self._drive = None
            raise MoveTimeoutError(f"the camera did not reach its target within "
                                   f"{self._control.move_timeout_s:g} s after the move "
                                   f"(off by {math.degrees(off):.2f}°)")


def _round_the_back(goal: Joints, last: Joints | None) -> bool:
    """Whether a joint of ``goal`` is most of a turn from where it was (see _WRAP)."""
    return last is not None and any(abs(g - w) > _WRAP for g, w in zip(goal, last, strict=True))
