"""How a streamed target passes the lock: the way that keeps it nearest, found by rollout.

Next to the lock there are four ways to pass a target (``tracking.WAYS``):

- "usual": the tracker's own rule, the first joint held across the target's path while
  that misses it by no more than the passing allowance, the exact solution elsewhere;
- "sweep": the exact solution all the way, the first joint swinging round as fast as it
  goes, the joints staying on their branch;
- "through": the first joint held across the path for the whole passage, the middle
  joint crossing its singular angle, so the joints come out on the other branch;
- "lead", on a two-axis head: the sweep's swing of the first joint begun ahead of the
  target, at full speed, timed to be halfway round at the closest approach
  (``tracking.Lead``): near the keyhole a pan off the target costs the pointing little,
  so the swing is best made there, not after.  (On three axes a first joint off its
  exact solution costs the camera's roll as well: there it is not weighed.)

Which is best depends on the passage, how fast and how near it goes, and where each
leaves the joints against their limits: a sweep needs the first joint fast, and coming
out on one branch or the other can put a joint past its limit.  Each way is rolled out
over the target's predicted path (at its rate, as far as it turns AHEAD, each joint chasing
its goal within its speed and acceleration),
and the usual way is left only for one clearly better (hysteresis: a noisy target does
not dither between them), looked at again every RECHOOSE_S while the target is near the
lock.  The rollouts are worked a few steps a control cycle (STEPS_PER_SECOND of the
loop's time), so no cycle takes much longer than another: a choice is made a few cycles
after it was begun, in as much time at any loop rate.

A lead commits the first joint to a long swing on the strength of the prediction, so it
is taken only while the prediction is trusted as far as the swing's end (the target's
turning has changed little over the last half second: a pass overhead, not a wobble
across the lock).  A head whose middle joint cannot pass the lock it nears has no way
through (its rollout is skipped), and looks ahead as far as the first joint's half-turn
swing and half again, so a fast target's swing is seen in time to lead it.
"""

from __future__ import annotations

import math
from dataclasses import replace

from gimbalctl.errors import UnreachableError
from gimbalctl.mechanism.kinematics import GimbalModel, Joint, Joints
from gimbalctl.motion.tracking import WAYS, Lead, Setpoint, Vector, Way, joint_goal
from gimbalctl.orientation.quaternion import dot

AHEAD = math.radians(60.0)  # a passage is rolled out as far as the target turns this much
HORIZON_S = (0.5, 8.0)  # ... in no less and no more time than these
STEPS = 20  # a rollout's steps over that
_CLOSE = 3  # steps either side of the closest approach, besides
_CLOSEST_SPACING_S = 0.005  # ... at least this far apart
_REFINE = 20  # thirds taken off to find the closest approach (to 0.03 % of 2 steps)
NEAR_LOCK = math.radians(30.0)  # a target predicted to come this near the lock is passing it
RECHOOSE_S = 0.2  # how often the way is looked at again
STEPS_PER_SECOND = 400  # rollout steps worked per second of the loop's cycles (4 at 100 Hz)
_BETTER = 0.6  # the way taken is left for one whose worst error is under this share of its own
_MARGIN = math.radians(0.5)  # ... and this much less
_SUBSTEPS = 5  # a joint's chase of its goal is worked out in this many steps of a rollout's
_SWING = math.radians(90.0)  # a sweep that turns the first joint this far can be led
_TRUSTED = math.radians(10.0)  # a prediction is trusted as long as its turning's change
# (over the last _WATCH_S or more) carries the target less than this off it
_WATCH_S = 0.1  # the target's turning is noted this often
_WINDOW_S = 0.5  # ... and kept this long
_SWING_HORIZON = 1.5  # half-turn swings' times a head's rollouts look ahead at least...
_PAST_LOCK = math.radians(5.0)  # ... where its middle joint cannot turn this far past the lock


class Passage:
    """How a streamed target passes the lock: the way taken now (one of WAYS), and the
    rollouts under way to choose it again.  One per stream; ``way_at`` every cycle."""

    def __init__(self) -> None:
        self.way: Way = "usual"
        self._trials: list[_Rollout] = []
        self._closest = 0.0  # when the target passes nearest the lock, as last rolled out
        self._next = -math.inf  # when the way is next looked at
        # The target's turning (base frame) as seen, (t, turning), _WATCH_S apart over the
        # last _WINDOW_S, oldest first.
        self._seen: list[tuple[float, Vector]] = []
        self._trusted = 0.0  # s ahead the prediction is trusted, as of the last look

    def way_at(self, model: GimbalModel, setpoint: Setpoint, t: float, near: Joints,
               speeds: Joints, hold_tolerance: float, *, waits_at_limits: bool = True,
               period: float = 0.01) -> Way:
        """The way to pass the lock at ``t``, the joints at ``near`` turning at ``speeds``;
        the rollouts worked on for a cycle of ``period`` s, STEPS_PER_SECOND (begun anew
        every RECHOOSE_S while the target turns towards the lock: see the module's
        docstring)."""
        self._watch(setpoint, t)
        if not self._trials:
            if t < self._next:
                return self.way
            self._next = t + RECHOOSE_S
            # rolled out past the prediction's cap, unless that is past already
            ahead = replace(setpoint.as_of(t), until=math.inf)
            found = _times(model, ahead, t)
            if found is None:
                self.way = "usual"
                return self.way
            times, self._closest = found
            q = ahead.at(self._closest)
            blocked = model.two_axis and not _passes(
                model, model.sequence.angles_of(q.w, q.x, q.y, q.z)[1])
            # (A head that cannot pass the lock has no way through: its rollout would
            # be the usual one's, a quarter of the time to a choice.)
            self._trials = [_Rollout(way, ahead, t, times, near, speeds) for way in WAYS
                            if way != "lead" and not (blocked and way == "through")]
            return self.way  # (the times took this cycle's share: the rollouts begin next)
        budget = max(1, round(STEPS_PER_SECOND * period))
        for trial in self._trials:
            budget = trial.run(model, hold_tolerance, waits_at_limits, budget)
        if budget > 0 and (lead := self._lead(model, t)) is not None:
            self._trials.append(lead)  # the sweep known: its lead rolled out next
            budget = lead.run(model, hold_tolerance, waits_at_limits, budget)
        if budget > 0:  # every rollout done
            self._trust(t)
            ways = {_kind(trial.way): trial.way for trial in self._trials}
            worst = {_kind(trial.way): trial.worst for trial in self._trials
                     if not self._untrusted(trial.way, t)}
            best = min(worst, key=worst.__getitem__)
            now = _kind(self.way)
            if worst[best] <= _BETTER * worst.get(now, math.inf) - _MARGIN:
                self.way = ways[best]
            elif now in ways and isinstance(self.way, Lead) and self.way.start > t:
                self.way = ways[now]  # a lead not yet begun: timed anew
            self._trials = []
        return self.way

    def _watch(self, setpoint: Setpoint, t: float) -> None:
        """Note the target's turning (base frame) at ``t``, every _WATCH_S, while it turns
        (a stream not yet read as turning says nothing of how it will)."""
        seen = self._seen
        if seen and t - seen[-1][0] < _WATCH_S:
            return
        now = setpoint.as_of(t)
        if now.rate == (0.0, 0.0, 0.0):
            return
        seen.append((t, now.rate if now.frame == "base" else now.at(t).rotate(now.rate)))
        while t - seen[0][0] > _WINDOW_S:
            del seen[0]

    def _trust(self, t: float) -> None:
        """How far ahead the target's prediction is trusted at ``t``, from how its turning
        changed over the last _WINDOW_S (the most, from any turning seen to the last): a
        constant turning (a pass overhead) for as long as the rollouts look, a wobble's
        for the moment its change takes to carry the target _TRUSTED off
        (|Δω / Δt| τ² / 2); none without two turnings seen."""
        seen = self._seen
        if len(seen) < 2 or t - seen[-1][0] > _WATCH_S:
            self._trusted = 0.0
            return
        last, spin = seen[-1]
        accel = 0.0
        for when, before in seen[:-1]:
            change = [a - b for a, b in zip(spin, before, strict=True)]
            accel = max(accel, math.sqrt(dot(change, change)) / (last - when))
        self._trusted = math.inf if accel == 0.0 else math.sqrt(2.0 * _TRUSTED / accel)

    def _untrusted(self, way: Way, t: float) -> bool:
        """Whether ``way`` is a lead not yet under way at ``t`` that would end beyond the
        time the prediction is trusted for (a lead under way goes on)."""
        if not isinstance(way, Lead) or (isinstance(self.way, Lead)
                                         and self.way.start <= t):
            return False
        return way.end - t > self._trusted

    def _lead(self, model: GimbalModel, t: float) -> _Rollout | None:
        """The lead's rollout, once the sweep's is done and it swings the first joint
        _SWING or more (else None): from the joints' state the rollouts began at, the swing
        to where the sweep ends, at full speed from rest, its middle at the closest
        approach (or at once, where that is late); a lead already under way goes on from
        where it is (its start kept).  It is weighed only while the prediction is trusted
        as far as its end (``_untrusted``)."""
        if not model.two_axis or any(_kind(trial.way) == "lead" for trial in self._trials):
            return None  # (on three axes a first joint off its exact solution costs roll)
        sweep = next(trial for trial in self._trials if trial.way == "sweep")
        if sweep.steps < sweep.left:
            return None
        first = sweep.goal[0]
        turn = abs(first - sweep.start[0])
        if turn < _SWING:
            return None
        swing = swing_time(model.joints[0], turn)
        # Its middle at the closest approach, or at once where that is late already.
        start = max(self._closest - 0.5 * swing, sweep.t)
        if isinstance(self.way, Lead) and self.way.start <= t:
            start = self.way.start
        return _Rollout(Lead(start, first, start + swing), sweep.setpoint, sweep.t,
                        sweep.times, sweep.start, sweep.speeds)


def _passes(model: GimbalModel, middle: float) -> bool:
    """Whether the middle joint can turn _PAST_LOCK beyond the lock nearest the middle
    angle ``middle`` (as ``angles_of`` gives it), on either branch's side of it."""
    joint, sequence = model.joints[1], model.sequence
    lock = min(sequence.lock_middle, key=lambda angle: abs(math.remainder(middle - angle,
                                                                         2.0 * math.pi)))
    return any(joint.min_rad <= c - _PAST_LOCK and c + _PAST_LOCK <= joint.max_rad
               for c in (lock - 2.0 * math.pi, lock, lock + 2.0 * math.pi))


def swing_time(joint: Joint, turn: float) -> float:
    """Seconds ``joint`` takes to turn ``turn`` rad from rest to rest at full speed and
    acceleration."""
    if turn > joint.max_speed ** 2 / joint.max_accel:
        return turn / joint.max_speed + joint.max_speed / joint.max_accel
    return 2.0 * math.sqrt(turn / joint.max_accel)


def _kind(way: Way) -> str:
    """The name among WAYS of ``way``."""
    return "lead" if isinstance(way, Lead) else way


def _times(model: GimbalModel, setpoint: Setpoint, t: float
           ) -> tuple[list[float], float] | None:
    """The times after ``t`` a passage is rolled out at: STEPS over the horizon and
    _CLOSE around the target's closest approach to the lock (a sweep's error peaks there,
    briefly), spaced by the time the target takes to turn its own miss; and the time of
    that closest approach.  None when the target is not turning, or does not come within
    NEAR_LOCK of the lock."""
    spin = math.sqrt(dot(setpoint.rate, setpoint.rate))
    if spin == 0.0:
        return None
    sequence = model.sequence

    def middle(at: float) -> float:
        q = setpoint.at(at)
        return sequence.angles_of(q.w, q.x, q.y, q.z)[1]

    def distance(at: float) -> float:
        return sequence.lock_distance(middle(at))

    step = min(max(AHEAD / spin, HORIZON_S[0]), HORIZON_S[1]) / STEPS
    nearest, k = min((distance(t + k * step), k) for k in range(STEPS + 1))
    swing = _SWING_HORIZON * swing_time(model.joints[0], math.pi)
    if (model.two_axis and nearest < NEAR_LOCK and STEPS * step < swing
            and not _passes(model, middle(t + k * step))):
        # A head's lock its middle joint cannot pass: the first joint must swing round
        # it, so the rollouts look as far as that swing and half again, to lead it.
        step = min(swing, HORIZON_S[1]) / STEPS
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
                  | {c for c in close if t < c < end}), closest


class _Rollout:
    """One way rolled out over the horizon, or until the target is out of the joints'
    reach: each step's goal by that way, each joint chasing it within its speed and
    acceleration (``_chase``); ``worst``: the largest error (rad) on the way."""

    def __init__(self, way: Way, setpoint: Setpoint, t: float, times: list[float],
                 near: Joints, speeds: Joints) -> None:
        self.way, self.setpoint, self.t, self.times = way, setpoint, t, times
        self.start, self.speeds = near, speeds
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
