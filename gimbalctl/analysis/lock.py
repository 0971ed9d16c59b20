"""Gimbal lock: where a mechanism of one axis order locks, and how close an attitude is.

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
(the rate amplification, capped at ``AMPLIFICATION_CAP``).  Pure Python: no numpy.

A two-axis head (``two_axis``) is the mechanism of its two axes and a free roll about the
optical axis (``ZYX`` for pan-tilt): its lock is the keyhole, where the optical axis lies
along the base joint's axis and the base joint is undefined.  Its distance to the keyhole
depends on where the camera points alone, so its attitudes are pointing directions (pan
and tilt, roll 0), and it is named by its two axes (``ZY``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from gimbalctl.orientation.euler import EulerSequence
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.region import Attitude, deg_text

AMPLIFICATION_CAP = 100.0  # reported amplifications stop here (distance ≈ 0.57° from lock)
AMPLIFICATION_LEVELS = (2.0, 5.0, 10.0)  # the sphere statistics count attitudes beyond these
ATTITUDE = EulerSequence.parse("ZYX")  # camera attitude: (pan, tilt, roll)

_ROLE = {"z": "yaw", "y": "pitch", "x": "roll"}
_CAMERA_AXIS = ("optical axis", "left-right axis", "top-bottom axis")
_DIRECTION = (("forward", "backward"), ("left", "right"), ("straight up", "straight down"))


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


def intrinsic(sequence: str) -> EulerSequence:
    """The parsed axis order of a mechanism; ValueError for an extrinsic one."""
    seq = EulerSequence.parse(sequence)
    if not seq.intrinsic:
        raise ValueError(f"a mechanism's axis order is intrinsic (UPPERCASE), got {sequence!r}")
    return seq


def order_label(sequence: str, names: Sequence[str] | None = None,
                two_axis: bool = False) -> str:
    """Words for an axis order: joint names if given, else yaw/pitch/roll per letter (a
    head's two)."""
    words = names if names is not None else [_ROLE[a] for a in order_text(sequence,
                                                                          two_axis).lower()]
    return "-".join(words)


def order_text(sequence: str, two_axis: bool = False) -> str:
    """How an axis order is written: its letters, a head's two (``ZY`` for ``ZYX``)."""
    return sequence[:2] if two_axis else sequence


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



def angle_values(values: Sequence[float]) -> str:
    """'±90°' for a value and its negative, else 'a° or b°' (sorted, distinct)."""
    distinct = sorted(set(values))
    if len(distinct) == 2 and distinct[0] == -distinct[1]:
        return f"±{deg_text(distinct[1])}"
    return " or ".join(deg_text(v) for v in distinct)


def lock_set(sequence: str) -> LockSet:
    """Where the intrinsic axis order ``sequence`` locks: in joint, camera and attitude terms.

    Each lock is sampled as the family of orientations with the middle joint at
    its lock value and the first joint anywhere; the camera direction and the
    attitude angles that stay fixed across that family are what the words say.
    """
    seq = intrinsic(sequence)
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
        parts = [f"{n} {angle_values([p[n] for p in pinned])}" for n in spread]
        attitude = parts[0] + (" at " + " and ".join(parts[1:]) if parts[1:] else "")
    else:
        attitude = "e.g. " + " or ".join(
            f"pan {deg_text(p)}, tilt {deg_text(t)}, roll {deg_text(r)}" for p, t, r in examples)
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


def attitude_words(attitude: Attitude, two_axis: bool = False) -> str:
    """'when looking straight down' at tilt ±90°, else 'at' the three angles (a head's
    pointing: pan and tilt)."""
    pan, tilt, roll = attitude
    if abs(tilt) >= 90.0 - 1e-6:
        return "when looking straight down" if tilt > 0 else "when looking straight up"
    return f"at pan {pan:.0f}°, tilt {tilt:.0f}°" + ("" if two_axis else f", roll {roll:.0f}°")



def sphere_near_lock() -> tuple[tuple[float, float], ...]:
    """(amplification level, share of all attitudes beyond it), the same for every order.

    The distance to lock is the angle between the camera's last-joint axis and
    the base's first-joint axis (or its opposite); over all orientations that
    camera axis is spread evenly over the sphere, so the share within δ of the
    lock is 1 - cos δ, and amplification beyond A means sin δ < 1/A.
    """
    return tuple((level, 1.0 - math.sqrt(1.0 - 1.0 / level ** 2))
                 for level in AMPLIFICATION_LEVELS)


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
    seq = intrinsic(sequence)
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
