"""The serve's control loop in a process of its own, and its clients' side of it.

Python runs one thread of a process at a time.  Beside fifty HTTP clients, twenty
WebSockets and thousands of MAVLink messages a second, a control loop in the same
process waits its turn at every step and falls behind its schedule.  In a process of
its own it has a core's scheduler to itself: the loop process opens the gimbal, runs
a ``ServeController`` and takes from a pipe only finished commands (a method of the
controller by name, with its arguments: the jobs are functions that pickle); what it
answers, and what its loop publishes after each stretch of cycles (``LoopState``), comes
back on the same pipe.  ``LoopProcess`` is the serve's side: a ``LoopControl`` whose
readings are the latest the loop published.

The loop process ignores SIGINT and SIGTERM (a Ctrl-C reaches the whole process group):
the serve asks it to brake and end (``close``).  If the serve dies without a word, the
pipe ends and the loop process brakes and ends by itself; if the loop process dies, the
commands waiting fail and ``on_lost`` is told.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import pickle
import signal
import sys
import threading
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from typing import Any, TypeVar, cast

from gimbalctl import debuglog
from gimbalctl.config.rig import GimbalConfig
from gimbalctl.control.clock import Clock, SystemClock
from gimbalctl.errors import BusError, GimbalError
from gimbalctl.gimbal import Gimbal, GimbalStatus
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.motion.tracking import Vector
from gimbalctl.motion.trajectory import Plan
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.targets import Setpointable
from gimbalctl.serve.controller import (
    MAX_QUEUED,
    Inbox,
    LoopState,
    Pose,
    Queued,
    ServeBusyError,
    ServeController,
    status_at,
)

T = TypeVar("T")
log = logging.getLogger(__name__)

_START_S = 60.0  # the longest the loop process may take to open the gimbal
_END_S = 15.0  # the longest it may take to brake and close, once asked


class LoopLostError(GimbalError):
    """The loop process ended before it answered (it died: the serve cannot go on)."""


class LoopProcess:
    """A ``ServeController`` for ``config`` in a process of its own (see the module);
    ``start`` it (it raises what opening the gimbal raised), ``close`` it.

    Calls wait in an ``Inbox`` of their own on the way (a stop overtakes what waits, the
    newest setpoint replaces one waiting), and one setpoint at a time goes to the loop:
    the next waits until the loop has taken that one up, so a stream of thousands a second
    costs the loop's process what the loop takes, not what was sent."""

    def __init__(self, config: GimbalConfig, *, status_hz: float = 10.0,
                 on_lost: Callable[[], None] | None = None) -> None:
        self._config = config
        self._model = GimbalModel.from_config(config)
        self._status_hz = status_hz
        self.on_lost = on_lost
        self._clock = SystemClock()
        self._conn: Connection | None = None
        self._process: multiprocessing.process.BaseProcess | None = None
        self._lock = threading.Lock()  # what waits, what was sent, and whether it has ended
        self._ready_to_send = threading.Condition(self._lock)
        self._outbox: Inbox[_Call] = Inbox(MAX_QUEUED)
        self._sent: dict[int, list[Future[Any]]] = {}  # calls the loop has not answered
        self._setpoint_sent: int | None = None  # the setpoint the loop has not answered
        self._ids = 0
        self._state: LoopState | None = None
        self._status: tuple[LoopState | None, GimbalStatus | None] = (None, None)
        self._changed = threading.Condition()
        self._lost = False
        self._closing = False
        self._commands = 0
        self._sender: threading.Thread | None = None

    # -- lifecycle ------------------------------------------------------------------

    def start(self) -> None:
        """Start the loop process and wait until its gimbal is open and its loop runs."""
        ctx = multiprocessing.get_context("spawn")
        mine, theirs = ctx.Pipe()
        level = logging.getLogger("gimbalctl").level if "logging" in sys.modules else 0
        self._process = ctx.Process(target=_main, name="gimbalctl-serve-loop", daemon=True,
                                    args=(self._config, self._status_hz, theirs, level))
        self._process.start()
        theirs.close()
        self._conn = mine
        if not mine.poll(_START_S):
            self._process.kill()
            raise LoopLostError(f"the control loop's process did not start in {_START_S:g} s")
        try:
            kind, payload = mine.recv()
        except EOFError:
            self._process.join()
            raise LoopLostError("the control loop's process ended as it started (exit code "
                                f"{self._process.exitcode})") from None
        if kind == "failed":
            self._process.join(_END_S)
            raise payload
        self._state = payload
        threading.Thread(target=self._receive, name="gimbalctl-serve-loop-in",
                         daemon=True).start()
        self._sender = threading.Thread(target=self._send_calls,
                                        name="gimbalctl-serve-loop-out", daemon=True)
        self._sender.start()

    def close(self) -> None:
        """Have the loop brake every joint to a standstill and end (idempotent)."""
        if self._process is None or self._closing:
            return
        with self._lock:
            self._closing = True
            self._ready_to_send.notify_all()
        if self._sender is not None:
            self._sender.join()
        self._process.join(_END_S)
        if self._process.is_alive():
            log.warning("the control loop's process did not end in %g s: killed", _END_S)
            self._process.kill()
            self._process.join()

    @property
    def pid(self) -> int | None:
        """The loop process's id, once started."""
        return self._process.pid if self._process is not None else None

    def __enter__(self) -> LoopProcess:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading (the latest the loop published) --------------------------------------

    @property
    def config(self) -> GimbalConfig:
        """The gimbal's configuration."""
        return self._config

    @property
    def model(self) -> GimbalModel:
        """The gimbal's kinematics."""
        return self._model

    @property
    def clock(self) -> Clock:
        """Real time, which the loop process keeps too."""
        return self._clock

    @property
    def _published(self) -> LoopState:
        assert self._state is not None, "start the loop process first"
        return self._state

    @property
    def pose(self) -> Pose:
        """The joints at the loop's last published cycle."""
        return self._published.pose

    @property
    def fault(self) -> str | None:
        """The last fault, until a command succeeds after it (or the loop's end)."""
        return ("the control loop's process ended" if self._lost
                else self._published.fault)

    @property
    def status_error(self) -> BusError | None:
        """Why the servos could not be read at the last try, or None."""
        return self._published.status_error

    @property
    def commands(self) -> int:
        """How many commands the loop has carried out (see ServeController.commands)."""
        return max(self._commands, self._published.commands)

    def status(self) -> GimbalStatus:
        """The status at the loop's last published cycle."""
        state = self._published
        made = self._status
        if made[0] is state and made[1] is not None:
            return made[1]
        status = status_at(self._model, state.snapshot, state.pose)
        self._status = (state, status)
        return status

    def wait_move(self, move: int, timeout: float | None = None) -> None:
        """Wait until move number ``move`` has ended; raise the fault that ended it."""
        with self._changed:
            if not self._changed.wait_for(lambda: self._published.settled >= move or
                                          self._lost, timeout):
                raise TimeoutError(f"the move did not end within {timeout} s")
        if self._lost and self._published.settled < move:
            raise LoopLostError("the control loop's process ended during the move")
        if move in self._published.failed:
            raise self._published.failed[move]

    # -- commanding (carried out by the loop process's controller) --------------------

    def submit(self, job: Callable[[Gimbal], T], *, kind: str = "other") -> Future[T]:
        """See ServeController.submit."""
        return self._call(kind, "submit", job, kind=kind)

    def command(self, job: Callable[[Gimbal], T], *, holds: bool = True,
                kind: str = "other") -> Future[T]:
        """See ServeController.command."""
        return self._call(kind, "command", job, holds=holds, kind=kind)

    def move(self, plan_of: Callable[[Gimbal], Plan], *,
             dry_run: bool = False) -> Future[tuple[Plan, int]]:
        """See ServeController.move."""
        return self._call("other" if dry_run else "move", "move", plan_of, dry_run=dry_run)

    def follow(self, target: Setpointable,
               angular_velocity: tuple[float, float, float] | None = None,
               frame: str = "base", timeout: float | None = None,
               stream: int | None = None, yaw: str | None = None) -> Future[int]:
        """See ServeController.follow."""
        return self._call("setpoint", "follow", target, angular_velocity, frame, timeout,
                          stream, yaw)

    def base(self, attitude: Quaternion, rate: Vector | None,
             stamp: float) -> Future[bool]:
        """See ServeController.base (the loop process keeps the same monotonic clock)."""
        return self._call("base", "base", attitude, rate, stamp)

    def stabilise(self, on: bool | None, yaw: str | None) -> Future[dict[str, Any]]:
        """See ServeController.stabilise."""
        return self._call("other", "stabilise", on, yaw)

    def stop(self) -> Future[None]:
        """See ServeController.stop."""
        return self._call("stop", "stop")

    def record(self, path: str | None) -> Future[None]:
        """See ServeController.record."""
        return self._call("other", "record", path)

    def _call(self, queued_as: str, method: str, *args: Any, **kwargs: Any) -> Future[Any]:
        """``method`` of the loop's controller, queued as a command of kind ``queued_as``."""
        future: Future[Any] = Future()
        with self._lock:
            if self._lost or self._closing:
                future.set_exception(LoopLostError("the serve's control loop has ended"))
                return future
            self._ids += 1
            try:
                self._outbox.put(Queued(_Call(self._ids, method, args, kwargs), [future],
                                        queued_as))
            except ServeBusyError as exc:
                future.set_exception(exc)
            self._ready_to_send.notify()
        return future

    def _send_calls(self) -> None:
        """The one writer to the pipe: what waits, in order, a setpoint only once the loop
        has answered the one before; on close, "close" (what still waits is refused)."""
        assert self._conn is not None
        while True:
            with self._lock:
                while not (self._lost or self._closing or self._sendable()):
                    self._ready_to_send.wait()
                if self._lost or self._closing:
                    break
                job = self._outbox.get()
                assert job is not None
                call = job.payload
                self._sent[call.number] = job.futures
                if job.kind == "setpoint":
                    self._setpoint_sent = call.number
            try:
                self._conn.send(("call", call.number, call.method, call.args, call.kwargs))
            except (pickle.PicklingError, TypeError, AttributeError) as exc:
                self._answered(call.number, TypeError(
                    f"a command for the loop process must pickle: {exc}"), None)
            except (OSError, ValueError):
                break  # the process has gone: the receiver fails what waits
        with self._lock:
            left = []
            while (job := self._outbox.get()) is not None:
                left.extend(job.futures)
        _fail(left, LoopLostError("the serve is shutting down"))
        with contextlib.suppress(OSError, ValueError):
            self._conn.send(("close",))

    def _sendable(self) -> bool:
        kind = self._outbox.first_kind()
        return kind is not None and not (kind == "setpoint" and self._setpoint_sent is not None)

    def _answered(self, number: int, error: BaseException | None, value: Any) -> None:
        """Call ``number`` is done: its futures get ``error`` or ``value``."""
        with self._lock:
            futures = self._sent.pop(number)
            if number == self._setpoint_sent:
                self._setpoint_sent = None
                self._ready_to_send.notify()
        for future in futures:
            if not future.set_running_or_notify_cancel():
                continue  # its caller gave up waiting
            if error is not None:
                future.set_exception(error)
            else:
                future.set_result(value)

    def _receive(self) -> None:
        """Until the pipe ends: the loop's answers and published states."""
        assert self._conn is not None
        while True:
            try:
                message = self._conn.recv()
            except (EOFError, OSError):
                break
            if message[0] == "state":
                with self._changed:
                    self._state = message[1]
                    self._changed.notify_all()
                continue
            _, number, error, value, commands = message
            self._commands = max(self._commands, commands)
            self._answered(number, error, value)
        with self._lock:
            self._lost = True
            sent, self._sent = self._sent, {}
            self._ready_to_send.notify_all()
        _fail([f for futures in sent.values() for f in futures],
              LoopLostError("the serve's control loop ended before it answered"))
        with self._changed:
            self._changed.notify_all()
        if not self._closing:
            log.warning("the control loop's process ended (exit code %s)",
                        self._process.exitcode if self._process is not None else None)
            if self.on_lost is not None:
                self.on_lost()


@dataclass(frozen=True, slots=True)
class _Call:
    """A call of the loop's controller: its number, method and arguments."""

    number: int
    method: str
    args: tuple[Any, ...]
    kwargs: dict[str, Any]


def _fail(futures: list[Future[Any]], error: BaseException) -> None:
    for future in futures:
        if future.set_running_or_notify_cancel():
            future.set_exception(error)


def _main(config: GimbalConfig, status_hz: float, conn: Connection, log_level: int) -> None:
    """The loop process: open the gimbal, run its controller, carry out what comes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the serve decides when the loop ends
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if log_level:
        debuglog.to_stderr(log_level)
    nowhere = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1):  # the serve's output is the serve's (its ready line, say)
        os.dup2(nowhere, fd)
    _realtime()
    try:
        gimbal = Gimbal.open(config)
    except BaseException as exc:  # the serve raises it, as it would have opening the gimbal
        conn.send(("failed", _picklable(exc)))
        return
    with gimbal:
        controller = ServeController(gimbal, status_hz=status_hz)
        controller.start()
        conn.send(("ready", controller.state))
        outgoing = _Outgoing(conn)
        controller.on_state = outgoing.publish  # from now on: states follow ready
        try:
            _carry_out(controller, conn, outgoing)
        finally:
            controller.close()
            outgoing.close()
    # Done, the gimbal closed: end here, not through the interpreter's teardown, which
    # finds ruckig's plans still held (by the last drive, an answer) and reports them on
    # the serve's terminal as leaks.
    sys.stderr.flush()
    os._exit(0)


REALTIME_PRIORITY = 10  # SCHED_RR priority of the loop's process, where it is allowed
_ERRORS_KEPT = 8  # errors whose pickling _Outgoing remembers


def _realtime() -> None:
    """Run this process (its threads, the loop's among them) at real-time priority where
    the user may (root, CAP_SYS_NICE, or an rtprio limit of at least REALTIME_PRIORITY),
    as a controller's loop runs: on a busy machine it is then the first to get a core
    when a cycle is due.  Elsewhere it runs as other processes do, and says so once."""
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(REALTIME_PRIORITY))
    except (OSError, AttributeError) as exc:  # not allowed (or not Linux)
        log.info("the control loop runs at normal priority (real-time scheduling: %s)",
                 getattr(exc, "strerror", None) or exc)


class _Outgoing:
    """The loop process's one writer to the pipe, in a thread of its own, so that the loop
    never waits on the serve: answers in order, and of the states only the newest."""

    def __init__(self, conn: Connection) -> None:
        self._conn = conn
        self._ready = threading.Condition()
        self._answers: list[tuple[Any, ...]] = []
        self._state: LoopState | None = None
        self._errors: dict[int, tuple[BaseException, BaseException]] = {}  # see _checked
        self._closing = False
        self._thread = threading.Thread(target=self._run, name="gimbalctl-loop-out",
                                        daemon=True)
        self._thread.start()

    def publish(self, state: LoopState) -> None:
        """Send ``state`` (unless a newer one comes before it is sent)."""
        with self._ready:
            self._state = state
            self._ready.notify()

    def answer(self, number: int, done: Future[Any], commands: int) -> None:
        """Send call ``number``'s outcome."""
        error = done.exception()
        value = None if error is not None else done.result()
        with self._ready:
            self._answers.append(("result", number, error, value, commands))
            self._ready.notify()

    def close(self) -> None:
        """Send what is left, then end the thread."""
        with self._ready:
            self._closing = True
            self._ready.notify()
        self._thread.join()

    def _run(self) -> None:
        while True:
            with self._ready:
                while not (self._answers or self._state or self._closing):
                    self._ready.wait()
                answers, self._answers = self._answers, []
                state, self._state = self._state, None
                closing = self._closing
            try:
                for message in answers:
                    self._send_answer(message)
                if state is not None:
                    error = state.status_error
                    self._conn.send(("state", replace(
                        state, status_error=None if error is None else self._checked(error),
                        failed={n: self._checked(e) for n, e in state.failed.items()})))
            except OSError:
                return  # the serve is gone (the main thread sees the pipe's end)
            if closing:
                return

    def _checked(self, error: E) -> E:
        """``_picklable(error)``, worked out once per error: a state carries the same
        errors (a failed move's, say) cycle after cycle."""
        known = self._errors.get(id(error))
        if known is None or known[0] is not error:
            if len(self._errors) >= _ERRORS_KEPT:
                self._errors.clear()
            known = self._errors[id(error)] = (error, _picklable(error))
        return cast(E, known[1])

    def _send_answer(self, message: tuple[Any, ...]) -> None:
        kind, number, error, value, commands = message
        try:
            self._conn.send((kind, number, None if error is None else _picklable(error),
                             value, commands))
        except (pickle.PicklingError, TypeError, AttributeError) as exc:
            self._conn.send((kind, number, GimbalError(f"the answer did not pickle: {exc}"),
                             None, commands))


def _carry_out(controller: ServeController, conn: Connection, outgoing: _Outgoing) -> None:
    """Hand each call that comes to the controller and answer it when it is done, until
    ``close`` (or the pipe's end: the serve is gone)."""
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message[0] == "close":
            return
        _, number, method, args, kwargs = message
        future = getattr(controller, method)(*args, **kwargs)
        future.add_done_callback(
            lambda done, number=number: outgoing.answer(number, done, controller.commands))


E = TypeVar("E", bound=BaseException)
_KINDS = (BusError, GimbalError, Exception, BaseException)  # what an error may come back as


def _picklable(error: E) -> E:
    """``error`` if it pickles and unpickles, else the nearest of ``_KINDS`` in its words."""
    try:
        pickle.loads(pickle.dumps(error))
    except Exception:
        kind = next(k for k in type(error).__mro__ if k in _KINDS)
        return cast(E, kind(str(error)))
    return error
