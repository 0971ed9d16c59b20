"""Clocks for the simulated bus: ``WallClock`` (real time) or ``ManualClock`` (stepped
simulated time), both a ``SimBusClock``.

Both offer ``now()``/``monotonic()`` (seconds) and ``sleep(dt)``, the interface a control loop
needs, ``wait(event, timeout)`` for a thread that must also wake when something happens, plus
``jump_to(t)``, which lets a reader that waits on the wire skip ahead when time is simulated
instead of spinning.  The names are the simulator's own: gimbalctl keeps its own clock
Protocol and wall clock, and the two packages share no code.

``GatedClock`` is simulated time for a program of several threads (a serve: its control loop,
its streams), let run only as far as a test allows; it wraps a ``ManualClock``.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Protocol

_POLL_S = 0.005  # how often a GatedClock sleeper with an event (or a stepping test) looks again


class SimBusClock(Protocol):
    """What a simulated bus's link needs of a clock: wall time or stepped time."""

    def now(self) -> float: ...

    def monotonic(self) -> float: ...

    def sleep(self, dt: float) -> None: ...

    def jump_to(self, t: float) -> bool: ...


class WallClock:
    """Wall time from ``time.monotonic`` (``sim://NAME?clock=real``); cannot be moved."""

    def now(self) -> float:
        return time.monotonic()

    def monotonic(self) -> float:
        return time.monotonic()

    def sleep(self, dt: float) -> None:
        if dt > 0:
            time.sleep(dt)

    def wait(self, event: threading.Event, timeout: float) -> bool:
        """Until ``event`` is set or ``timeout`` seconds have passed; whether it is set."""
        return event.wait(timeout) if timeout > 0 else event.is_set()

    def jump_to(self, t: float) -> bool:
        """Real time cannot skip: tell the caller to wait instead."""
        return False


class ManualClock:
    """Simulated time that moves only when asked: ``sleep`` and ``advance`` return at once."""

    def __init__(self, start: float = 0.0) -> None:
        self._t = start

    def now(self) -> float:
        return self._t

    def monotonic(self) -> float:
        return self._t

    def advance(self, dt: float) -> None:
        if dt < 0:
            raise ValueError(f"cannot advance a clock by a negative time ({dt})")
        self._t += dt

    def sleep(self, dt: float) -> None:
        self.advance(max(dt, 0.0))

    def wait(self, event: threading.Event, timeout: float) -> bool:
        """``event`` set: True at once; else the timeout passes (at once) and False, unless it
        was set meanwhile."""
        if event.is_set():
            return True
        self.sleep(timeout)
        return event.is_set()

    def jump_to(self, t: float) -> bool:
        """Move forward to ``t`` (never back)."""
        self._t = max(self._t, t)
        return True


class GatedClock:
    """Simulated time shared by threads, let run only as far as a test allows.

    A thread that sleeps (or waits) on it sleeps until a time of the clock; time moves on to
    the earliest such time, but never past ``allowed`` and never while a thread it woke (by
    time, or by the event it waited on) is still acting on that moment: time stands still
    until that thread sleeps again, or ends.  Each thread thus sees every moment it asked
    for, in order, however slowly the machine runs it, and between two steps of a test
    nothing moves (a test's request reaches the loop at the moment the test left it).
    ``run_to(t)`` lets time run to ``t`` and returns once everything due by then is done;
    ``release()`` lets it run freely (to wind a program down): from then on a thread acting
    holds no one up, so one that goes on to wait for another (joins the loop's thread as
    the program ends) cannot stop the time that thread sleeps on.

    Threads that only read it (a request handler, the test) take no part.  A thread that has
    slept on it must come back to sleep or end: one that went on to block on something else
    would hold time still (the test's own thread is let off whenever it steps the clock).
    The wrapped ``ManualClock`` (a ``clock=manual`` bus's) keeps the time; what moves it
    directly, as a bus reader skipping to a reply's arrival, moves this clock too.
    """

    def __init__(self, inner: ManualClock | None = None) -> None:
        self.inner = inner if inner is not None else ManualClock()
        self.allowed = self.inner.now()
        self._changed = threading.Condition()
        # sleeper -> when it wakes, and the event that wakes it sooner
        self._asleep: dict[threading.Thread, tuple[float, threading.Event | None]] = {}
        self._acting: set[threading.Thread] = set()  # woken, not yet asleep again

    def now(self) -> float:
        return self.inner.now()

    def monotonic(self) -> float:
        return self.inner.now()

    def sleep(self, dt: float) -> None:
        """Sleep ``dt`` seconds of this clock's time."""
        self._sleep(dt, None)

    def wait(self, event: threading.Event, timeout: float) -> bool:
        """Until ``event`` is set or ``timeout`` seconds of this clock's time have passed;
        whether it is set.  An event set before time moves on is always seen first."""
        return event.is_set() or self._sleep(timeout, event)

    def run_to(self, t: float, timeout: float = 60.0) -> None:
        """Let time run to ``t``; return once it is there and every thread woken on the way
        sleeps again.  TimeoutError if that takes longer than ``timeout`` wall seconds (a
        sleeper stuck, or none left)."""
        with self._changed:
            self._acting.discard(threading.current_thread())
            self.allowed = max(self.allowed, t)
            deadline = time.monotonic() + timeout
            while True:
                self._advance()
                if self.inner.now() >= t and not self._acting:
                    return
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"simulated time stopped at {self.inner.now():.6f} s, "
                                       f"short of {t:.6f} s: no thread sleeps on the clock "
                                       f"to move it, or one never came back")
                self._changed.wait(min(left, _POLL_S))

    def run(self, dt: float, timeout: float = 60.0) -> None:
        """Let ``dt`` seconds of time run (``run_to`` now + ``dt``)."""
        self.run_to(self.inner.now() + dt, timeout)

    def release(self) -> None:
        """Let time run freely from now on, as fast as the sleepers go."""
        with self._changed:
            self._acting.discard(threading.current_thread())
            self.allowed = math.inf
            self._advance()

    def _sleep(self, dt: float, event: threading.Event | None) -> bool:
        me = threading.current_thread()
        with self._changed:
            if me in self._acting:  # done acting: whoever waits for that hears of it
                self._acting.discard(me)
                self._changed.notify_all()
            self._asleep[me] = (self.inner.now() + max(dt, 0.0), event)
            while True:
                self._advance()
                if me not in self._asleep:  # woken: by time, or by the event
                    return event is not None and event.is_set()
                # Look again now and then: for the event (nothing tells of its setting), and
                # for a thread acting that may have ended without sleeping again.
                poll = event is not None or bool(self._acting)
                self._changed.wait(_POLL_S if poll else None)

    def _advance(self) -> None:
        """(Under the lock.)  Wake the sleepers whose event is set; then, once no thread is
        acting, move time to the earliest wake-up (waking those due) or, if that is beyond
        what is allowed, to what is allowed.  Whoever waits hears of any change."""
        woken = [thread for thread, (_, event) in self._asleep.items()
                 if event is not None and event.is_set()]
        alive = {thread for thread in self._acting if thread.is_alive()}
        changed = bool(woken) or alive != self._acting
        self._acting = alive
        for thread in woken:
            del self._asleep[thread]
            self._acting.add(thread)
        released = self.allowed == math.inf  # (no thread acting holds time still then)
        if (released or not self._acting) and self._asleep:
            wake = min(w for w, _ in self._asleep.values())
            if wake <= self.allowed:
                self.inner.jump_to(wake)
                now = self.inner.now()
                for thread, (w, _) in list(self._asleep.items()):
                    if w <= now:
                        del self._asleep[thread]
                        self._acting.add(thread)
                changed = True
            elif self.inner.now() < self.allowed < math.inf:
                self.inner.jump_to(self.allowed)  # nothing is due before then
                changed = True
        if changed:
            self._changed.notify_all()
