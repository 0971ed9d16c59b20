"""The motor model of a simulated servo: horn position, speed, load and heat in closed form.

What the firmware asks of the motor is a ``Drive`` (torque on or off, a position target or a
goal velocity, the profile's speed and acceleration caps, the external torque on the horn).
Under a fixed drive the motion is a few phases of constant acceleration (a trapezoid from any
starting speed, a ramp to a goal velocity, a constant back-driven speed), so ``Motor.run``
evaluates the state any time later in a handful of steps, whether that is 1 ms or 30 days:
a reply costs the same however long the servos have moved, and a state of any age loads at
once. Temperature follows a first-order law, solved exactly within each phase.  A drive is
a named tuple and a phase a plain one: the simulator runs in its host's thread, and a few are
made for every instruction the bus hears.
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

AMBIENT_C = 25.0
# Simulation parameters (not datasheet facts): time to reach no-load speed at stall torque
# (sets the rotor inertia), heating at 100 % load, cooling time constant, and how long
# a load at 100 % must persist before the firmware flags an overload.
ACCEL_TIME_S = 0.05
HEAT_C_PER_S = 0.5
COOL_TAU_S = 300.0
OVERLOAD_TIME_S = 1.0
BACKDRIVE_FRICTION = 0.05  # fraction of stall torque needed to turn a torque-off horn
_EPS = 1e-9

Event = Literal["overload", "overheating"]


class Drive(NamedTuple):
    """What the firmware makes the motor do until something changes.

    Positions in ticks of the horn (multi-turn), speeds in ticks/s, accelerations in
    ticks/s², the external torque as a signed fraction of stall torque.
    """

    torque: bool
    target: float | None  # position to reach and hold; None: come to rest (or velocity)
    velocity: float | None  # goal velocity (velocity mode), else None
    vmax: float
    amax: float
    accel_cap: float  # acceleration at stall torque: the scale of the load
    free_speed: float  # no-load speed: how fast torque beyond the hold back-drives the horn
    external: float = 0.0


# A phase of constant acceleration: (duration in seconds (inf: the last phase), acceleration,
# velocity at its start, the signed fraction of stall torque the motor delivers, the
# position reached exactly at its end or None).
_Phase = tuple[float, float, float, float, float | None]


def _rest_to(target: float, x: float, v: float, vmax: float,
             amax: float) -> list[tuple[float, float]]:
    """(duration, accel) phases from (x, v) to rest at ``target``: decelerate, accelerate,
    cruise, decelerate, never above ``vmax`` once under it."""
    phases: list[tuple[float, float]] = []
    for _ in range(4):  # at most: slow to vmax, stop an overshoot, then one trapezoid
        d = target - x
        if abs(d) < _EPS and abs(v) < _EPS:
            return phases
        s = math.copysign(1.0, d) if abs(d) >= _EPS else -math.copysign(1.0, v)
        u, d = s * v, abs(d)  # speed toward the target, distance to it
        if u > vmax + _EPS:  # too fast: slow to vmax first
            t = (u - vmax) / amax
            phases.append((t, -s * amax))
            x, v = x + s * (u * t - amax * t * t / 2), s * vmax
            continue
        stop = u * u / (2 * amax) if u > 0 else 0.0
        if u > 0 and stop >= d * (1 - 1e-6):
            if stop <= d * (1 + 1e-6) or d < _EPS:  # decelerating onto the target
                if d < _EPS:
                    phases.append((u / amax, -s * amax))
                    x, v = x + s * stop, 0.0
                    continue
                a = u * u / (2 * d)
                phases.append((u / a, -s * a))
                return phases
            t = u / amax  # overshoot: stop, then come back
            phases.append((t, -s * amax))
            x, v = x + s * stop, 0.0
            continue
        if u < 0:  # moving away: stop first
            t = -u / amax
            phases.append((t, s * amax))
            x, v = x - s * u * u / (2 * amax), 0.0
            continue
        peak = min(vmax, math.sqrt(amax * d + u * u / 2))
        t_up = (peak - u) / amax
        t_down = peak / amax
        cruise = (d - (peak * peak - u * u) / (2 * amax) - peak * peak / (2 * amax)) / peak
        phases += [(t_up, s * amax), (max(0.0, cruise), 0.0), (t_down, -s * amax)]
        return phases
    return phases


class Motor:
    """The physical state of one servo's horn and windings."""

    def __init__(self, position: float) -> None:
        self.position = position  # ticks, multi-turn
        self.velocity = 0.0  # ticks/s
        self.temperature = AMBIENT_C
        self.load = 0.0  # signed fraction of stall torque the motor delivers
        self.overload_s = 0.0  # how long the load has been at 100 %
        self.clock_s = 0.0  # time the motor has run (the firmware's tick)

    def _phases(self, drive: Drive) -> list[_Phase]:
        """The motion under ``drive`` from now on; the last phase lasts for ever."""
        ext = drive.external
        if not drive.torque or abs(ext) > 1.0:
            # Back-driven horn: torque beyond what holds it turns it along the speed line.
            hold = 1.0 if drive.torque else BACKDRIVE_FRICTION
            excess = max(0.0, abs(ext) - hold)
            speed = math.copysign(excess * drive.free_speed, ext) if excess else 0.0
            load = -math.copysign(1.0, ext) if drive.torque else 0.0
            return [(math.inf, 0.0, speed, load, None)]
        v = self.velocity
        velocity, target, accel_cap = drive.velocity, drive.target, drive.accel_cap
        if velocity is not None:
            change = velocity - v
            steps = [] if abs(change) < _EPS else [
                (abs(change) / drive.amax, math.copysign(drive.amax, change))]
            final_v, snap = velocity, None
        elif target is not None and drive.vmax > 0 and drive.amax > 0:
            steps = _rest_to(target, self.position, v, drive.vmax, drive.amax)
            final_v, snap = 0.0, target
        elif target is not None:  # no speed allowed: the horn holds where it is
            steps, final_v, snap = [], 0.0, None
        else:
            steps = [] if abs(v) < _EPS else [(abs(v) / accel_cap,
                                               -math.copysign(accel_cap, v))]
            final_v, snap = 0.0, None
        if snap is not None and not steps:  # already there, but for rounding
            steps = [(0.0, 0.0)]
        phases: list[_Phase] = []
        last = len(steps) - 1
        for n, (duration, accel) in enumerate(steps):
            phases.append((duration, accel, v, accel / accel_cap - ext,
                           snap if n == last else None))
            v += accel * duration
        phases.append((math.inf, 0.0, final_v, -ext, None))
        return phases

    def run(self, dt: float, drive: Drive, temperature_limit: float,
            latched: frozenset[Event]) -> tuple[float, Event | None]:
        """Move on by up to ``dt`` seconds under ``drive``; stop early at the first fault
        not in ``latched`` (an overload held for OVERLOAD_TIME_S, the temperature above
        ``temperature_limit``). Returns the time run and that fault, if any."""
        done = 0.0
        torque = drive.torque
        for duration, accel, velocity, load, snap_to in self._phases(drive):
            rest = dt - done
            span = rest if rest < duration else duration  # min(), without the call
            steady = _steady_temperature(load)
            event, t = self._first_event(load, steady, span, torque, temperature_limit, latched)
            # The state t seconds into the phase (its exact end state if it ran in full).
            self.clock_s += t
            if snap_to is not None and event is None and span == duration:
                self.position, self.velocity = snap_to, 0.0
            else:
                self.position += velocity * t + accel * t * t / 2
                self.velocity = velocity + accel * t
            self.load = load
            self.temperature = steady + (self.temperature - steady) * math.exp(-t / COOL_TAU_S)
            self.overload_s = self.overload_s + t if abs(load) >= 1.0 else 0.0
            done += t
            if event or done >= dt:
                return done, event
        return done, None

    def _first_event(self, load: float, steady: float, span: float, torque: bool, limit: float,
                     latched: frozenset[Event]) -> tuple[Event | None, float]:
        """The first fault within ``span`` of a phase delivering ``load`` (whose temperature
        tends to ``steady``) and when, or None and ``span``; overheating wins a tie."""
        event: Event | None = None
        first = span
        if "overload" not in latched and torque and abs(load) >= 1.0:
            at = max(0.0, OVERLOAD_TIME_S - self.overload_s)
            if at < span:
                event, first = "overload", at + _EPS
        if "overheating" not in latched:
            heat: float | None = None
            if self.temperature > limit:
                heat = 0.0
            elif steady > limit:
                at = -COOL_TAU_S * math.log((limit - steady) / (self.temperature - steady))
                if at < span:
                    heat = at + _EPS
            if heat is not None and (event is None or heat <= first):
                event, first = "overheating", heat
        return event, min(first, span)

    def stop(self) -> None:
        """The horn stands still at once (power-on, a torque-off horn with no load)."""
        self.velocity = 0.0


def _steady_temperature(load: float) -> float:
    """Where the winding temperature settles under a constant ``load``."""
    if not -1.0 <= load <= 1.0:  # (most loads are within: no clamping to pay for)
        load = max(-1.0, min(1.0, load))
    return AMBIENT_C + HEAT_C_PER_S * load * load * COOL_TAU_S
