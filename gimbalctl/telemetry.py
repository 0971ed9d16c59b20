"""Control-loop telemetry: one row per cycle to CSV or JSON lines, and loop statistics."""

from __future__ import annotations

import csv
import json
import math
import statistics
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from gimbalctl.quaternion import Quaternion

FIELDS = ("t", "target_w", "target_x", "target_y", "target_z",
          "goal_1", "goal_2", "goal_3", "measured_1", "measured_2", "measured_3",
          "orientation_error_deg")


class Recorder:
    """Writes a row per control cycle; ``.csv`` gives CSV, anything else JSON lines.

    Joint columns are in degrees, in axis order; ``orientation_error_deg`` is the
    angle between the orientation the move means at that instant and the one
    the measured joints give.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        # Line-buffered: each cycle's row is in the file at once (for ``tail -f``).
        self._file: IO[str] = self.path.open("w", newline="", encoding="utf-8", buffering=1)
        self._csv = csv.writer(self._file) if self.path.suffix.lower() == ".csv" else None
        if self._csv is not None:
            self._csv.writerow(FIELDS)

    def write(self, t: float, target: Quaternion, goal: tuple[float, float, float],
              measured: tuple[float, float, float], error: float) -> None:
        """Append one cycle."""
        row = (round(t, 6), *target.as_wxyz(), *(math.degrees(v) for v in goal),
               *(math.degrees(v) for v in measured), math.degrees(error))
        if self._csv is not None:
            self._csv.writerow(row)
        else:
            self._file.write(json.dumps(dict(zip(FIELDS, row, strict=True))) + "\n")

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if not self._file.closed:
            self._file.close()


@dataclass(frozen=True, slots=True)
class LoopStats:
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
        p99 = periods[min(len(periods) - 1, math.ceil(0.99 * len(periods)) - 1)]
        return LoopStats(self.cycles, self.rate_hz, statistics.median(periods), p99,
                         periods[-1], self.overruns)
