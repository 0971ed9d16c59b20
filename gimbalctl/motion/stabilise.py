"""Holding the camera in the earth frame on a moving base.

The base's attitude comes as samples: the base's orientation in the earth frame (z up,
x along the feed's zero heading: north for MAVLink's autopilot), each stamped on the
loop's clock at the moment it was true (its arrival less the feed's declared delay),
with an angular velocity (rad/s about the earth's axes) given, or else differenced from
the sample before.  Between samples the attitude is extrapolated at that velocity, and
at its change where the feed's last velocities give one, for up to ``stale_after_s``;
older, the feed is stale.  A sample whose difference from the one before means a turn
faster than any vehicle makes (a reset, a jump) is taken as it is, not turning.

Targets are held in a frame S of the base's attitude B: roll and pitch each locked to
the horizon or following the base, yaw following the base's heading or locked to the
earth's zero heading.  The camera's target in the base is then B⁻¹ ⊗ S ⊗ target.
Without a fresh feed (before the first sample, or stale) S eases over ``ease_s``, a
smooth step from where it is, to the vehicle frame's: the base's own, turned about its
vertical by the last heading known where yaw is locked (roll and pitch are the base's:
no one knows them now), so the target becomes the base-relative one without a jump;
when the feed comes back it eases in again.  Switched off, S eases to the base's.

Pure bookkeeping: samples and times in, orientations out; the control loop asks.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

from gimbalctl.config.rig import StabiliseConfig
from gimbalctl.motion.tracking import Vector, turned_at, turning
from gimbalctl.orientation.quaternion import Quaternion

log = logging.getLogger(__name__)

MAX_BASE_RATE = 10.0  # rad/s (573°/s): a sample that turns faster than this from the last jumped
MAX_BASE_ACCEL = 200.0  # rad/s²: a change of turning beyond this is no motion to extrapolate
_ZERO: Vector = (0.0, 0.0, 0.0)
_UP = (0.0, 0.0, 1.0)
STATES = ("off", "waiting", "easing", "on", "stale")
"""What the stabiliser is doing: switched off; no sample yet; easing in or out; holding
the camera in the earth frame; the feed stale (easing out, or out)."""


@dataclass(frozen=True, slots=True)
class BaseSample:
    """The base's attitude at ``stamp``, turning at ``rate`` (rad/s about the earth's axes)
    and changing its turning at ``accel`` (rad/s²).  ``seen``: for a rate differenced
    from the sample before, that turning, as of ``seen_at`` (halfway between the two)."""

    attitude: Quaternion
    rate: Vector
    stamp: float
    accel: Vector = _ZERO
    seen: Vector | None = None
    seen_at: float = 0.0

    def at(self, t: float) -> Quaternion:
        """The attitude extrapolated to ``t`` (a turn of ω τ + α τ² / 2)."""
        tau = t - self.stamp
        x, y, z = (w + 0.5 * a * tau for w, a in zip(self.rate, self.accel, strict=True))
        return turned_at(self.attitude, (x, y, z), "base", tau)

    def rate_at(self, t: float) -> Vector:
        """The angular velocity extrapolated to ``t``."""
        tau = t - self.stamp
        x, y, z = (w + a * tau for w, a in zip(self.rate, self.accel, strict=True))
        return x, y, z


def _norm(v: Vector) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _bounded(change: tuple[float, ...]) -> Vector:
    """A change of turning (rad/s²), or none where it is beyond MAX_BASE_ACCEL."""
    x, y, z = change
    return (x, y, z) if _norm((x, y, z)) <= MAX_BASE_ACCEL else _ZERO


def next_sample(last: BaseSample | None, attitude: Quaternion, rate: Vector | None,
                stamp: float, stale_after: float) -> BaseSample | None:
    """The sample of ``attitude`` at ``stamp`` after ``last``; None for one no newer.

    Without ``rate``, the turning since ``last`` (if that is recent) as of halfway
    between the two, carried on to ``stamp`` at the change of turning the last two such
    give; a turning faster than MAX_BASE_RATE is a jump, taken as still."""
    attitude = attitude.normalized()
    if last is not None and stamp <= last.stamp:
        return None
    if last is None or stamp - last.stamp > stale_after:
        return BaseSample(attitude, rate or _ZERO, stamp)
    dt = stamp - last.stamp
    if rate is not None:
        change = _bounded(tuple((r - p) / dt for r, p in zip(rate, last.rate, strict=True)))
        return BaseSample(attitude, rate, stamp, change)
    seen = turning(last.attitude, attitude, dt)
    if _norm(seen) > MAX_BASE_RATE:
        return BaseSample(attitude, _ZERO, stamp)
    seen_at = stamp - 0.5 * dt
    accel = _ZERO
    if last.seen is not None:
        gap = seen_at - last.seen_at
        accel = _bounded(tuple((s - r) / gap for s, r in zip(seen, last.seen, strict=True)))
    x, y, z = (s + 0.5 * a * dt for s, a in zip(seen, accel, strict=True))
    return BaseSample(attitude, (x, y, z), stamp, accel, seen, seen_at)


def _smooth(w: float) -> float:
    """The smooth step 3w² - 2w³: no jump of speed at either end of an ease."""
    return w * w * (3.0 - 2.0 * w)


class Stabiliser:
    """The base's attitude feed and the frame targets are held in (see the module).

    Not thread-safe: its owner (the control loop) calls it under its own lock."""

    def __init__(self, config: StabiliseConfig, *, rolls: bool = True) -> None:
        self.config = config
        self.rolls = rolls  # False on a pan-tilt head: the camera's roll is not its to give
        self.sample: BaseSample | None = None
        self._towards = 0.0  # where the ease heads: 1 (stabilising) or 0
        self._from = 0.0  # the (linear) ease's value at ``_since``
        self._since = -math.inf
        self._said = ""  # the state last logged

    def add(self, attitude: Quaternion, rate: Vector | None, stamp: float) -> bool:
        """Take a sample of the base's attitude; False for one no newer than the last."""
        sample = next_sample(self.sample, attitude, rate, stamp, self.config.stale_after_s)
        if sample is None:
            return False
        self.sample = sample
        return True

    def switch(self, enabled: bool | None = None, yaw: str | None = None) -> None:
        """Switch stabilising on or off, and yaw to "follow" or "lock" (None: unchanged)."""
        self.config = replace(self.config,
                              enabled=self.config.enabled if enabled is None else enabled,
                              yaw=self.config.yaw if yaw is None else yaw)

    def axes(self) -> dict[str, str]:
        """Each of roll, pitch and yaw as held now (``StabiliseConfig.axes``)."""
        return self.config.axes(rolls=self.rolls)

    def fresh(self, t: float) -> bool:
        """Whether the feed has a sample no older than ``stale_after_s`` at ``t``."""
        return self.sample is not None and t - self.sample.stamp <= self.config.stale_after_s

    def update(self, t: float) -> None:
        """At ``t``: ease in when the feed is fresh and stabilising is on, else out; the
        change said in one log line."""
        towards = 1.0 if self.config.enabled and self.fresh(t) else 0.0
        if towards != self._towards:
            self._from, self._since, self._towards = self._linear(t), t, towards
        state = self.state(t)
        if state != "easing" and state != self._said:
            if self._said or state != "off":  # (off from the start: nothing to say)
                level = logging.WARNING if state == "stale" else logging.INFO
                log.log(level, "stabilising: %s", _SAID[state])
            self._said = state

    def _linear(self, t: float) -> float:
        """The ease's linear part at ``t`` (0..1; no further back than where it began)."""
        step = max(0.0, t - self._since) / self.config.ease_s
        if self._towards > self._from:
            return min(1.0, self._from + step)
        return max(0.0, self._from - step)

    def weight(self, t: float) -> float:
        """How far S has eased from the base towards the stabilised frame at ``t`` (0..1)."""
        return 0.0 if self.sample is None else _smooth(self._linear(t))

    def active(self, t: float) -> bool:
        """Whether targets are turned into the base at ``t`` (eased in at all, or yaw
        locked to a heading known)."""
        return self.weight(t) > 0.0 or self._headed()

    def _headed(self) -> bool:
        """Whether yaw is held to the earth's heading, with a heading known."""
        return self.sample is not None and self.config.enabled and self.config.yaw == "lock"

    def state(self, t: float) -> str:
        """One of STATES at ``t``."""
        w = self.weight(t)
        if not self.config.enabled:
            return "off" if w == 0.0 else "easing"
        if self.sample is None:
            return "waiting"
        if not self.fresh(t):
            return "stale"
        return "on" if w == 1.0 else "easing"

    def attitude(self, t: float) -> Quaternion | None:
        """The base's attitude at ``t``: extrapolated while the feed is fresh, the last
        known beyond; None before the first sample."""
        sample = self.sample
        if sample is None:
            return None
        return sample.at(min(t, sample.stamp + self.config.stale_after_s))

    def rate(self, t: float) -> Vector:
        """The base's angular velocity at ``t`` (rad/s about the earth's axes; none unless
        the feed is fresh)."""
        sample = self.sample
        return sample.rate_at(t) if sample is not None and self.fresh(t) else _ZERO

    def frame(self, base: Quaternion) -> Quaternion:
        """S for the base's attitude ``base``: each axis the base's where it follows."""
        yaw, pitch, roll = base.as_euler("ZYX")
        config = self.config
        return Quaternion.from_euler("ZYX", (
            yaw if config.yaw == "follow" else 0.0, pitch if config.pitch == "follow" else 0.0,
            roll if config.roll == "follow" else 0.0))

    def _turn(self, t: float) -> Quaternion | None:
        """B⁻¹ ⊗ S at ``t``, eased (None: no turn at all)."""
        base = self.attitude(t)
        if base is None:
            return None
        w = self.weight(t)
        # Eased out: the vehicle frame's, the base turned to the heading where yaw is locked.
        out = (Quaternion.from_axis_angle(_UP, -base.as_euler("ZYX")[0]) if self._headed()
               else None)
        if w == 0.0:
            return out
        held = self.frame(base)
        start = base if out is None else base * out
        return base.conjugate() * (start.slerp(held, w) if w < 1.0 else held)

    def to_base(self, target: Quaternion, t: float) -> Quaternion:
        """The camera's orientation in the base that puts it on ``target`` (in S) at ``t``."""
        turn = self._turn(t)
        return target if turn is None else (turn * target).normalized()

    def to_frame(self, camera: Quaternion, t: float) -> Quaternion:
        """The target in S of the camera at ``camera`` in the base at ``t`` (to_base's
        inverse)."""
        turn = self._turn(t)
        return camera if turn is None else (turn.conjugate() * camera).normalized()

    def earth(self, camera: Quaternion, t: float) -> Quaternion | None:
        """The camera's orientation in the earth frame, while the feed is fresh."""
        base = self.attitude(t)
        return None if base is None or not self.fresh(t) else (base * camera).normalized()


_SAID = {"waiting": "no attitude of the base yet: targets are relative to the base",
         "on": "the camera is held in the earth frame",
         "stale": "the base's attitude feed is stale: easing to the base-relative target",
         "off": "switched off: easing to the base-relative target"}
