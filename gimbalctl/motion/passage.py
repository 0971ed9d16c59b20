"""How a streamed target passes the lock: the way that keeps it nearest, found by rollout.

Next to the lock there are three ways to pass a target (``tracking.WAYS``):

- "usual": the tracker's own rule, the first joint held across the target's path while
  that misses it by no more than the passing allowance, the exact solution elsewhere;
- "sweep": the exact solution all the way, the first joint swinging round as fast as it
  goes, the joints staying on their branch;
- "through": the first joint held across the path for the whole passage, the middle
  joint crossing its singular angle, so the joints come out on the other branch.

Which is best depends on the passage, how fast and how near it goes, and where each
leaves the joints against their limits: a sweep needs the first joint fast, and coming
out on one branch or the other can put a joint past its limit.  Each way is rolled out
over the target's predicted path (at its rate, as far as it turns AHEAD, each joint chasing
its goal within its speed and acceleration),
and the usual way is left only for one clearly better (hysteresis: a noisy target does
not dither between them), looked at again every RECHOOSE_S while the target is near the
lock.  The rollouts are worked a few steps a control cycle (STEPS_PER_CYCLE), so no cycle
takes much longer than another: a choice is made a few cycles after it was begun.
"""

from __future__ import annotations

import math
from dataclasses import replace

from gimbalctl.errors import UnreachableError
from gimbalctl.mechanism.kinematics import GimbalModel, Joints
from gimbalctl.motion.tracking import WAYS, Setpoint, joint_goal
from gimbalctl.orientation.quaternion import dot

AHEAD = math.radians(60.0)  # a passage is rolled out as far as the target turns this much
HORIZON_S = (0.5, 8.0)  # ... in no less and no more time than these
STEPS = 20  # a rollout's steps over that
_CLOSE = 3  # steps either side of the closest approach, besides
_CLOSEST_SPACING_S = 0.005  # ... at least this far apart
_REFINE = 12  # thirds taken off to find the closest approach
NEAR_LOCK = math.radians(30.0)  # a target predicted to come this near the lock is passing it
RECHOOSE_S = 0.2  # how often the way is looked at again
STEPS_PER_CYCLE = 4  # rollout steps worked in one control cycle
_BETTER = 0.6  # the way taken is left for one whose worst error is under this share of its own
_MARGIN = math.radians(0.5)  # ... and this much less
_SUBSTEPS = 5  # a joint's chase of its goal is worked out in this many steps of a rollout's


class Passage:
    """How a streamed target passes the lock: the way taken now (one of WAYS), and the
    rollouts under way to choose it again.  One per stream; ``way_at`` every cycle."""

    def __init__(self) -> None:
        self.way = "usual"
        self._trials: list[_Rollout] = []
        self._next = -math.inf  # when the way is next looked at

    def way_at(self, model: GimbalModel, setpoint: Setpoint, t: float, near: Joints,
               speeds: Joints, hold_tolerance: float, *, waits_at_limits: bool = True) -> str:
        """The way to pass the lock at ``t``, the joints at ``near`` turning at ``speeds``;
        the rollouts worked on by STEPS_PER_CYCLE steps (begun anew every RECHOOSE_S while
        the target turns towards the lock: see the module's docstring)."""
        if not self._trials:
            if t < self._next:
                return self.way
            self._next = t + RECHOOSE_S
            # rolled out past the prediction's cap, unless that is past already
            ahead = replace(setpoint.as_of(t), until=math.inf)
            times = _times(model, ahead, t)
            if times is None:
                self.way = "usual"
                return self.way
            self._trials = [_Rollout(way, ahead, t, times, near, speeds) for way in WAYS]
            return self.way  # (the times took this cycle's share: the rollouts begin next)
        budget = STEPS_PER_CYCLE
        for trial in self._trials:
            budget = trial.run(model, hold_tolerance, waits_at_limits, budget)
        if budget > 0:  # every rollout done
            worst = {trial.way: trial.worst for trial in self._trials}
            best = min(WAYS, key=worst.__getitem__)
            if worst[best] <= _BETTER * worst[self.way] - _MARGIN:
                self.way = best
            self._trials = []
        return self.way


def _times(model: GimbalModel, setpoint: Setpoint, t: float) -> list[float] | None:
    """The times after ``t`` a passage is rolled out at: STEPS over the horizon and
    _CLOSE around the target's closest approach to the lock (a sweep's error peaks there,
    briefly), spaced by the time the target takes to turn its own miss.  None when the
    target is not turning, or does not come within NEAR_LOCK of the lock."""
    spin = math.sqrt(dot(setpoint.rate, setpoint.rate))
    if spin == 0.0:
        return None
    step = min(max(AHEAD / spin, HORIZON_S[0]), HORIZON_S[1]) / STEPS
    sequence = model.sequence

    def distance(at: float) -> float:
        q = setpoint.at(at)
        return sequence.lock_distance(sequence.angles_of(q.w, q.x, q.y, q.z)[1])
    nearest, k = min((distance(t + k * step), k) for k in range(STEPS + 1))
    if nearest >= NEAR_LOCK:
        return None
    lo, hi = t + max(k - 1, 0) * step, t + min(k + 1, STEPS) * step
    for _ in range(_REFINE):  # the closest approach, between the samples either side
        a, b = lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0
        lo, hi = (lo, b) if distance(a) < distance(b) else (a, hi)
    closest = 0.5 * (lo + hi)
    spacing = max(distance(closest) / spin, _CLOSEST_SPACING_S)
    end = t + STEPS * step
    close = (closest + j * spacing for j in range(-_CLOSE, _CLOSE + 1))
    return sorted({t + k * step for k in range(1, STEPS + 1)}
                  | {c for c in close if t < c < end})


class _Rollout:
    """One way rolled out over the horizon, or until the target is out of the joints'
    reach: each step's goal by that way, each joint chasing it within its speed and
    acceleration (``_chase``); ``worst``: the largest error (rad) on the way."""

    def __init__(self, way: str, setpoint: Setpoint, t: float, times: list[float],
                 near: Joints, speeds: Joints) -> None:
        self.way, self.setpoint, self.t, self.times = way, setpoint, t, times
        self.state = list(zip(near, speeds, strict=True))
        self.goal = near
        self.steps = 0
        self.left = len(times)
        self.worst = 0.0

    def run(self, model: GimbalModel, hold_tolerance: float, waits_at_limits: bool,
            budget: int) -> int:
        """Up to ``budget`` more steps; the budget left."""
        while budget > 0 and self.steps < self.left:
            budget -= 1
            at = self.times[self.steps]
            step = at - (self.times[self.steps - 1] if self.steps else self.t)
            self.steps += 1
            joints = (self.state[0][0], self.state[1][0], self.state[2][0])
            try:
                ahead = joint_goal(model, self.setpoint, at, joints, hold_tolerance,
                                   waits_at_limits=waits_at_limits, way=self.way)
            except UnreachableError:
                self.left = self.steps  # beyond the joints' reach from here on: ways alike
                break
            self.state = [_chase(p, v, g, (a - g) / step, step, joint.max_speed,
                                 joint.max_accel)
                          for (p, v), g, a, joint in zip(self.state, self.goal, ahead,
                                                         model.joints, strict=True)]
            self.goal = ahead
            joints = (self.state[0][0], self.state[1][0], self.state[2][0])
            self.worst = max(self.worst, model.miss(joints, self.setpoint.at(at)))
        return budget


def _chase(p: float, v: float, goal: float, speed: float, step: float, v_max: float,
           a_max: float) -> tuple[float, float]:
    """One joint's (position, velocity) after ``step`` s chasing a goal that moves from
    ``goal`` at ``speed``: in _SUBSTEPS, the velocity that would just stop on it at full
    braking, reached within the acceleration limit (a time-optimal chase, to a step)."""
    dt = step / _SUBSTEPS
    for _ in range(_SUBSTEPS):
        error = goal - p
        wanted = speed + math.copysign(math.sqrt(2.0 * a_max * abs(error)), error)
        wanted = max(-v_max, min(v_max, wanted))
        v += max(-a_max * dt, min(a_max * dt, wanted - v))
        p += v * dt
        goal += speed * dt
    return p, v
