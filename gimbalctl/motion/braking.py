"""Braking: where a joint can still stop, and goals kept short of limits and targets.

Pure functions of joint states and limits; the control loop applies them to
every goal it writes, so no goal passes a joint limit or the target of the move
being braked, whatever the timing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from gimbalctl.mechanism.kinematics import Joint, Joints
from gimbalctl.motion.trajectory import ZERO, JointState


def stopping_distance(velocity: float, accel: float) -> float:
    """How far a joint at ``velocity`` travels braking at ``accel``: v²/2a."""
    return velocity * velocity / (2.0 * accel)


def braking_rate(distance: float, accel: float, dt: float) -> float:
    """The fastest rate from which a joint still stops within ``distance`` when
    each cycle of ``dt`` can only slow it by ``accel * dt`` (v²/2a + v dt/2 <= distance)."""
    if distance <= 0.0:
        return 0.0
    return accel * (math.sqrt(0.25 * dt * dt + 2.0 * distance / accel) - 0.5 * dt)


def within_limits(state: JointState, joints: Sequence[Joint], dt: float) -> JointState:
    """``state`` with each joint inside its limits, slow enough to stop before them.

    A joint at a limit is held there at rest; a joint heading for one is kept
    to the rate from which it can still brake in time.
    """
    pos, vel, acc = [], [], []
    for p, v, a, j in zip(state.position, state.velocity, state.acceleration, joints,
                          strict=True):
        top = braking_rate(j.max_rad - p, j.max_accel, dt)
        bottom = -braking_rate(p - j.min_rad, j.max_accel, dt)
        if v > top or v < bottom:
            v, a = min(max(v, bottom), top), 0.0
        if p >= j.max_rad or p <= j.min_rad:
            p, v, a = min(max(p, j.min_rad), j.max_rad), 0.0, 0.0
        pos.append(p)
        vel.append(v)
        acc.append(a)
    return JointState((pos[0], pos[1], pos[2]), (vel[0], vel[1], vel[2]),
                      (acc[0], acc[1], acc[2]))


def short_of(state: JointState, start: Joints, target: Joints) -> JointState:
    """``state`` with no joint past ``target`` in its direction of travel from ``start``."""
    pos, vel, acc = list(state.position), list(state.velocity), list(state.acceleration)
    for k in range(3):
        ahead = (pos[k] - target[k]) * (target[k] - start[k])
        if ahead > 0.0:
            pos[k], vel[k], acc[k] = target[k], 0.0, 0.0
    return JointState((pos[0], pos[1], pos[2]), (vel[0], vel[1], vel[2]),
                      (acc[0], acc[1], acc[2]))


def at_rest(position: Joints) -> JointState:
    """A standstill at ``position``."""
    return JointState(position, ZERO, ZERO)
