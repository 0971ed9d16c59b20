"""A moving base for the stabilisation tests: a Gimbal on the simulator's stepped time,
fed its base's attitude at a rate and a delay, and the camera's earth-frame error seen.

The true base is a function of time; the feed samples it ``delay`` before each sample is
handed over (declared, or not), as an autopilot's estimate arrives late.  The error is
the angle between the true base ⊗ the measured joints' orientation and the earth-frame
target, taken each control cycle at the time the joints were read (the cycle's start:
the simulator answers at once with timing=none).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from gimbalctl import Gimbal, GimbalConfig, Quaternion, default_config
from gimbalctl.motion.base_motions import BaseMotion
from gimbalctl.motion.tracking import turning

_names = itertools.count()


@dataclass
class Run:
    """What a run saw: the time, the earth-frame error (deg) and the joints (rad) of each
    cycle."""

    t: list[float] = field(default_factory=list)
    error_deg: list[float] = field(default_factory=list)
    joints: list[tuple[float, float, float]] = field(default_factory=list)

    def after(self, t0: float) -> list[float]:
        """The errors from ``t0`` on."""
        return [e for t, e in zip(self.t, self.error_deg, strict=True) if t >= t0]


def rms(values: list[float]) -> float:
    return math.sqrt(math.fsum(v * v for v in values) / len(values))


@contextmanager
def stepped_gimbal(config: GimbalConfig | None = None) -> Iterator[Gimbal]:
    """A Gimbal on a fresh simulated bus on the simulator's stepped clock."""
    name = f"stab{next(_names)}"
    cfg = (config or default_config()).with_port(
        f"sim://{name}?state=none&timing=none&clock=manual")
    with Gimbal.open(cfg) as gimbal:
        yield gimbal


def fly(gimbal: Gimbal, motion: BaseMotion, seconds: float, *, feed_hz: float | None = 50.0,
        delay: float = 0.0, declared: bool = True, target: Quaternion | None = None,
        until_feed: float = math.inf, exact_rate: bool = False) -> Run:
    """Run the loop for ``seconds`` on ``motion``, fed at ``feed_hz`` (None: not fed) with
    ``delay``, up to ``until_feed`` s into the run (``exact_rate``: each sample with the
    base's true angular velocity); the error is against ``target`` (the earth-frame
    orientation wanted; level ahead by default)."""
    clock = gimbal.clock
    start = clock.monotonic()
    base = motion.at
    wanted = target or Quaternion.identity()
    period = 1.0 / gimbal.config.control.rate_hz
    run = Run()
    next_feed = clock.monotonic()
    while (now := clock.monotonic()) - start < seconds:
        if feed_hz is not None and now >= next_feed and now - start < until_feed:
            true_at = now - delay - start
            rate = turning(base(true_at), base(true_at + 1e-4), 1e-4) if exact_rate else None
            gimbal.base(base(true_at), rate, stamp=start + true_at if declared else now)
            next_feed += 1.0 / feed_hz
        gimbal.step(period)  # one cycle: the joints read at ``now``
        camera = base(now - start) * gimbal.orientation
        run.t.append(now - start)
        run.error_deg.append(math.degrees(camera.angle_to(wanted)))
        run.joints.append(gimbal.joints)
    return run
