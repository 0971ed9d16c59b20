"""A serve's controller on a fresh simulated bus, for the serve tests: in real time, or on
stepped simulated time that moves only when the test says (``stepped=True``).

On stepped time the control loop sleeps on a ``GatedClock`` over the simulator's manual
clock: however busy the machine, the loop cannot race ahead of the test's requests (and
lapse their setpoints), nor lag behind them.  The test lets time run with ``pass_time``,
``during`` (while it awaits a request that waits for the gimbal) and ``still``; a command a
request hands to the loop makes time run on just until the loop has carried it out
(``_Handover``), as the loop takes commands up between two cycles.
"""

from __future__ import annotations

import asyncio
import itertools
import math
import threading
import time
from collections.abc import Awaitable, Callable, Iterator
from concurrent.futures import Future
from contextlib import contextmanager
from typing import Any, TypeVar

from firmware_sim import state
from firmware_sim.clock import GatedClock, ManualClock
from gimbalctl import GimbalConfig, default_config
from gimbalctl.gimbal import Gimbal
from gimbalctl.serve.controller import ServeController

T = TypeVar("T")
STEP_S = 0.01  # how far simulated time runs at a time while a test waits on something in it
_names = itertools.count()


def sim_config(options: str = "timing=none", config: GimbalConfig | None = None) -> GimbalConfig:
    """The built-in gimbal (or ``config``) on a fresh, unsaved ``sim://`` bus."""
    name = f"serve{next(_names)}"
    return (config or default_config()).with_port(f"sim://{name}?state=none&{options}")


def bus_name(gimbal: Gimbal) -> str:
    """The ``sim://`` bus name of ``gimbal``'s port."""
    return gimbal.config.bus.port.split("://")[1].split("?")[0]


@contextmanager
def running_controller(config: GimbalConfig | None = None, options: str = "timing=none", *,
                       stepped: bool = False) -> Iterator[ServeController]:
    """A started controller on its own simulated bus; braked and closed afterwards.

    ``stepped``: on the simulator's time, gated (``gated(controller)`` is its clock)."""
    if stepped:
        options = f"{options}&clock=manual"
    with Gimbal.open(sim_config(options, config)) as gimbal:
        clock = None
        if stepped:
            inner = state.open_link(bus_name(gimbal)).clock
            assert isinstance(inner, ManualClock)
            gimbal.clock = clock = GatedClock(inner)
        controller = ServeController(gimbal)
        handover = _Handover(controller, clock) if clock is not None else None
        controller.start()
        try:
            yield controller
        finally:
            if handover is not None:
                handover.close()
            if clock is not None:
                clock.release()  # so the loop winds down: the brake takes what time it takes
            controller.close()


class _Handover:
    """Runs stepped time on, a loop cycle at a time, while a command handed to the controller
    waits for the loop (which carries commands out between two cycles): a request then
    completes without a step of the test's own, and time runs no further than that took."""

    def __init__(self, controller: ServeController, clock: GatedClock) -> None:
        self._clock = clock
        self._step = 1.0 / controller.gimbal.config.control.rate_hz
        self._waiting = 0
        self._closed = False
        self._changed = threading.Condition()
        submit = controller.submit

        def counted(job: Callable[[Gimbal], T], *, kind: str = "other") -> Future[T]:
            future = submit(job, kind=kind)
            with self._changed:
                self._waiting += 1
                self._changed.notify_all()
            future.add_done_callback(self._done)
            return future

        controller.submit = counted  # type: ignore[method-assign]
        self._thread = threading.Thread(target=self._run, name="serve-rig-handover",
                                        daemon=True)
        self._thread.start()

    def _done(self, future: Future[Any]) -> None:
        with self._changed:
            self._waiting -= 1
            self._changed.notify_all()

    def _run(self) -> None:
        while True:
            with self._changed:
                self._changed.wait_for(lambda: self._waiting > 0 or self._closed)
                if self._closed:
                    return
            self._clock.run(self._step)

    def close(self) -> None:
        with self._changed:
            self._closed = True
            self._changed.notify_all()
        self._thread.join()


def gated(controller: ServeController) -> GatedClock:
    """The stepped clock of a ``running_controller(stepped=True)``."""
    clock = controller.clock
    assert isinstance(clock, GatedClock), "not a stepped controller"
    return clock


def pass_time(controller: ServeController, seconds: float) -> None:
    """Let ``seconds`` of simulated time pass, and everything due in them happen."""
    gated(controller).run(seconds)


async def during(controller: ServeController, awaitable: Awaitable[T], limit: float = 120.0) -> T:
    """Await ``awaitable`` (a request that waits for a move or a run) while simulated time
    runs on, a step at a time, up to ``limit`` seconds of it."""
    clock = gated(controller)
    task = asyncio.ensure_future(awaitable)
    end = clock.monotonic() + limit
    while not task.done():
        assert clock.monotonic() < end, f"not done within {limit} s of simulated time"
        await asyncio.to_thread(clock.run, STEP_S)
    return task.result()


async def until(controller: ServeController, condition: Callable[[], bool],
                limit: float = 30.0) -> None:
    """Let simulated time run, a step at a time, until ``condition()`` holds (a request
    the test did not await has got under way), up to ``limit`` seconds of it."""
    clock = gated(controller)
    end = clock.monotonic() + limit
    while not condition():
        assert clock.monotonic() < end, f"not so within {limit} s of simulated time"
        await asyncio.to_thread(clock.run, STEP_S)


def joints_deg(controller: ServeController) -> tuple[float, float, float]:
    """The joints at the last control cycle, degrees."""
    a, b, c = (math.degrees(v) for v in controller.pose.joints)
    return a, b, c


def still(controller: ServeController, seconds: float = 0.3,
          limit: float = 60.0) -> tuple[float, float, float]:
    """The joints once they have stopped changing for ``seconds``: of simulated time on a
    stepped controller, else of wall time; at most ``limit`` seconds of it."""
    clock = controller.clock
    pause = clock.run if isinstance(clock, GatedClock) else time.sleep
    last = joints_deg(controller)
    for _ in range(math.ceil(limit / seconds)):
        pause(seconds)
        now = joints_deg(controller)
        if max(abs(a - b) for a, b in zip(now, last, strict=True)) < 0.05:
            return now
        last = now
    raise AssertionError(f"the joints never stood still for {seconds} s in {limit} s")
