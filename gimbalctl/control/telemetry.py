"""Control-loop telemetry: one row per cycle to CSV or JSON lines, and reading it back.

The loop's own statistics are in ``control.timing`` (a status reports them without
importing this); they are named here too, where the control loop finds them.
csv is imported where it is used.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import math
import os
import queue
import stat
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from gimbalctl.control.timing import LoopStats, LoopTimer
from gimbalctl.orientation.quaternion import Quaternion

log = logging.getLogger(__name__)

__all__ = ["LoopStats", "LoopTimer", "Recorder", "Recording", "axis_column", "fields",
           "read_recording"]

Health = Callable[[int], tuple[float, float]]
"""Reads axis ``n``'s servo: (load in percent of its maximum, temperature in °C)."""

HEALTH_EVERY = 10
"""Cycles between two health reads (one servo each, in turn): a read costs a bus
transaction, and load and temperature change slowly next to the loop rate."""


AXIS_UNITS = {"goal": "deg", "measured": "deg", "velocity": "dps", "load": "pct",
              "temperature": "c"}
"""What a recording holds per axis, and its unit (the column name's last part)."""


def axis_column(kind: str, name: str) -> str:
    """The column of ``kind`` (a key of AXIS_UNITS) for axis ``name``: ``goal_pan_deg``."""
    return f"{kind}_{name}_{AXIS_UNITS[kind]}"


def fields(names: Sequence[str]) -> tuple[str, ...]:
    """The columns of a recording of the axes ``names``, each with its unit."""
    per_axis = tuple(axis_column(kind, name) for name in names for kind in AXIS_UNITS)
    return ("t_s", "target_w", "target_x", "target_y", "target_z", *per_axis,
            "orientation_error_deg", "lock_distance_deg")


class Recorder:
    """Writes a row per control cycle; ``.csv`` gives CSV, anything else JSON lines.

    Columns are named by axis, with units (see ``fields``): the commanded and measured
    joint angles, the measured joint speed (from successive measurements), each servo's
    load and temperature (read one servo every HEALTH_EVERY cycles; a row holds the last
    values read), the angle between the orientation the move means at that instant and
    the one the measured joints give (on a pan-tilt head, between their optical axes),
    and how far the joints are from gimbal lock (a head's keyhole).  A head's recording
    has columns for its two axes only.

    The control loop only hands each row over: a thread of the recorder's own formats
    and writes them, so a slow disk never holds up a cycle.  Only a regular file is
    written (a FIFO or a device is refused when opened).  A recording that fails (the
    disk full, a file that takes no writes, rows ``BACKLOG`` behind) stops itself and
    keeps the reason in ``error``; the loop runs on.
    """

    BACKLOG = 3000
    """Rows waiting to be written before the recording gives up (30 s at 100 Hz)."""

    def __init__(self, path: str | Path, names: Sequence[str],
                 health: Health | None = None) -> None:
        self.path = Path(path)
        self.fields = fields(names)
        self._axes = len(names)
        self._health = health
        self._loads = [math.nan] * self._axes
        self._temperatures = [math.nan] * self._axes
        self._cycles = 0
        self._last: tuple[float, Sequence[float]] | None = None
        self.error: str | None = None
        self._file = _open_regular(self.path)
        self._rows: queue.Queue[list[float] | None] = queue.Queue(self.BACKLOG)
        import csv

        self._csv = csv.writer(self._file) if self.path.suffix.lower() == ".csv" else None
        try:
            if self._csv is not None:
                self._csv.writerow(self.fields)
            self._file.flush()
        except OSError:
            self._file.close()
            raise
        self._writer = threading.Thread(target=self._write_rows, daemon=True,
                                        name="gimbalctl-recorder")
        self._writer.start()

    def write(self, t: float, target: Quaternion, goal: Sequence[float],
              measured: Sequence[float], error: float, lock_distance: float) -> None:
        """Hand over one cycle (radians in, degrees out); nothing once it has failed."""
        if self.error is not None:
            return
        if self._health is not None and self._cycles % HEALTH_EVERY == 0:
            n = (self._cycles // HEALTH_EVERY) % self._axes
            self._loads[n], self._temperatures[n] = self._health(n)
        self._cycles += 1
        speeds = [math.nan] * self._axes
        if self._last is not None and t > self._last[0]:
            dt = t - self._last[0]
            speeds = [(m - p) / dt for m, p in zip(measured, self._last[1], strict=True)]
        self._last = (t, tuple(measured))
        per_axis = [v for n in range(self._axes) for v in (
            math.degrees(goal[n]), math.degrees(measured[n]), math.degrees(speeds[n]),
            self._loads[n], self._temperatures[n])]
        try:
            self._rows.put_nowait([round(t, 6), *target.as_wxyz(), *per_axis,
                                   math.degrees(error), math.degrees(lock_distance)])
        except queue.Full:
            self._failed(f"the file took no rows for {self.BACKLOG} cycles")

    def _write_rows(self) -> None:
        """The writer thread: each row to the file as it comes (line by line, for
        ``tail -f``), until the end of the recording or a failure."""
        while (row := self._rows.get()) is not None:
            try:
                if self._csv is not None:
                    self._csv.writerow(["" if math.isnan(v) else v for v in row])
                else:
                    self._file.write(json.dumps({k: None if math.isnan(v) else v
                                                 for k, v in zip(self.fields, row,
                                                                 strict=True)}) + "\n")
                self._file.flush()
            except (OSError, ValueError) as exc:  # (ValueError: written after a close)
                self._failed(getattr(exc, "strerror", None) or str(exc))
                return

    def _failed(self, reason: str) -> None:
        if self.error is None:
            self.error = f"recording to {self.path} stopped: {reason}"
            log.warning("%s", self.error)

    def close(self) -> None:
        """Write what is waiting, then close the file (idempotent)."""
        if self._writer.is_alive():
            with contextlib.suppress(queue.Full):
                self._rows.put(None, timeout=5.0)
            self._writer.join(timeout=5.0)
        with contextlib.suppress(OSError):
            self._file.close()


def _open_regular(path: Path) -> IO[str]:
    """``path`` opened to write text, line-buffered; OSError unless it is a regular file
    (a FIFO would block the opener, a device or /proc entry take writes that fail)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NONBLOCK | os.O_CLOEXEC,
                 0o644)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(errno.EINVAL, "not a regular file")
        os.set_blocking(fd, True)
        return open(fd, "w", newline="", encoding="utf-8", buffering=1)
    except BaseException:
        os.close(fd)
        raise


MAX_RECORDING_BYTES = 256 << 20
"""A recording bigger than this is not one of ours (an hour at 100 Hz is about 100 MB)."""


@dataclass(frozen=True, slots=True)
class Recording:
    """A ``--record`` file read back: the axis names and each column's values (NaN where a
    row has none)."""

    names: tuple[str, ...]
    columns: dict[str, list[float]]

    def axis(self, kind: str, name: str) -> list[float]:
        """The ``kind`` column (goal, measured, velocity, load, temperature) of axis ``name``."""
        return self.columns[axis_column(kind, name)]

    @property
    def lock(self) -> str:
        """What ``lock_distance_deg`` is the distance from: gimbal lock, or on a pan-tilt
        head (two axes recorded) its keyhole."""
        return "the keyhole" if len(self.names) == 2 else "gimbal lock"


def read_recording(path: str | Path) -> Recording:
    """Read a CSV or JSON-lines recording; ValueError naming the file and what is wrong."""
    path = Path(path)
    try:
        with path.open("rb") as file:
            raw = file.read(MAX_RECORDING_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_RECORDING_BYTES:
        raise ValueError(f"{path}: larger than {MAX_RECORDING_BYTES >> 20} MB: not a recording")
    try:
        lines = raw.decode("utf-8").splitlines()
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text: not a recording") from None
    if not lines:
        raise ValueError(f"{path}: empty: not a recording")
    if lines[0].startswith("{"):
        rows = [_json_row(path, n, line) for n, line in enumerate(lines, 1) if line.strip()]
        header = tuple(rows[0])
    else:
        import csv

        table = list(csv.reader(lines))
        header = tuple(table[0])
        rows = [dict(zip(header, row, strict=False)) for row in table[1:]]
    names = tuple(k[len("goal_"):-len("_deg")] for k in header
                  if k.startswith("goal_") and k.endswith("_deg"))
    if not rows or not names or header != fields(names):
        raise ValueError(f"{path}: not a gimbalctl recording (expected the columns "
                         f"{', '.join(fields(names or ('AXIS',))[:6])}, ...)")
    columns = {k: [_value(path, n, k, row.get(k)) for n, row in enumerate(rows, 2)]
               for k in header}
    return Recording(names, columns)


def _json_row(path: Path, line_number: int, line: str) -> dict[str, object]:
    try:
        row = json.loads(line)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}:{line_number}: not JSON: {exc.msg}") from None
    if not isinstance(row, dict):
        raise ValueError(f"{path}:{line_number}: not a JSON object")
    return row


def _value(path: Path, row: int, key: str, value: object) -> float:
    """A cell as a float; empty and null are NaN (a value not measured in that cycle)."""
    if value is None or value == "":
        return math.nan
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{path}: row {row}: {key}: {value!r} is not a number") from None
    if not math.isfinite(number):
        raise ValueError(f"{path}: row {row}: {key}: {value!r} is not finite")
    return number
