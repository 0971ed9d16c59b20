"""Gimbal-lock analysis: where a mechanism locks, and which axis order keeps it away.

A camera attitude is given as (pan, tilt, roll) in degrees: the intrinsic ZYX
Euler angles of the camera orientation in the REP-103 base frame (x forward,
y left, z up).  Pan turns about the vertical, positive to the left; tilt is a
right-hand turn about the camera's left axis, so positive tilt looks DOWN
(+x tips toward -z); roll is right-hand about the line of sight, so positive
roll raises the camera's left side.  Tilt lies in [-90°, 90°].

A mechanism of axis order ``ABC`` (base to camera) locks when its middle joint
stands at the sequence's lock values: then the first and last joint axes line
up and only their sum or difference is defined.  The distance to lock of an
attitude is the angle of the middle joint from its nearest lock value; the
outer joints must then turn up to 1/sin(distance) times faster than the camera
(the rate amplification, capped at ``AMPLIFICATION_CAP``).  Everything here is
sampled on deterministic grids, weighted by the attitude measure (cos tilt) so
that fractions are fractions of all orientations.  Pure Python: no numpy.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, fields, is_dataclass
from typing import TYPE_CHECKING

from gimbalctl.config import GimbalConfig
from gimbalctl.errors import UnreachableError
from gimbalctl.euler import EulerSequence
from gimbalctl.kinematics import GimbalModel, Joint
from gimbalctl.quaternion import Quaternion

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

AMPLIFICATION_CAP = 100.0  # reported amplifications stop here (distance ≈ 0.57° from lock)
AMPLIFICATION_LEVELS = (2.0, 5.0, 10.0)  # the sphere statistics count attitudes beyond these
ORDERS = tuple(a + b + c for a in "XYZ" for b in "XYZ" for c in "XYZ" if a != b and b != c)
ATTITUDE = EulerSequence.parse("ZYX")  # camera attitude: (pan, tilt, roll)

_ROLE = {"z": "yaw", "y": "pitch", "x": "roll"}
_CAMERA_AXIS = ("optical axis", "left-right axis", "top-bottom axis")
_DIRECTION = (("forward", "backward"), ("left", "right"), ("straight up", "straight down"))
_REACHES_LOCK_DEG = 1.0  # a region minimum below this counts as reaching the lock

Attitude = tuple[float, float, float]  # (pan, tilt, roll) in degrees
Limits = Sequence[tuple[float, float]]  # (min, max) degrees per joint position, base to camera


def rate_amplification(distance: float) -> float:
    """Worst outer-joint rate per unit camera rate at ``distance`` rad from lock, capped.

    With the middle axis perpendicular to both outer axes, the Jacobian's
    determinant is sin(distance) and each outer joint's row of its inverse has
    norm 1/sin(distance).
    """
    s = math.sin(distance)
    return AMPLIFICATION_CAP if s * AMPLIFICATION_CAP <= 1.0 else 1.0 / s


def attitude_quaternion(pan: float, tilt: float, roll: float) -> Quaternion:
    """The camera orientation of an attitude given in degrees."""
    return Quaternion(*ATTITUDE.to_quaternion(math.radians(pan), math.radians(tilt),
                                              math.radians(roll)))


def _attitude_deg(q: tuple[float, float, float, float]) -> Attitude:
    pan, tilt, roll = ATTITUDE.to_angles(*q)
    return _clean(math.degrees(pan)), _clean(math.degrees(tilt)), _clean(math.degrees(roll))


def _clean(deg: float) -> float:
    """Round off float noise (and -0.0) so derived values read as they should."""
    value = round(deg, 6) + 0.0
    return 180.0 if value == -180.0 else value


def _deg(value: float) -> str:
    return f"{value:g}°"


def _intrinsic(sequence: str) -> EulerSequence:
    seq = EulerSequence.parse(sequence)
    if not seq.intrinsic:
        raise ValueError(f"a mechanism's axis order is intrinsic (UPPERCASE), got {sequence!r}")
    return seq


def order_label(sequence: str, names: Sequence[str] | None = None) -> str:
    """Words for an axis order: joint names if given, else yaw/pitch/roll per letter."""
    words = names if names is not None else [_ROLE[a] for a in sequence.lower()]
    return "-".join(words)


# -- where the lock lies --------------------------------------------------------


@dataclass(frozen=True, slots=True)
class LockSet:
    """Where a mechanism of one axis order locks, derived from its geometry.

    At each lock value of the middle joint, the last joint's axis (fixed in the
    camera) lines up with the first joint's axis (fixed in the base):
    ``camera_axis`` of the camera points along ``base_axis`` either way.
    ``attitude`` says which camera attitudes that is, ``text`` says it in words.
    """

    sequence: str
    middle_axis: str
    lock_deg: tuple[float, float]
    camera_axis: str
    base_axis: str
    attitude: str
    text: str

    def describe(self, middle_name: str = "its middle joint") -> list[str]:
        """Human-readable lines for the CLI; ``middle_name`` names the middle joint."""
        return [f"{self.sequence}: locks with {middle_name} ({self.middle_axis}) at "
                f"{_values(self.lock_deg)}: {self.text} ({self.attitude})"]

    def to_dict(self) -> dict[str, object]:
        """Plain JSON types."""
        return _as_dict(self)


def _values(values: Sequence[float]) -> str:
    """'±90°' for a value and its negative, else 'a° or b°' (sorted, distinct)."""
    distinct = sorted(set(values))
    if len(distinct) == 2 and distinct[0] == -distinct[1]:
        return f"±{_deg(distinct[1])}"
    return " or ".join(_deg(v) for v in distinct)


def lock_set(sequence: str) -> LockSet:
    """Where the intrinsic axis order ``sequence`` locks: in joint, camera and attitude terms.

    Each lock is sampled as the family of orientations with the middle joint at
    its lock value and the first joint anywhere; the camera direction and the
    attitude angles that stay fixed across that family are what the words say.
    """
    seq = _intrinsic(sequence)
    unit = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    camera = seq.axes[2]
    directions: list[str] = []
    pinned: list[dict[str, float]] = []
    examples: list[Attitude] = []
    base = 0
    for middle in seq.lock_middle:
        along = Quaternion(*seq.to_quaternion(0.0, middle, 0.0)).rotate(unit[camera])
        base = max(range(3), key=lambda n: abs(along[n]))
        directions.append(_DIRECTION[base][0 if along[base] > 0 else 1])
        family = [_attitude_deg(seq.to_quaternion(math.radians(a), middle, 0.0))
                  for a in range(0, 360, 15)]
        examples.append(family[0])
        pinned.append(_pinned(family))
    names = [n for n in ("tilt", "roll", "pan") if all(n in p for p in pinned)]
    if names:
        spread = sorted(names, key=lambda n: len({p[n] for p in pinned}), reverse=True)
        parts = [f"{n} {_values([p[n] for p in pinned])}" for n in spread]
        attitude = parts[0] + (" at " + " and ".join(parts[1:]) if parts[1:] else "")
    else:
        attitude = "e.g. " + " or ".join(
            f"pan {_deg(p)}, tilt {_deg(t)}, roll {_deg(r)}" for p, t, r in examples)
    first, second = directions
    if camera == 0:
        text = f"the camera looking {first} or {second}"
    else:
        text = f"the camera's {_CAMERA_AXIS[camera]} pointing {first} or {second}"
    return LockSet(seq.text, "xyz"[seq.axes[1]],
                   (math.degrees(seq.lock_middle[0]), math.degrees(seq.lock_middle[1])),
                   "xyz"[camera], "xyz"[base], attitude, text)


def _pinned(family: Sequence[Attitude]) -> dict[str, float]:
    """The attitude angles that keep one value across ``family``.

    At tilt ±90° pan and roll turn about the same axis, so tilt alone is fixed.
    """
    tilts = {t for _, t, _ in family}
    if len(tilts) == 1 and abs(next(iter(tilts))) == 90.0:
        return {"tilt": next(iter(tilts))}
    found = {}
    for index, name in enumerate(("pan", "tilt", "roll")):
        values = {a[index] for a in family}
        if len(values) == 1:
            found[name] = values.pop()
    return found


# -- working regions and their sample grids -------------------------------------


@dataclass(frozen=True, slots=True)
class Region:
    """A box of camera attitudes, (min, max) degrees of pan, tilt and roll."""

    pan: tuple[float, float] = (-180.0, 180.0)
    tilt: tuple[float, float] = (-90.0, 90.0)
    roll: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name, (lo, hi), width in (("pan", self.pan, 360.0), ("tilt", self.tilt, 180.0),
                                      ("roll", self.roll, 360.0)):
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                raise ValueError(f"region {name}: {lo:g}..{hi:g} is not a range")
            if hi - lo > width:
                raise ValueError(f"region {name}: {lo:g}..{hi:g} spans more than {width:g}°")
        if self.tilt[0] < -90.0 or self.tilt[1] > 90.0:
            raise ValueError(f"region tilt: {self.tilt[0]:g}..{self.tilt[1]:g} leaves -90..90 "
                             "(tilt +90 looks straight down, -90 straight up)")

    @classmethod
    def full(cls) -> Region:
        """Every camera attitude."""
        return cls((-180.0, 180.0), (-90.0, 90.0), (-180.0, 180.0))

    @classmethod
    def parse(cls, text: str) -> Region:
        """From ``"pan=any, tilt=-30..90, roll=-20..20"``; parts may be left out.

        A part's value is ``any``, ``LO..HI``, ``±N`` (or ``+-N``) or one value.
        Left out: pan and tilt any, roll 0 (a level camera).
        """
        ranges: dict[str, tuple[float, float]] = {}
        for part in (p.strip() for p in text.split(",")):
            name, sep, value = (s.strip() for s in part.partition("="))
            if not sep or name not in ("pan", "tilt", "roll"):
                raise ValueError(f"region part {part!r}: expected pan=..., tilt=... or roll=...")
            if name in ranges:
                raise ValueError(f"region part {part!r}: {name} is given twice")
            ranges[name] = _parse_range(name, value, part)
        return cls(**ranges)

    def describe(self) -> str:
        """One line, e.g. 'pan any, tilt -30°..90°, roll -20°..20°'."""
        return ", ".join(f"{name} {_range_words(name, lo, hi)}" for name, (lo, hi) in
                         (("pan", self.pan), ("tilt", self.tilt), ("roll", self.roll)))

    def to_dict(self) -> dict[str, object]:
        """Plain JSON types."""
        return _as_dict(self)

    def samples(self, step_deg: float) -> list[tuple[Attitude, float]]:
        """Grid attitudes at most ``step_deg`` apart, each with its share of the measure."""
        if not step_deg > 0:
            raise ValueError(f"sample step must be positive, got {step_deg!r}")
        pans = _grid(*self.pan, step_deg, periodic=self.pan[1] - self.pan[0] == 360.0)
        tilts = _grid(*self.tilt, step_deg, periodic=False, cosine=True)
        rolls = _grid(*self.roll, step_deg, periodic=self.roll[1] - self.roll[0] == 360.0)
        out = [((p, t, r), wp * wt * wr) for p, wp in pans for t, wt in tilts for r, wr in rolls]
        total = sum(w for _, w in out)
        return [(a, w / total if total > 0 else 1.0 / len(out)) for a, w in out]


def _range_words(name: str, lo: float, hi: float) -> str:
    if hi - lo == (180.0 if name == "tilt" else 360.0):
        return "any"
    return _deg(lo) if lo == hi else f"{_deg(lo)}..{_deg(hi)}"


_NUMBER = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)"


def _parse_range(name: str, value: str, part: str) -> tuple[float, float]:
    """One region part's value as (lo, hi) degrees."""
    if value == "any":
        return (-90.0, 90.0) if name == "tilt" else (-180.0, 180.0)
    if m := re.fullmatch(rf"(?:±|\+-)\s*({_NUMBER})", value):
        half = abs(float(m[1]))
        return -half, half
    if m := re.fullmatch(rf"({_NUMBER})\s*\.\.\s*({_NUMBER})", value):
        return float(m[1]), float(m[2])  # the Region checks that lo <= hi
    if re.fullmatch(_NUMBER, value):
        return float(value), float(value)
    raise ValueError(f"region part {part!r}: expected any, LO..HI, ±N or a number")


def _grid(lo: float, hi: float, step: float, periodic: bool,
          cosine: bool = False) -> list[tuple[float, float]]:
    """Values from lo to hi at most ``step`` apart, each weighted by its cell.

    A periodic range leaves out hi (it is lo again).  With ``cosine`` the
    weight is the integral of cos over the cell, the attitude measure of tilt.
    """
    width = hi - lo
    if width == 0.0:
        return [(lo, 1.0)]
    n = math.ceil(width / step - 1e-9)
    h = width / n
    values = [lo + i * h for i in range(n if periodic else n + 1)]

    def weight(v: float) -> float:
        a, b = (v - h / 2, v + h / 2) if periodic else (max(lo, v - h / 2), min(hi, v + h / 2))
        if cosine:
            return math.sin(math.radians(b)) - math.sin(math.radians(a))
        return b - a

    return [(v, weight(v)) for v in values]


# -- scores of an axis order over a set of attitudes ----------------------------


@dataclass(frozen=True, slots=True)
class OrderScore:
    """How one axis order fares over a set of camera attitudes.

    ``fraction_near_lock`` holds (amplification level, share of the attitudes
    beyond it); ``reachable_fraction`` and ``blocked_by`` (joint name, share
    that joint's limit blocks) are None and empty when no limits were given.
    """

    sequence: str
    label: str
    lock: LockSet
    min_distance_deg: float
    worst_attitude_deg: Attitude
    worst_amplification: float
    amplification_capped: bool
    mean_amplification: float
    fraction_near_lock: tuple[tuple[float, float], ...]
    reachable_fraction: float | None
    blocked_by: tuple[tuple[str, float], ...]

    @property
    def reaches_lock(self) -> bool:
        """True when the attitudes come within a degree of the lock."""
        return self.min_distance_deg < _REACHES_LOCK_DEG

    def rates_words(self) -> str:
        """The worst rate amplification in words."""
        sign = "≥" if self.amplification_capped else ""
        return f"joint rates up to {sign}{self.worst_amplification:.1f}× the camera's"

    def describe(self) -> list[str]:
        """Human-readable lines for the CLI."""
        lines = [f"{self.label} ({self.sequence}): nearest the lock "
                 f"{self.min_distance_deg:.1f}° {attitude_words(self.worst_attitude_deg)}; "
                 f"{self.rates_words()} (mean {self.mean_amplification:.2f}×)"]
        if self.reachable_fraction is not None:
            blocked = ", ".join(f"{name} {share:.1%}" for name, share in self.blocked_by)
            lines.append(f"  reachable within the limits: {self.reachable_fraction:.1%}"
                         + (f" (blocked by {blocked})" if blocked else ""))
        return lines

    def to_dict(self) -> dict[str, object]:
        """Plain JSON types."""
        return _as_dict(self)


def attitude_words(attitude: Attitude) -> str:
    """'when looking straight down' at tilt ±90°, else 'at' the three angles."""
    pan, tilt, roll = attitude
    if abs(tilt) >= 90.0 - 1e-6:
        return "when looking straight down" if tilt > 0 else "when looking straight up"
    return f"at pan {pan:.0f}°, tilt {tilt:.0f}°, roll {roll:.0f}°"


_Sample = tuple[Attitude, float, tuple[float, float, float, float]]


def _prepare(region: Region, step_deg: float) -> list[_Sample]:
    """Region samples with their quaternions, computed once for every order."""
    return [(a, w, ATTITUDE.to_quaternion(*(math.radians(v) for v in a)))
            for a, w in region.samples(step_deg)]


def _model(sequence: str, limits: Limits, names: Sequence[str]) -> GimbalModel:
    if len(limits) != 3:
        raise ValueError(f"limits are given for 3 joint positions, got {len(limits)}")
    return GimbalModel([Joint(name, axis, math.radians(lo), math.radians(hi))
                        for name, axis, (lo, hi) in zip(names, sequence.lower(), limits,
                                                        strict=True)])


def _score(sequence: str, samples: Sequence[_Sample], limits: Limits | None,
           names: Sequence[str] | None = None) -> OrderScore:
    """Distance to lock, amplification and reachability of one order over ``samples``."""
    seq = _intrinsic(sequence)
    joint_names = names if names is not None else [
        f"joint {n + 1} ({axis})" for n, axis in enumerate(sequence.lower())]
    model = _model(sequence, limits, joint_names) if limits is not None else None
    to_angles, lock_distance = seq.to_angles, seq.lock_distance
    best = math.inf
    worst: Attitude = samples[0][0]
    mean = 0.0
    near = [0.0] * len(AMPLIFICATION_LEVELS)
    blocked: dict[str, float] = {}
    for attitude, weight, q in samples:
        distance = lock_distance(to_angles(*q)[1])
        if distance < best:
            best, worst = distance, attitude
        amp = rate_amplification(distance)
        mean += weight * amp
        for n, level in enumerate(AMPLIFICATION_LEVELS):
            if amp > level:
                near[n] += weight
        if model is not None:
            try:
                model.solve(Quaternion(*q))
            except UnreachableError as exc:
                blocked[exc.axis] = blocked.get(exc.axis, 0.0) + weight
    worst_amp = rate_amplification(best)
    reachable = None if model is None else max(0.0, 1.0 - sum(blocked.values()))
    return OrderScore(
        seq.text, order_label(seq.text, names), lock_set(seq.text), math.degrees(best), worst,
        worst_amp, worst_amp == AMPLIFICATION_CAP, mean,
        tuple(zip(AMPLIFICATION_LEVELS, near, strict=True)), reachable,
        tuple(sorted(blocked.items(), key=lambda item: -item[1])))


def _rank_key(score: OrderScore) -> tuple[float, float, float]:
    """Best first: farthest from lock, then lowest mean amplification, then most reachable.

    The worst amplification follows from the minimum distance, so the mean
    amplification is what separates orders that tie on distance.
    """
    reach = score.reachable_fraction if score.reachable_fraction is not None else 1.0
    return -round(score.min_distance_deg, 2), round(score.mean_amplification, 4), -reach


def score_order(sequence: str, region: Region, limits: Limits | None = None,
                step_deg: float = 10.0, names: Sequence[str] | None = None) -> OrderScore:
    """One intrinsic axis order over ``region``; ``limits`` as for compare_orders.

    ``names`` name the joints base to camera (in the label and ``blocked_by``).
    """
    return _score(sequence, _prepare(region, step_deg), limits, names)


def compare_orders(region: Region, limits: Limits | None = None,
                   step_deg: float = 10.0) -> list[OrderScore]:
    """Every mechanically sensible axis order (the 12 of ``ORDERS``) over ``region``, best first.

    ``limits`` are (min, max) degrees per joint position, base to camera, applied
    to every order alike.
    """
    samples = _prepare(region, step_deg)
    return sorted((_score(order, samples, limits) for order in ORDERS), key=_rank_key)


# -- the whole analysis ---------------------------------------------------------


def sphere_near_lock() -> tuple[tuple[float, float], ...]:
    """(amplification level, share of all attitudes beyond it), the same for every order.

    The distance to lock is the angle between the camera's last-joint axis and
    the base's first-joint axis (or its opposite); over all orientations that
    camera axis is spread evenly over the sphere, so the share within δ of the
    lock is 1 - cos δ, and amplification beyond A means sin δ < 1/A.
    """
    return tuple((level, 1.0 - math.sqrt(1.0 - 1.0 / level ** 2))
                 for level in AMPLIFICATION_LEVELS)


@dataclass(frozen=True, slots=True)
class Analysis:
    """The lock analysis of one mechanism, and of its working region when given.

    Over all attitudes: ``near_lock`` from ``sphere_near_lock``, and what the
    joint limits leave out of reach (``unreachable_fraction``, ``blocked_by``
    as (joint, share), and ``unreachable_tilts_deg``, the tilt intervals where
    some pan is out of reach with the camera level).  With a region:
    ``in_region`` scores the mechanism there and ``ranking`` every order under
    the same per-position limits, best first, with ``recommendation`` saying
    what to do.
    """

    name: str
    sequence: str
    joints: tuple[str, str, str]
    limits_deg: tuple[tuple[float, float], ...]
    lock: LockSet
    near_lock: tuple[tuple[float, float], ...]
    unreachable_fraction: float
    blocked_by: tuple[tuple[str, float], ...]
    unreachable_tilts_deg: tuple[tuple[float, float], ...]
    region: Region | None
    in_region: OrderScore | None
    ranking: tuple[OrderScore, ...]
    recommendation: str

    def report(self) -> list[str]:
        """Human-readable lines for the CLI."""
        label = order_label(self.sequence, self.joints)
        lines = [f"{self.name + ': ' if self.name else ''}{label} ({self.sequence})",
                 *self.lock.describe(f"its middle joint {self.joints[1]}")]
        near = ", ".join(f"{share:.1%} beyond {level:g}×" for level, share in self.near_lock)
        lines.append(f"joint-rate amplification over all attitudes (the same for every axis "
                     f"order): {near}")
        blocked = ", ".join(f"{name} {share:.1%}" for name, share in self.blocked_by)
        lines.append(f"unreachable within the joint limits: {self.unreachable_fraction:.1%} "
                     "of all attitudes" + (f" (limit of {blocked})" if blocked else ""))
        if self.unreachable_tilts_deg:
            spans = ", ".join(f"{_deg(lo)}..{_deg(hi)}" for lo, hi in self.unreachable_tilts_deg)
            lines.append(f"  with the camera level, out of reach at some pan for tilt {spans}")
        if self.region is not None and self.in_region is not None:
            lines.append(f"working region: {self.region.describe()}")
            lines += ["  " + line for line in self.in_region.describe()]
            lines.append("axis orders for this region, best first:")
            for rank, score in enumerate(self.ranking, 1):
                lines.append(f"  {rank:2d}. {score.label} ({score.sequence}): "
                             f"{score.min_distance_deg:.1f}° from lock, "
                             f"{score.rates_words()}"
                             + ("" if score.reachable_fraction is None
                                else f", {score.reachable_fraction:.0%} reachable"))
            lines.append(self.recommendation)
        return lines

    def to_dict(self) -> dict[str, object]:
        """Plain JSON types (degrees), for ``--json``."""
        return _as_dict(self)


def analyze(mechanism: GimbalConfig | GimbalModel, region: Region | None = None,
            step_deg: float = 10.0, sphere_step_deg: float = 10.0) -> Analysis:
    """Analyse a mechanism (a config or a model): its lock, over all attitudes and in ``region``.

    ``step_deg`` spaces the region's grid, ``sphere_step_deg`` the grid of all
    attitudes on which reachability is sampled.
    """
    model = GimbalModel.from_config(mechanism) if isinstance(mechanism, GimbalConfig) \
        else mechanism
    name = mechanism.name if isinstance(mechanism, GimbalConfig) else ""
    seq = model.sequence.text
    names = model.names
    limits = tuple((math.degrees(j.min_rad), math.degrees(j.max_rad)) for j in model.joints)
    sphere = score_order(seq, Region.full(), limits, sphere_step_deg, names)
    reachable = sphere.reachable_fraction if sphere.reachable_fraction is not None else 1.0
    in_region: OrderScore | None = None
    ranking: tuple[OrderScore, ...] = ()
    recommendation = ""
    if region is not None:
        in_region = score_order(seq, region, limits, step_deg, names)
        ranking = tuple(compare_orders(region, limits, step_deg))
        recommendation = _recommend(in_region, ranking)
    return Analysis(name, seq, names, limits, lock_set(seq), sphere_near_lock(),
                    1.0 - reachable, sphere.blocked_by,
                    _unreachable_tilts(model, sphere_step_deg), region, in_region, ranking,
                    recommendation)


def _unreachable_tilts(model: GimbalModel, step_deg: float) -> tuple[tuple[float, float], ...]:
    """Tilt intervals (grid values) where some pan is out of reach at roll 0."""
    pans = [pan for pan, _ in _grid(-180.0, 180.0, step_deg, periodic=True)]
    spans: list[tuple[float, float]] = []
    previous = False
    for tilt, _ in _grid(-90.0, 90.0, step_deg, periodic=False):
        blocked = not all(_reachable(model, attitude_quaternion(pan, tilt, 0.0)) for pan in pans)
        if blocked and previous:
            spans[-1] = (spans[-1][0], tilt)
        elif blocked:
            spans.append((tilt, tilt))
        previous = blocked
    return tuple(spans)


def _reachable(model: GimbalModel, target: Quaternion) -> bool:
    try:
        model.solve(target)
    except UnreachableError:
        return False
    return True


def _recommend(current: OrderScore, ranking: Sequence[OrderScore]) -> str:
    """The advice, in words: the best order, and what the configured one does."""
    best = ranking[0]
    where = attitude_words(current.worst_attitude_deg)
    mechanism = f"{current.label} ({current.sequence})"
    does = (f"reaches lock {where}" if current.reaches_lock else
            f"comes within {current.min_distance_deg:.0f}° of lock {where}")
    if best.sequence == current.sequence or _rank_key(best)[:2] == _rank_key(current)[:2]:
        return (f"keep your {mechanism}: no axis order keeps the lock farther from this "
                f"region; it {does} ({current.rates_words()})")
    advice = (f"recommended: {best.label} ({best.sequence}) keeps the lock at "
              f"{best.lock.attitude}, {best.min_distance_deg:.0f}° outside your region "
              f"({best.rates_words()}); your {mechanism} {does}")
    if best.reachable_fraction is not None and best.reachable_fraction < 1.0:
        advice += (f"; with your joint limits in the same positions it reaches "
                   f"{best.reachable_fraction:.0%} of the region, so widen them")
    return advice


# -- the pointing map (roll 0) for plots ----------------------------------------


@dataclass(frozen=True, slots=True)
class PointingMap:
    """Distance to lock (degrees) over pointing directions at one roll.

    ``distance_deg[row][col]`` belongs to ``tilts_deg[row]`` and ``pans_deg[col]``.
    """

    sequence: str
    roll_deg: float
    pans_deg: tuple[float, ...]
    tilts_deg: tuple[float, ...]
    distance_deg: tuple[tuple[float, ...], ...]

    def amplification(self) -> tuple[tuple[float, ...], ...]:
        """The rate amplification at each grid point."""
        return tuple(tuple(rate_amplification(math.radians(d)) for d in row)
                     for row in self.distance_deg)


def pointing_map(sequence: str, step_deg: float = 2.0, roll_deg: float = 0.0) -> PointingMap:
    """Distance to lock of ``sequence`` on a pan x tilt grid (pan -180..180, tilt -90..90)."""
    seq = _intrinsic(sequence)
    n_pan = math.ceil(360.0 / step_deg - 1e-9)
    n_tilt = math.ceil(180.0 / step_deg - 1e-9)
    pans = tuple(-180.0 + 360.0 * i / n_pan for i in range(n_pan + 1))
    tilts = tuple(-90.0 + 180.0 * i / n_tilt for i in range(n_tilt + 1))
    roll = math.radians(roll_deg)
    rows = tuple(
        tuple(math.degrees(seq.lock_distance(seq.to_angles(*ATTITUDE.to_quaternion(
            math.radians(p), math.radians(t), roll))[1])) for p in pans)
        for t in tilts)
    return PointingMap(seq.text, roll_deg, pans, tilts, rows)


def _as_dict(record: DataclassInstance) -> dict[str, object]:
    """A dataclass record as a dict of plain JSON types."""
    return {f.name: _plain(getattr(record, f.name)) for f in fields(record)}


def _plain(value: object) -> object:
    """Dataclasses to dicts and tuples to lists, recursively: what json.dumps makes of them."""
    if is_dataclass(value) and not isinstance(value, type):
        return _as_dict(value)
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value
