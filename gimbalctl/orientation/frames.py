"""What a jog turns about: the camera operator's axes, the camera's own, or the base's.

The operator's frame (the default) is how a person at a tripod head thinks: pan turns
about the base's vertical, tilt about the camera's horizontal axis (the level line at
right angles to where it looks), roll about the optical axis.  So a pan or a tilt never
tips the horizon, however the camera is pointed, and with the camera rolled the tilt
still looks up and down rather than sideways.  In pan-tilt-roll attitude angles each
turn adds to its own angle alone.  The camera frame turns about the camera's own axes
(a pan of a tilted camera then rolls the horizon); the base frame about the base's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from gimbalctl.orientation.quaternion import Quaternion

JOG_FRAMES = ("operator", "camera", "base")
"""The frames a jog turns in."""
RATE_FRAMES = ("camera", "base")
"""The frames a rate or a setpoint's turning is given in (the operator's has no fixed axes)."""
AXES = {"pan": (0.0, 0.0, 1.0), "tilt": (0.0, 1.0, 0.0), "roll": (1.0, 0.0, 0.0)}
"""A turn's name -> its axis in the camera's (or the base's) frame: z up, y left, x ahead."""


def horizontal_axis(q: Quaternion) -> tuple[float, float, float]:
    """The camera's horizontal axis in the base frame: level, at right angles to the
    optical axis, pointing to the camera's left.  Looking straight up or down, where
    no line is both, it is the one the attitude's pan gives (the lens's last heading)."""
    pan = q.as_euler("ZYX")[0]
    return (-math.sin(pan), math.cos(pan), 0.0)


def turned(q: Quaternion, angle: float, axis: str | Sequence[float],
           frame: str = "operator") -> Quaternion:
    """The orientation ``angle`` (rad) about ``axis`` from ``q``.

    ``axis`` is pan, tilt, roll, or (in the camera and base frames) any 3-vector.
    """
    if frame not in JOG_FRAMES:
        raise ValueError(f"unknown frame {frame!r}: use {', '.join(JOG_FRAMES)}")
    if isinstance(axis, str):
        if axis not in AXES:
            raise ValueError(f"unknown jog axis {axis!r}: use pan, tilt, roll or a vector")
        vector: Sequence[float] = AXES[axis]
    elif frame == "operator":
        raise ValueError("the operator's frame turns pan, tilt or roll: give --frame camera "
                         "or base with an axis vector")
    else:
        vector = axis
    if frame == "operator":
        if axis == "pan":
            return Quaternion.from_axis_angle(vector, angle) * q
        if axis == "tilt":
            return Quaternion.from_axis_angle(horizontal_axis(q), angle) * q
        return q * Quaternion.from_axis_angle(vector, angle)
    turn = Quaternion.from_axis_angle(vector, angle)
    return q * turn if frame == "camera" else turn * q
