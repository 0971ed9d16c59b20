"""How regularly the control loop runs: the period between cycles, and overruns.

Apart from the recording (``telemetry``), so a one-shot status can report the figures of
a loop that has not run without importing what recording needs.
"""

from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple


class LoopStats(NamedTuple):
    """How regularly the control loop ran: periods in seconds over the recent cycles."""

    cycles: int
    rate_hz: float
    p50: float
    p99: float
    max: float
    overruns: int


class LoopTimer:
    """Collects the period between control cycles (the last few thousand)."""

    def __init__(self, rate_hz: float, keep: int = 5000) -> None:
        self.rate_hz = rate_hz
        self._periods: deque[float] = deque(maxlen=keep)
        self._last: float | None = None
        self.cycles = 0
        self.overruns = 0

    def tick(self, now: float) -> None:
        """Record a cycle that started at ``now``."""
        self.cycles += 1
        if self._last is not None:
            period = now - self._last
            self._periods.append(period)
            if period > 1.5 / self.rate_hz:
                self.overruns += 1
        self._last = now

    def restart(self) -> None:
        """Forget the last cycle time (the loop paused between moves)."""
        self._last = None

    def stats(self) -> LoopStats:
        """Median, 99th percentile and maximum period."""
        periods = sorted(self._periods)
        if not periods:
            return LoopStats(self.cycles, self.rate_hz, 0.0, 0.0, 0.0, self.overruns)
        import statistics

        p99 = periods[min(len(periods) - 1, math.ceil(0.99 * len(periods)) - 1)]
        return LoopStats(self.cycles, self.rate_hz, statistics.median(periods), p99,
                         periods[-1], self.overruns)
