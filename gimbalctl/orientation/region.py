"""Region: a box of camera attitudes (pan, tilt, roll in degrees), its grammar and its grid.

The working region a user names (``gimbalctl analyze --region``, the config's
``[analysis] region``): ``"pan=any, tilt=-30..90, roll=-20..20"``.  Pan turns about the
vertical, positive to the left; positive tilt looks down; roll is about the line of sight.
Standard library only and no other gimbalctl module, so the config can check a region
where its key is known.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

Attitude = tuple[float, float, float]  # (pan, tilt, roll) in degrees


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
    def parse(cls, text: str, names: Mapping[str, str] | None = None) -> Region:
        """From ``"pan=any, tilt=-30..90, roll=-20..20"``; parts may be left out.

        A part's value is ``any``, ``LO..HI``, ``±N`` (or ``+-N``) or one value.
        Left out: pan and tilt any, roll 0 (a level camera).  ``names`` maps other
        words (a config's axis names, ``yaw``) to pan, tilt or roll.
        """
        words = dict(names) if names else {w: w for w in ("pan", "tilt", "roll")}
        ranges: dict[str, tuple[float, float]] = {}
        for part in (p.strip() for p in text.split(",")):
            word, sep, value = (s.strip() for s in part.partition("="))
            name = words.get(word, "")
            if not sep or not name:
                known = ", ".join(f"{w}=..." for w in words)
                raise ValueError(f"region part {part!r}: expected {known}")
            if name in ranges:
                raise ValueError(f"region part {part!r}: {name} is given twice")
            ranges[name] = _parse_range(name, value, part)
        return cls(**ranges)

    def describe(self) -> str:
        """One line, e.g. 'pan any, tilt -30°..90°, roll -20°..20°'."""
        return ", ".join(f"{name} {_range_words(name, lo, hi)}" for name, (lo, hi) in
                         (("pan", self.pan), ("tilt", self.tilt), ("roll", self.roll)))

    def samples(self, step_deg: float) -> list[tuple[Attitude, float]]:
        """Grid attitudes at most ``step_deg`` apart, each with its share of the measure."""
        if not step_deg > 0:
            raise ValueError(f"sample step must be positive, got {step_deg!r}")
        pans = grid(*self.pan, step_deg, periodic=self.pan[1] - self.pan[0] == 360.0)
        tilts = grid(*self.tilt, step_deg, periodic=False, cosine=True)
        rolls = grid(*self.roll, step_deg, periodic=self.roll[1] - self.roll[0] == 360.0)
        out = [((p, t, r), wp * wt * wr) for p, wp in pans for t, wt in tilts for r, wr in rolls]
        total = sum(w for _, w in out)
        return [(a, w / total if total > 0 else 1.0 / len(out)) for a, w in out]


def deg_text(value: float) -> str:
    """``30°``: an angle in words."""
    return f"{value:g}°"


def _range_words(name: str, lo: float, hi: float) -> str:
    if hi - lo == (180.0 if name == "tilt" else 360.0):
        return "any"
    return deg_text(lo) if lo == hi else f"{deg_text(lo)}..{deg_text(hi)}"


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


def grid(lo: float, hi: float, step: float, periodic: bool,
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
