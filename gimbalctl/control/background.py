"""The control loop in a thread of its own, as ``Gimbal.running`` and the serve run it.

The thread runs the loop in stretches of at most ``STRETCH_S``, and between two
stretches what its owner hands it (``between``: the serve runs its commands and
reads the servos' health there).  A stretch ends early, when the next cycle is due,
once ``wake`` is set: work that comes waits at most a cycle.  While ``cycling()`` is
false (torque off, or after a fault) it only waits for ``wake``.  A fault from a
stretch of cycles (a bus error, a move that timed out, any other error) comes after
the loop's controlled stop; one from the owner's work comes as it is.  Either goes to
``on_fault`` (by default it is kept in ``error``, and the cycling stops until it is
taken), and the thread carries on: it never ends but by ``close``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from gimbalctl.control.clock import Clock

STRETCH_S = 0.02  # the longest the loop cycles between two looks at its owner's work
_BRAKE_WAIT_S = 10.0  # on close, the longest it waits (loop time) for the joints to stop


class BackgroundLoop:
    """A thread that drives the control loop with ``step(seconds, wake)`` (see module)."""

    def __init__(self, step: Callable[[float, threading.Event], None], clock: Clock, *,
                 cycling: Callable[[], bool] | None = None,
                 on_fault: Callable[[Exception], None] | None = None,
                 between: Callable[[], None] | None = None,
                 wake: threading.Event | None = None, name: str = "gimbalctl-loop") -> None:
        self.clock = clock
        self.wake = wake if wake is not None else threading.Event()
        self._step = step
        self.error: Exception | None = None  # the last fault, kept by default
        self._cycling = cycling or (lambda: self.error is None)
        self._on_fault = on_fault or self._keep
        self._between = between
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    @property
    def alive(self) -> bool:
        """True from ``start`` until ``close`` has ended the thread."""
        return self._thread.is_alive()

    @property
    def here(self) -> bool:
        """True when called from the loop's own thread."""
        return threading.current_thread() is self._thread

    def take_error(self) -> Exception | None:
        """The fault kept (then forgotten: the cycling goes on), if any."""
        error, self.error = self.error, None
        return error

    def _keep(self, error: Exception) -> None:
        self.error = error

    def start(self) -> None:
        """Start the thread."""
        self._thread.start()

    def close(self, brake: Callable[[], None], moving: Callable[[], bool]) -> None:
        """``brake``, let the loop run until nothing is ``moving`` (on its clock: a simulated
        stop takes simulated seconds), then end the thread (idempotent)."""
        if not self._thread.is_alive():
            return
        brake()
        deadline = self.clock.monotonic() + _BRAKE_WAIT_S
        while moving() and self._thread.is_alive() and self.clock.monotonic() < deadline:
            self.clock.sleep(0.005)
        self._halt.set()
        self.wake.set()  # an idle loop looks up at once
        self._thread.join()

    def _run(self) -> None:
        while True:
            last = self._halt.is_set()  # halted: one more look at the owner's work, then out
            try:
                if self._between is not None:
                    self._between()  # what came meanwhile is answered, not left waiting
                if last:
                    return
                if self._cycling():
                    self._step(STRETCH_S, self.wake)
                else:
                    self.clock.wait(self.wake, STRETCH_S)
                    self.wake.clear()
            except Exception as exc:  # (see the module) the owner hears of it; the loop runs on
                self._on_fault(exc)
                if last:
                    return
