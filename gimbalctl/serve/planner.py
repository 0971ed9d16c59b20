"""Dry runs planned in a process of their own, beside the serve.

Python runs one thread of a process at a time.  A plan takes a few milliseconds of
CPU, and clients asking for many (``goto --dry-run`` through a serve, a panel
previewing moves) would take them from the control loop if they were planned in the
serve's process, whatever thread did it.  The worker plans from the joint state the
loop gave and sends back the plan's record, which is all a dry run answers with.
It starts with the serve (``start``) or the first dry run, writes nothing to the
serve's output, and ends with the serve, killed or not.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from gimbalctl.config.rig import GimbalConfig
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.motion.planning import plan_to
from gimbalctl.motion.trajectory import JointState
from gimbalctl.orientation.targets import Absolute
from gimbalctl.records import plan_record


class Planner:
    """Plans records for one gimbal config, in a worker process."""

    def __init__(self, config: GimbalConfig) -> None:
        self._config = config
        self._pool: ProcessPoolExecutor | None = None
        self._starting = threading.Lock()
        self._broken = threading.Event()

    def start(self) -> None:
        """Start the worker now, so that the first dry run does not wait for it."""
        self._submit(_ready)

    def plan_record(self, start: JointState, target: Absolute, speed: float | None = None,
               duration: float | None = None, path: str | None = None
               ) -> Future[dict[str, Any]]:
        """The record of the move from ``start`` to ``target`` (as ``Gimbal.plan`` would
        plan it), or the error planning raised (BrokenProcessPool: the worker died while
        planning it; the next plan starts a new one)."""
        return self._submit(_plan, start, target, speed, duration, path)

    def _submit(self, job: Callable[..., Any], *args: Any) -> Future[Any]:
        try:
            future = self._worker().submit(job, *args)
        except BrokenProcessPool:  # the worker died while idle: once more, with a new one
            self._broken.set()
            future = self._worker().submit(job, *args)
        future.add_done_callback(self._check)
        return future

    def _worker(self) -> ProcessPoolExecutor:
        with self._starting:
            if self._pool is not None and self._broken.is_set():  # the worker died: anew
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
            if self._pool is None:
                self._broken.clear()
                self._pool = ProcessPoolExecutor(
                    1, mp_context=multiprocessing.get_context("spawn"),
                    initializer=_start, initargs=(self._config, os.getpid()))
            return self._pool

    def _check(self, done: Future[Any]) -> None:
        if not done.cancelled() and isinstance(done.exception(), BrokenProcessPool):
            self._broken.set()

    def worker_pid(self) -> int:
        """The worker's process id (it starts, if it has not)."""
        pid: int = self._submit(os.getpid).result()
        return pid

    def close(self) -> None:
        """End the worker (idempotent)."""
        with self._starting:
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


_WATCH_S = 0.2  # how often the worker looks whether the serve is still there
_worker: tuple[GimbalModel, GimbalConfig] | None = None


def _start(config: GimbalConfig, serve: int) -> None:
    """In the worker: the model to plan with; its output to nowhere (it is the serve's,
    and whoever reads the serve's would wait for the worker too); a watch on the serve."""
    global _worker
    _worker = (GimbalModel.from_config(config), config)
    nowhere = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(nowhere, fd)
    threading.Thread(target=_watch, args=(serve,), daemon=True).start()


def _watch(serve: int) -> None:
    """End the worker once the serve is gone (killed: it could not say so)."""
    while os.getppid() == serve:
        time.sleep(_WATCH_S)
    os._exit(0)


def _ready() -> None:
    """Nothing: a first job, so the worker starts."""


def _plan(start: JointState, target: Absolute, speed: float | None, duration: float | None,
          path: str | None) -> dict[str, Any]:
    assert _worker is not None
    model, config = _worker
    control = config.control
    plan = plan_to(model, start, target, mode=path or control.path,
                   hold_tolerance=math.radians(control.singular_tolerance_deg), speed=speed,
                   duration=duration)
    return plan_record(model.names, plan)
