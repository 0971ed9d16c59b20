"""A recording under way: the loop's telemetry, one row per cycle, to a file.

``Gimbal.record(path)`` gives one; ``stop()`` (or the end of a ``with`` block, or the
gimbal's close) ends it.  A recording that fails stops by itself and says why
(``error``); the gimbal's status shows it.
"""

from __future__ import annotations

from pathlib import Path

from gimbalctl.bus.joints import JointBus
from gimbalctl.control.loop import Controller
from gimbalctl.control.telemetry import Recorder
from gimbalctl.mechanism.kinematics import GimbalModel, Joints
from gimbalctl.orientation.quaternion import Quaternion


class Recording:
    """The telemetry of ``control``'s cycles written to ``path`` (.csv, or JSON lines; a
    regular file only: OSError otherwise), timed from now."""

    def __init__(self, path: str | Path, model: GimbalModel, bus: JointBus,
                 control: Controller) -> None:
        self._recorder = recorder = Recorder(path, model.names, bus.health)
        self._control = control
        t0 = control.clock.monotonic()

        def write(now: float, meant: Quaternion, goal: Joints, measured: Joints) -> None:
            # On a head the error is the pointing error: the roll it cannot give (its free
            # joint, which turns fast enough to swing a whole cycle behind) is no error.
            recorder.write(now - t0, meant, goal, measured, model.miss(measured, meant),
                           model.lock_distance(measured))

        self._write = write
        control.on_cycle = write

    @property
    def path(self) -> Path:
        """The file written to."""
        return self._recorder.path

    @property
    def error(self) -> str | None:
        """Why the recording stopped by itself, if it did."""
        return self._recorder.error

    @property
    def active(self) -> bool:
        """True until it is stopped or fails."""
        return self._control.on_cycle is self._write and self._recorder.error is None

    def stop(self) -> None:
        """Close the file (idempotent)."""
        if self._control.on_cycle is self._write:
            self._control.on_cycle = None
        self._recorder.close()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
