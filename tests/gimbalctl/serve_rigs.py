"""A serve's controller on a fresh simulated bus, in real time, for the serve tests."""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager

from gimbalctl import GimbalConfig, default_config
from gimbalctl.gimbal import Gimbal
from gimbalctl.serve.controller import Controller

_names = itertools.count()


def sim_config(options: str = "timing=none", config: GimbalConfig | None = None) -> GimbalConfig:
    """The built-in gimbal (or ``config``) on a fresh, unsaved ``sim://`` bus."""
    name = f"serve{next(_names)}"
    return (config or default_config()).with_port(f"sim://{name}?state=none&{options}")


@contextmanager
def running_controller(config: GimbalConfig | None = None,
                       options: str = "timing=none") -> Iterator[Controller]:
    """A started controller on its own simulated bus; braked and closed afterwards."""
    with Gimbal.open(sim_config(options, config)) as gimbal:
        controller = Controller(gimbal)
        controller.start()
        try:
            yield controller
        finally:
            controller.close()


def joints_deg(controller: Controller) -> tuple[float, float, float]:
    """The joints at the last control cycle, degrees."""
    a, b, c = (math.degrees(v) for v in controller.pose.joints)
    return a, b, c


def still(controller: Controller, seconds: float = 0.3) -> tuple[float, float, float]:
    """The joints once they have stopped changing for ``seconds``."""
    last = joints_deg(controller)
    while True:
        time.sleep(seconds)
        now = joints_deg(controller)
        if max(abs(a - b) for a, b in zip(now, last, strict=True)) < 0.05:
            return now
        last = now
