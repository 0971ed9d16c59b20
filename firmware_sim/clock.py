"""Clocks for the simulated bus: real time, or stepped simulated time.

Both offer ``now()``/``monotonic()`` (seconds) and ``sleep(dt)``, the interface a control loop
needs, plus ``jump_to(t)``, which lets a reader that waits on the wire skip ahead when time is
simulated instead of spinning.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """What the bus link needs of a clock."""

    def now(self) -> float: ...

    def monotonic(self) -> float: ...

    def sleep(self, dt: float) -> None: ...

    def jump_to(self, t: float) -> bool: ...


class RealClock:
    """Wall time from ``time.monotonic``; cannot be moved."""

    def now(self) -> float:
        return time.monotonic()

    def monotonic(self) -> float:
        return time.monotonic()

    def sleep(self, dt: float) -> None:
        if dt > 0:
            time.sleep(dt)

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

    def jump_to(self, t: float) -> bool:
        """Move forward to ``t`` (never back)."""
        self._t = max(self._t, t)
        return True
