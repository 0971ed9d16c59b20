"""The clock the control loop runs on: real time, or a simulator's (its clocks fit).

Everything that keeps time in a loop (its periods, a move's timeout, the serve's
status and idle waits) asks this clock, so under a simulated port a move takes
simulated seconds and a test steps through it without waiting.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol


class Clock(Protocol):
    """What the control loop and the serve need of a clock (the simulator's clocks fit)."""

    def monotonic(self) -> float: ...

    def sleep(self, dt: float) -> None: ...

    def wait(self, event: threading.Event, timeout: float) -> bool:
        """Until ``event`` is set or ``timeout`` s of this clock's time have passed; whether
        it is set."""
        ...


class SystemClock:
    """Real time."""

    def monotonic(self) -> float:
        return time.monotonic()

    def sleep(self, dt: float) -> None:
        if dt > 0:
            time.sleep(dt)

    def wait(self, event: threading.Event, timeout: float) -> bool:
        return event.wait(timeout) if timeout > 0 else event.is_set()
