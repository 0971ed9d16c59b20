"""The serve's controller: owns the Gimbal and runs every command in its loop's thread.

The Gimbal's background loop (``Gimbal.running``) drives the joints; the API and the
MAVLink endpoint hand it jobs (functions of the Gimbal) that run between two control
cycles, in the order the serve decides, and wait for their results as futures.  They wait in
a bounded inbox (``MAX_QUEUED``; beyond it a command is refused, ServeBusyError)
where the newest setpoint replaces one not yet taken (its future gets the newer
one's outcome), and a stop goes first and cancels the moves and setpoints queued
before it (CancelledByStopError); what comes after a stop is kept.  A sample of the
base's attitude is a kind of its own: each is kept (the feed's turning is read off
them), none replaces another, and a stop leaves them.  Between
jobs the loop streams whatever drives the joints (a move, a setpoint, a rate
command whose lapse brakes it) or holds where they are, and keeps a status
snapshot for the streams.  A fault brakes (the Gimbal does that), is kept for
the reports, and stops the cycling until the next command.

Every time it keeps (the poses' times, when the status is next read, how long
it idles waiting for a job) is on the Gimbal's clock: real time for users, a
simulator's stepped time under test (``Clock.wait`` waits for a job on it).

The API and the MAVLink endpoint see it as a ``LoopControl``: this class in the same
process, or ``serve.loop_process.LoopProcess`` speaking for one in a process of its own
(the serve's way).  Their jobs are therefore functions that pickle (module functions and
``functools.partial`` of them, not lambdas), and what the loop publishes after each
stretch of cycles (``LoopState``) is all the readers see.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any, Generic, Protocol, TypeVar

from gimbalctl.config.rig import GimbalConfig
from gimbalctl.control.background import BackgroundLoop
from gimbalctl.control.clock import Clock
from gimbalctl.control.recording import Recording
from gimbalctl.errors import BusError, GimbalError, StreamStoppedError
from gimbalctl.gimbal import Gimbal, GimbalStatus, where_joints_put
from gimbalctl.mechanism.kinematics import GimbalModel, Joints
from gimbalctl.motion.inputs import InputError
from gimbalctl.motion.tracking import Vector
from gimbalctl.motion.trajectory import Plan
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.targets import Euler, JointAngles, LookAt, Setpointable

T = TypeVar("T")
log = logging.getLogger(__name__)

MAX_QUEUED = 64  # commands waiting for the loop at most
_MOVING_STATUS_S = 1.0  # how often the servos' health is read during a move


class ServeBusyError(GimbalError):
    """The loop's inbox is full: the command was not taken (nothing moved)."""


class CancelledByStopError(GimbalError):
    """A stop came before the loop took this move or setpoint up: it was dropped."""


P = TypeVar("P")


@dataclass
class Queued(Generic[P]):
    """A command waiting (``payload``: a function of the Gimbal for the loop to run, or a
    message for the loop's process), the futures waiting for its outcome, and what kind of
    command it is: a "setpoint" (the newest replaces one queued), a "move", a "stop", a
    "base" attitude sample (each kept), or any other command."""

    payload: P
    futures: list[Future[Any]]
    kind: str


class Inbox(Generic[P]):
    """Commands waiting, in the order they are to go (see the module): the loop's, and the
    serve's for the loop's process."""

    def __init__(self, limit: int) -> None:
        self._jobs: deque[Queued[P]] = deque()
        self._lock = threading.Lock()
        self._limit = limit

    def put(self, job: Queued[P]) -> None:
        """Queue ``job``; ServeBusyError when the inbox is full."""
        with self._lock:
            if job.kind == "stop":
                dropped = [j for j in self._jobs if j.kind in ("move", "setpoint")]
                self._jobs = deque(j for j in self._jobs if j.kind not in ("move", "setpoint"))
                self._jobs.appendleft(job)
                for old in dropped:
                    for future in old.futures:
                        future.set_exception(CancelledByStopError(
                            "a stop came before the loop took this command up"))
                return
            if job.kind == "setpoint":
                older = next((j for j in self._jobs if j.kind == "setpoint"), None)
                if older is not None:
                    self._jobs.remove(older)
                    job.futures[:0] = older.futures
            if len(self._jobs) >= self._limit:
                raise ServeBusyError(f"the serve is busy: {self._limit} commands are "
                                     "waiting for its control loop")
            self._jobs.append(job)

    def get(self) -> Queued[P] | None:
        """The next job, or None."""
        with self._lock:
            return self._jobs.popleft() if self._jobs else None

    def first_kind(self) -> str | None:
        """The kind of the next job, or None."""
        with self._lock:
            return self._jobs[0].kind if self._jobs else None

    def __len__(self) -> int:
        return len(self._jobs)


@dataclass(frozen=True, slots=True)
class Pose:
    """Where the joints were at the last cycle and where they were told to be (cheap to
    read from any thread)."""

    joints: Joints  # measured
    goals: Joints  # commanded
    t: float  # seconds on the loop's clock
    moving: bool
    velocity: Joints = (0.0, 0.0, 0.0)  # commanded, rad/s
    stabilise: str = "off"  # what the stabiliser does (motion.stabilise.STATES)
    base: Quaternion | None = None  # the base's attitude in the earth frame, feed fresh
    base_rate: Vector = (0.0, 0.0, 0.0)  # its angular velocity, rad/s about earth's axes


@dataclass(frozen=True, slots=True)
class LoopState:
    """What the loop publishes after each stretch of cycles, for its readers."""

    pose: Pose
    snapshot: GimbalStatus  # the servos' health as last read
    fault: str | None
    status_error: BusError | None
    settled: int  # moves that have ended
    failed: dict[int, Exception] = field(default_factory=dict)  # the fault that ended one
    commands: int = 0


def status_at(model: GimbalModel, snapshot: GimbalStatus, pose: Pose) -> GimbalStatus:
    """The status of ``snapshot``'s health with the joints (and the base) of ``pose``."""
    fields = where_joints_put(model, pose.joints)
    return replace(snapshot, **fields, stabilise=pose.stabilise,
                   earth=None if pose.base is None else
                   (pose.base * fields["orientation"]).normalized())


class LoopControl(Protocol):
    """A serve's control loop as its clients' side sees it: ``ServeController`` in the
    same process, or ``LoopProcess`` for one in a process of its own."""

    @property
    def config(self) -> GimbalConfig: ...
    @property
    def model(self) -> GimbalModel: ...
    @property
    def clock(self) -> Clock: ...
    @property
    def pose(self) -> Pose: ...
    @property
    def fault(self) -> str | None: ...
    @property
    def status_error(self) -> BusError | None: ...
    @property
    def commands(self) -> int: ...
    def status(self) -> GimbalStatus: ...
    def submit(self, job: Callable[[Gimbal], T], *, kind: str = "other") -> Future[T]: ...
    def command(self, job: Callable[[Gimbal], T], *, holds: bool = True,
                kind: str = "other") -> Future[T]: ...
    def move(self, plan_of: Callable[[Gimbal], Plan], *,
             dry_run: bool = False) -> Future[tuple[Plan, int]]: ...
    def follow(self, target: Setpointable,
               angular_velocity: tuple[float, float, float] | None = None,
               frame: str = "base", timeout: float | None = None,
               stream: int | None = None, yaw: str | None = None) -> Future[int]: ...
    def base(self, attitude: Quaternion, rate: Vector | None,
             stamp: float) -> Future[bool]: ...
    def stabilise(self, on: bool | None, yaw: str | None) -> Future[dict[str, Any]]: ...
    def stop(self) -> Future[None]: ...
    def record(self, path: str | None) -> Future[None]: ...
    def wait_move(self, move: int, timeout: float | None = None) -> None: ...


class ServeController:
    """A Gimbal driven by its background loop; every public method is thread-safe."""

    def __init__(self, gimbal: Gimbal, *, status_hz: float = 10.0) -> None:
        self.gimbal = gimbal
        self._jobs: Inbox[Callable[[Gimbal], object]] = Inbox(MAX_QUEUED)
        self._status_period = 1.0 / status_hz
        self._snapshot = gimbal.status()
        self._pose = Pose(gimbal.joints, gimbal.joints, self.clock.monotonic(), False)
        self._status: tuple[GimbalStatus | None, Pose | None, GimbalStatus | None] = (
            None, None, None)
        self._holding = all(s.torque_on for s in self._snapshot.servos)
        self._fault: str | None = None
        self._status_error: BusError | None = None  # why the last status read failed
        self._moves = 0  # moves started
        self._settled = 0  # moves that ended (settled, superseded or failed)
        self._commands = 0  # commands carried out, moves included
        self._stops = 0  # stops carried out: a stream begun before the last one has ended
        self._failed: dict[int, Exception] = {}
        self._changed = threading.Condition()
        self._closing = threading.Event()
        self._work = threading.Event()
        self._last_status = 0.0  # when the servos' health was last read (loop clock)
        self._loop = contextlib.ExitStack()
        self._background: BackgroundLoop | None = None
        self._recording: Recording | None = None  # the one a client asked for
        self.on_state: Callable[[LoopState], None] | None = None  # told after each stretch

    # -- lifecycle ------------------------------------------------------------------

    def start(self) -> None:
        """Start the loop thread."""
        self._last_status = self.clock.monotonic()
        self._background = self._loop.enter_context(self.gimbal.running(
            between=self._between, cycling=lambda: self._holding,
            on_fault=self._failed_with, wake=self._work))

    def close(self) -> None:
        """Brake every joint to a standstill, then end the loop thread (idempotent)."""
        if not self._closing.is_set() and self._background is not None and self._background.alive:
            try:
                self.submit(lambda g: g.stop(), kind="stop").result()
            except GimbalError as exc:
                log.warning("braking on close: %s", exc)
        self._closing.set()
        self._loop.close()

    # -- reading --------------------------------------------------------------------

    @property
    def config(self) -> GimbalConfig:
        """The gimbal's configuration."""
        return self.gimbal.config

    @property
    def model(self) -> GimbalModel:
        """The gimbal's kinematics."""
        return self.gimbal.model

    @property
    def clock(self) -> Clock:
        """The clock the loop runs on: the Gimbal's (real time, or a simulator's)."""
        return self.gimbal.clock

    @property
    def pose(self) -> Pose:
        """The joints at the last control cycle."""
        return self._pose

    @property
    def fault(self) -> str | None:
        """The last fault, until a command succeeds after it."""
        return self._fault

    @property
    def status_error(self) -> BusError | None:
        """Why the servos could not be read at the last try (a servo lost, say), or None:
        then the status is not to be trusted, and a status without a serve would fail
        with this error."""
        return self._status_error

    def status(self) -> GimbalStatus:
        """The status at the last control cycle: the servos' health as last read (at the
        status rate when still, once a second while moving: reading it pauses the loop)."""
        snapshot, pose = self._snapshot, self._pose
        made = self._status
        if made[0] is snapshot and made[1] is pose and made[2] is not None:
            return made[2]  # the same cycle's: made once, however many clients ask
        status = status_at(self.gimbal.model, snapshot, pose)
        self._status = (snapshot, pose, status)
        return status

    @property
    def state(self) -> LoopState:
        """What the loop has published (see ``LoopState``)."""
        return LoopState(self._pose, self._snapshot, self._fault, self._status_error,
                         self._settled, self._failed, self._commands)

    # -- commanding -----------------------------------------------------------------

    def submit(self, job: Callable[[Gimbal], T], *, kind: str = "other") -> Future[T]:
        """Run ``job(gimbal)`` in the loop thread between two cycles; ``kind``: see
        ``Queued`` (how it queues)."""
        future: Future[T] = Future()
        if self._closing.is_set():
            future.set_exception(GimbalError("the serve is shutting down"))
            return future
        try:
            self._jobs.put(Queued(job, [future], kind))
        except ServeBusyError as exc:
            future.set_exception(exc)
        self._work.set()
        return future

    def call(self, job: Callable[[Gimbal], T]) -> T:
        """Run ``job(gimbal)`` in the loop thread and return its result (or raise its error)."""
        return self.submit(job).result()

    def command(self, job: Callable[[Gimbal], T], *, holds: bool = True,
                kind: str = "other") -> Future[T]:
        """Run ``job`` as a command: it clears the last fault and leaves the loop
        holding (``holds``) or idle, as with torque off (``holds=False``)."""
        def run(gimbal: Gimbal) -> T:
            result = job(gimbal)
            self._holding = holds
            self._fault = None
            self._commands += 1
            if kind != "setpoint" and not gimbal.moving:  # what it changed (torque, say)
                self._read_status()  # shows in the next status at once
            return result
        return self.submit(run, kind=kind)

    def move(self, plan_of: Callable[[Gimbal], Plan], *,
             dry_run: bool = False) -> Future[tuple[Plan, int]]:
        """Plan with ``plan_of`` and start the move (unless ``dry_run``): the plan and
        the move's number, for ``wait_move`` (0 for a dry run)."""
        def run(gimbal: Gimbal) -> tuple[Plan, int]:
            plan = plan_of(gimbal)
            if dry_run:
                return plan, 0
            gimbal.goto(plan, wait=False)  # to the background loop
            self._holding = True
            self._fault = None
            self._moves += 1
            self._commands += 1
            return plan, self._moves
        return self.submit(run, kind="move" if not dry_run else "other")

    def follow(self, target: Setpointable,
               angular_velocity: tuple[float, float, float] | None = None,
               frame: str = "base", timeout: float | None = None,
               stream: int | None = None, yaw: str | None = None) -> Future[int]:
        """Track a new setpoint (turning at ``angular_velocity``, rad/s about the
        ``frame``'s axes, if given); it lapses unless renewed within ``timeout`` s
        (default: the config's follow_timeout_s).  One out of reach is refused
        (UnreachableError) before anything moves.

        ``stream``: the stream it belongs to, as the answer to its first setpoint named it
        (the number of stops so far, which the future gives); a stop since then has ended
        that stream, and its setpoints are refused (StreamStoppedError).  ``yaw``: the
        frame its yaw is in while stabilising ("follow": the base's heading, "lock": the
        earth's; None: as it is)."""
        def job(gimbal: Gimbal) -> int:
            if stream is not None and stream != self._stops:
                raise StreamStoppedError("a stop ended this stream of setpoints: start a new "
                                         "stream to follow again")
            _check_reachable(gimbal, target)
            if yaw is not None:
                gimbal.stabilise(yaw=yaw)
            gimbal.follow(target, angular_velocity, frame, timeout=timeout)
            return self._stops
        return self.command(job, kind="setpoint")

    def base(self, attitude: Quaternion, rate: Vector | None,
             stamp: float) -> Future[bool]:
        """A sample of the base's attitude (see ``Gimbal.base``), true at ``stamp`` on the
        loop's clock; kept in the inbox as it is (see ``Inbox``)."""
        return self.submit(partial(Gimbal.base, attitude=attitude, angular_velocity=rate,
                                   stamp=stamp), kind="base")

    def stabilise(self, on: bool | None, yaw: str | None) -> Future[dict[str, Any]]:
        """Switch stabilising on or off, its yaw to follow or lock (see ``Gimbal.stabilise``):
        what it does now and the axes it holds (``stabilise``, ``stabilise_axes``: roll
        "not available" on a pan-tilt head), as the status says them from now on (it is
        read anew)."""
        def job(gimbal: Gimbal) -> dict[str, Any]:
            state = gimbal.stabilise(on=on, yaw=yaw)
            self._read_status()
            return {"stabilise": state, "stabilise_axes": self._snapshot.stabilise_axes}
        return self.submit(job)

    def stop(self) -> Future[None]:
        """Brake every joint to a standstill; it ends every stream of setpoints under way."""
        def job(gimbal: Gimbal) -> None:
            gimbal.stop()
            self._stops += 1
        return self.command(job, kind="stop")

    def record(self, path: str | None) -> Future[None]:
        """Write the loop's telemetry to ``path`` (a regular file: InputError otherwise),
        in place of what a client asked for before; None stops it."""
        def job(gimbal: Gimbal) -> None:
            if self._recording is not None:
                self._recording.stop()
                self._recording = None
            if path is None:
                return
            try:
                self._recording = gimbal.record(path)
            except OSError as exc:
                raise InputError("path", f"cannot record to {path}: "
                                         f"{exc.strerror or type(exc).__name__}") from None
        return self.submit(job)

    @property
    def commands(self) -> int:
        """How many commands were carried out: a sequence of moves (a keyframe run) that
        sees this change under it was interrupted by another client."""
        return self._commands

    def wait_move(self, move: int, timeout: float | None = None) -> None:
        """Wait until move number ``move`` has ended; raise the fault that ended it."""
        with self._changed:
            if not self._changed.wait_for(lambda: self._settled >= move or
                                          self._closing.is_set(), timeout):
                raise TimeoutError(f"the move did not end within {timeout} s")
        if move in self._failed:
            raise self._failed[move]

    # -- the loop ---------------------------------------------------------------------

    def _between(self) -> None:
        """Between two stretches of cycles: the jobs waiting run, the pose is published,
        and the servos' health read when due (a read that fails is a fault: the jobs ran
        first, so a stop still gets through a lost servo)."""
        self._run_jobs()
        self._moved()
        period = _MOVING_STATUS_S if self.gimbal.moving else self._status_period
        if self.clock.monotonic() >= self._last_status + period:
            self._last_status = self.clock.monotonic()
            self._read_status()  # a failure is a fault, published as one
        self._published()

    def _published(self) -> None:
        if self.on_state is not None:
            self.on_state(self.state)

    def _read_status(self) -> None:
        """A new status snapshot from the servos; a read that fails is kept as the
        status's error (and raised: a fault), the snapshot before it left as it was."""
        try:
            self._snapshot = self.gimbal.status()
        except BusError as exc:
            self._status_error = exc
            raise
        self._status_error = None

    def _run_jobs(self) -> None:
        self._work.clear()
        # Those waiting now, one at a time (a stop that comes meanwhile still overtakes the
        # rest); what comes after waits for the next look: a stream of setpoints faster
        # than the jobs run cannot keep the loop from its cycles.
        for _ in range(len(self._jobs)):
            if (job := self._jobs.get()) is None:
                break
            waiting = [f for f in job.futures if f.set_running_or_notify_cancel()]
            if not waiting:
                continue
            try:
                result = job.payload(self.gimbal)
            except BaseException as exc:  # handed to the callers, whatever it is
                for future in waiting:
                    future.set_exception(exc)
            else:
                for future in waiting:
                    future.set_result(result)
            self._moved()

    def _moved(self) -> None:
        """Publish the pose; note moves that have ended."""
        gimbal = self.gimbal
        moving = gimbal.moving
        commanded = gimbal.commanded
        state, base, rate = gimbal.base_attitude()
        self._pose = Pose(gimbal.joints, commanded.position, self.clock.monotonic(), moving,
                          commanded.velocity, state, base, rate)
        if not moving and self._settled < self._moves:
            with self._changed:
                self._settled = self._moves
                self._changed.notify_all()

    def _failed_with(self, exc: Exception) -> None:
        log.warning("fault: %s", exc)
        self._fault = str(exc)
        self._holding = False
        with self._changed:
            if self._settled < self._moves:
                self._failed = {self._moves: exc}  # only a move still waited for needs it
                self._settled = self._moves
            self._changed.notify_all()
        self._published()


def _check_reachable(gimbal: Gimbal, target: Setpointable) -> None:
    """Raise UnreachableError, naming the joint, for a target outside the joint limits."""
    model = gimbal.model
    if isinstance(target, JointAngles):
        model.goal_of(target.radians)  # (a head's two joints, or every one at zero)
        return
    if isinstance(target, LookAt):
        q = target.quaternion(gimbal.orientation)
    elif isinstance(target, Euler):
        q = target.quaternion(model.sequence.text)
    else:
        q = target
    model.solve(q, gimbal.joints)
