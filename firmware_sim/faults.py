"""Seeded, reproducible fault injection on the simulated bus.

Wire faults are decided per reply frame by one seeded random generator (a frame dropped, a
byte flipped); ``delay_ms`` makes every answer late by a fixed time. Timed faults fire once the
simulated time since the port opened reaches them (a servo that vanishes from the bus and
comes back, a hardware error raised in a servo). The same options and seed give the same faults.
A vanished servo carries the wall-clock time its power returns, so a window that outlasts the
process still ends: the next process to load the bus powers it up then.

URL options (see ``parse_faults``)::

    drop=P  corrupt=P  delay_ms=D  seed=N
    vanish=ID@T0-T1       (servo ID unpowered from T0 s to T1 s; it powers up again after)
    fault=ID:KIND@T       (KIND: overload, overheating, voltage, encoder, shock)

``vanish`` and ``fault`` may repeat, or list several items separated by commas.

Every simulated port makes a plan and an injector, faults or not, so they are cheap to
define and to make: the records are named tuples (a dataclass takes a millisecond to
define), and ``random`` is imported only for a plan with wire faults.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple, TypeVar

if TYPE_CHECKING:
    import random

    from firmware_sim.bus import SimBus
    from firmware_sim.servo import SimServo

T = TypeVar("T", int, float)

HARDWARE_FAULTS = ("overload", "overheating", "voltage", "encoder", "shock")


class TimedFault(NamedTuple):
    """A change to one servo at simulated time ``at`` (seconds since the port opened)."""

    at: float
    servo_id: int
    what: str  # a HARDWARE_FAULTS kind, "vanish" or "return"
    until: float = 0.0  # for "vanish": when the power returns (simulated time)

    @property
    def option(self) -> str:
        """The URL option that asks for this fault."""
        return "fault" if self.what in HARDWARE_FAULTS else "vanish"

    def fire(self, servo: SimServo, wall: float) -> None:
        """Apply the fault to ``servo``; ``wall`` is the wall-clock time it happens."""
        if self.what == "vanish":
            servo.power_off(until=wall + self.until - self.at)
        elif self.what == "return":
            servo.power_on()
        else:
            servo.raise_hardware_error(self.what)


class FaultPlan(NamedTuple):
    """Which faults to inject; parsed from URL options, all off by default."""

    drop: float = 0.0
    corrupt: float = 0.0
    delay_s: float = 0.0
    seed: int = 0
    timed: tuple[TimedFault, ...] = ()

    def check(self, bus: SimBus) -> None:
        """ValueError if a timed fault names a servo not on ``bus`` or a hardware error
        its model does not have."""
        for fault in self.timed:
            servo = bus.servo(fault.servo_id)
            if servo is None:
                raise ValueError(f"option {fault.option}: no servo {fault.servo_id} on the bus")
            kinds = servo.model.rules.hardware_bits
            if fault.what in HARDWARE_FAULTS and fault.what not in kinds:
                raise ValueError(f"option {fault.option}: {servo.model.name} has no "
                                 f"{fault.what} error (it has {', '.join(kinds)})")


NO_FAULTS = FaultPlan()


class WireFault(NamedTuple):
    """What happens to one reply frame on the wire."""

    frame: bytes | None  # None: the frame never reaches the host
    note: str | None  # "drop", "corrupt" or None


class FaultInjector:
    """Applies a ``FaultPlan``: the random decisions come from one generator seeded once.

    ``bus`` holds the servos whose power returns later (left so by another process).
    """

    def __init__(self, plan: FaultPlan, bus: SimBus | None = None) -> None:
        self.plan = plan
        self.bus = bus
        self._rng: random.Random | None = None
        if plan.drop or plan.corrupt:
            import random

            self._rng = random.Random(plan.seed)
        now = time.time()
        returns = [TimedFault(max(0.0, s.returns_at - now), s.servo_id, "return")
                   for s in (bus.servos if bus else ())
                   if not s.powered and s.returns_at is not None]
        self._pending = sorted([*plan.timed, *returns], key=lambda f: f.at)

    def due(self, elapsed: float) -> list[TimedFault]:
        """Timed faults at or before ``elapsed``, in time order; each is returned once."""
        n = 0
        while n < len(self._pending) and self._pending[n].at <= elapsed:
            n += 1
        fired, self._pending = self._pending[:n], self._pending[n:]
        return fired

    def on_reply(self, frame: bytes) -> WireFault:
        """Decide the fate of one reply frame (the draws happen in a fixed order)."""
        rng = self._rng
        if rng is None:  # a plan without wire faults
            return WireFault(frame, None)
        if self.plan.drop and rng.random() < self.plan.drop:
            return WireFault(None, "drop")
        if self.plan.corrupt and rng.random() < self.plan.corrupt:
            index = rng.randrange(len(frame))
            flipped = bytearray(frame)
            flipped[index] ^= rng.randrange(1, 256)
            return WireFault(bytes(flipped), "corrupt")
        return WireFault(frame, None)


def _probability(option: str, text: str) -> float:
    value = _number(option, text, float)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"option {option}={text}: a probability must lie in [0, 1]")
    return value


def _number(option: str, text: str, kind: Callable[[str], T]) -> T:
    """``text`` as a finite number of ``kind``; ValueError naming the option."""
    try:
        value = kind(text)
    except ValueError:
        raise ValueError(f"option {option}={text}: not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"option {option}={text}: not a finite number")
    return value


def _servo_id(option: str, text: str) -> int:
    value = _number(option, text, int)
    if not 0 <= value <= 253:
        raise ValueError(f"option {option}: servo id {value} outside 0..253")
    return value


def _parse_vanish(item: str) -> list[TimedFault]:
    ident, sep, window = item.partition("@")
    start, dash, end = window.partition("-")
    if not (sep and dash):
        raise ValueError(f"option vanish={item}: expected ID@T0-T1")
    servo_id = _servo_id("vanish", ident)
    t0, t1 = _number("vanish", start, float), _number("vanish", end, float)
    if not 0.0 <= t0 < t1:
        raise ValueError(f"option vanish={item}: need 0 <= T0 < T1")
    return [TimedFault(t0, servo_id, "vanish", until=t1), TimedFault(t1, servo_id, "return")]


def _parse_fault(item: str) -> TimedFault:
    ident, colon, rest = item.partition(":")
    kind, at, when = rest.partition("@")
    if not (colon and at):
        raise ValueError(f"option fault={item}: expected ID:KIND@T")
    if kind not in HARDWARE_FAULTS:
        raise ValueError(f"option fault={item}: kind must be one of {', '.join(HARDWARE_FAULTS)}")
    t = _number("fault", when, float)
    if t < 0:
        raise ValueError(f"option fault={item}: time must be >= 0")
    return TimedFault(t, _servo_id("fault", ident), kind)


def _items(values: list[str]) -> list[str]:
    return [item for value in values for item in value.split(",") if item]


def parse_faults(options: dict[str, list[str]]) -> FaultPlan:
    """Build a plan from URL options, removing the keys it understands from ``options``."""
    def last(key: str) -> str | None:
        values = options.pop(key, None)
        return values[-1] if values else None

    drop, corrupt, delay, seed = last("drop"), last("corrupt"), last("delay_ms"), last("seed")
    timed = [f for item in _items(options.pop("vanish", [])) for f in _parse_vanish(item)]
    timed += [_parse_fault(item) for item in _items(options.pop("fault", []))]
    delay_ms = 0.0 if delay is None else _number("delay_ms", delay, float)
    if delay_ms < 0:
        raise ValueError(f"option delay_ms={delay}: must be >= 0")
    return FaultPlan(
        drop=0.0 if drop is None else _probability("drop", drop),
        corrupt=0.0 if corrupt is None else _probability("corrupt", corrupt),
        delay_s=delay_ms / 1000.0,
        seed=0 if seed is None else _number("seed", seed, int),
        timed=tuple(timed),
    )
