"""What a move can aim at, besides a Quaternion: Euler angles, joint angles, a point to
look at, a turn from where the camera is (a jog), home; and a rate to turn at.

Each target turns into an orientation (or, for joint angles, joint goals)
through the gimbal's model, so every kind of target goes through the same
solver and the same planner.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from gimbalctl.orientation.frames import JOG_FRAMES, RATE_FRAMES, turned
from gimbalctl.orientation.quaternion import Quaternion


def _three(values: Sequence[float], what: str) -> tuple[float, float, float]:
    if len(values) != 3:
        raise ValueError(f"{what} takes 3 values, got {len(values)}")
    a, b, c = (float(v) for v in values)
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        raise ValueError(f"{what} must be finite, got {tuple(values)}")
    return a, b, c


@dataclass(frozen=True, slots=True)
class Euler:
    """Euler angles in sequence ``seq`` (None: the mechanism's own axis order)."""

    angles: tuple[float, float, float]
    seq: str | None = None
    degrees: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "angles", _three(self.angles, "Euler angles"))

    def quaternion(self, mechanism_seq: str) -> Quaternion:
        """The orientation these angles describe."""
        return Quaternion.from_euler(self.seq or mechanism_seq, self.angles, degrees=self.degrees)


@dataclass(frozen=True, slots=True)
class JointAngles:
    """Joint angles in axis order, base to camera: three for a pan-tilt-roll gimbal, two
    for a pan-tilt head (the model checks which: ``GimbalModel.goal_of``), none for every
    joint at zero (home)."""

    angles: tuple[float, ...]
    degrees: bool = False

    def __post_init__(self) -> None:
        values = tuple(float(v) for v in self.angles)
        if len(values) not in (0, 2, 3):
            raise ValueError(f"joint angles take 3 values (2 on a pan-tilt head), got "
                             f"{len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"joint angles must be finite, got {tuple(self.angles)}")
        object.__setattr__(self, "angles", values)

    @property
    def radians(self) -> tuple[float, ...]:
        """The angles in radians."""
        return tuple(math.radians(a) for a in self.angles) if self.degrees else self.angles


def look_at_orientation(point: Sequence[float], current: Quaternion) -> Quaternion:
    """The orientation whose optical axis (+x) points at ``point``, horizon level.

    The camera's y axis (left) is kept horizontal.  Looking straight up or
    down the horizon is undefined, so the current camera's left direction is
    kept instead.
    """
    dx, dy, dz = _three(point, "a look-at point")
    n = math.hypot(dx, dy, dz)
    if n == 0.0:
        raise ValueError("the look-at point is the camera's own position")
    dx, dy, dz = dx / n, dy / n, dz / n
    # Left = up x forward, horizontal; fall back to the current left near vertical.
    lx, ly, lz = -dy, dx, 0.0
    ln = math.hypot(lx, ly)
    if ln < 1e-9:
        cx, cy, cz = current.rotate((0.0, 1.0, 0.0))
        # Remove the part along the view direction.
        dot = cx * dx + cy * dy + cz * dz
        lx, ly, lz = cx - dot * dx, cy - dot * dy, cz - dot * dz
        ln = math.sqrt(lx * lx + ly * ly + lz * lz)
    lx, ly, lz = lx / ln, ly / ln, lz / ln
    # Up completes the right-handed frame: up = forward x left.
    ux, uy, uz = dy * lz - dz * ly, dz * lx - dx * lz, dx * ly - dy * lx
    return Quaternion.from_matrix(((dx, lx, ux), (dy, ly, uy), (dz, lz, uz)))


@dataclass(frozen=True, slots=True)
class LookAt:
    """A point for the optical axis to point at (base frame, any unit), horizon level."""

    point: tuple[float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _three(self.point, "a look-at point"))

    def quaternion(self, current: Quaternion) -> Quaternion:
        """The orientation that looks at the point (``current`` settles straight up/down)."""
        return look_at_orientation(self.point, current)


HOME = JointAngles(())
"""Home: every joint at zero (on any rig), the camera looking along the base's x axis."""


@dataclass(frozen=True, slots=True)
class Turn:
    """A turn of ``angle`` (rad) about ``axis`` from where the camera is: a jog.

    ``axis`` is pan, tilt, roll or (in the camera and base frames) any 3-vector;
    ``frame`` is the operator's, the camera's or the base's (see ``frames``).  At most
    half a turn: an orientation cannot tell a turn of 190° from one of -170°, so a
    bigger one would silently go the other way round.
    """

    angle: float
    axis: str | tuple[float, ...] = "pan"
    frame: str = "operator"

    def __post_init__(self) -> None:
        if not abs(self.angle) <= math.pi:
            raise ValueError(f"a jog turns at most 180° at a time, not "
                             f"{math.degrees(self.angle):g}°: jog in steps, or goto --joints")
        if self.frame not in JOG_FRAMES:
            raise ValueError(f"unknown frame {self.frame!r}: use {', '.join(JOG_FRAMES)}")
        if not isinstance(self.axis, str):
            object.__setattr__(self, "axis", _three(self.axis, "a jog axis"))

    def quaternion(self, current: Quaternion) -> Quaternion:
        """The orientation the turn reaches from ``current``."""
        return turned(current, self.angle, self.axis, self.frame)


@dataclass(frozen=True, slots=True)
class Rate:
    """Turning at ``rate`` (rad/s about the ``frame``'s x, y, z: base or camera), for
    ``timeout`` s unless given again: a lost sender cannot leave the gimbal turning.

    ``renewal``: only let a running rate command equal to this one turn on (its sender
    is still there, though it sends no new rate); one that lapsed, was stopped or was
    replaced stays so.
    """

    rate: tuple[float, float, float]
    frame: str = "camera"
    timeout: float = 0.3
    renewal: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate", _three(self.rate, "a rate"))
        if self.frame not in RATE_FRAMES:
            raise ValueError(f"unknown frame {self.frame!r}: use {' or '.join(RATE_FRAMES)}")


Absolute = Quaternion | Euler | JointAngles
"""A target that does not depend on where the camera is: an orientation, joint angles."""
Target = Absolute | LookAt | Turn
"""What a move goes to."""
Setpointable = Quaternion | Euler | JointAngles | LookAt
"""What a streamed setpoint is: a target, or a point to look at."""


def aim(target: Target, current: Quaternion) -> Absolute:
    """``target`` as an orientation or joint angles, from the camera at ``current`` (a
    point to look at, a turn)."""
    if isinstance(target, LookAt | Turn):
        return target.quaternion(current)
    return target
