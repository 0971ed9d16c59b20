"""Online joint trajectories (ruckig): moves from any state, braking, one tracking step.

ruckig plans time-optimal, jerk-limited, synchronised multi-axis motion from
any current state (position, velocity, acceleration) to a target state, in a
few microseconds.  So a move can start while the joints are moving (it blends
instead of reversing past the limits), a stop starts from the actual motion,
and a streamed target can be re-planned every cycle.  Plans are sampled at
measured time (``state(t)``), never stepped by a nominal period, so a late
cycle never makes a jump.

Everything here is pure: joint limits in, trajectories out, no bus.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Protocol

from gimbalctl.bounds import MAX_DURATION_S
from gimbalctl.errors import MotionError
from gimbalctl.mechanism.kinematics import GimbalModel, Joint, Joints
from gimbalctl.orientation.quaternion import Quaternion

if TYPE_CHECKING:  # imported where a trajectory is planned: a status or a stop at rest plans none
    import ruckig

ZERO: Joints = (0.0, 0.0, 0.0)
_PEAK_SAMPLES = 256  # samples to find a plan's peak rates (ruckig reports no velocity extrema)


@dataclass(frozen=True, slots=True)
class JointState:
    """Where the joints are commanded to be, and how fast that changes (rad, rad/s, rad/s²)."""

    position: Joints
    velocity: Joints = ZERO
    acceleration: Joints = ZERO

    @property
    def at_rest(self) -> bool:
        """True when no joint moves (it may be about to: the acceleration is not looked at)."""
        return self.velocity == ZERO


class Plan(Protocol):
    """What the control loop needs of a move: its state at any time since it began."""

    @property
    def mode(self) -> str: ...

    @property
    def duration(self) -> float: ...

    @property
    def final(self) -> Joints: ...

    @property
    def peak_rates(self) -> Joints: ...

    @property
    def peak_accels(self) -> Joints: ...

    def state(self, t: float) -> JointState: ...

    def sample(self, t: float) -> Joints: ...

    def orientation(self, t: float) -> Quaternion: ...


def _triple(values: Sequence[float]) -> Joints:
    return float(values[0]), float(values[1]), float(values[2])


class OnlineMove:
    """A ruckig trajectory as a Plan: sampled at any time, exact at its end.

    ``recipe`` is the call that made it: a ruckig trajectory does not pickle, so the move
    pickles as that call (which plans the same trajectory again where it is unpickled)."""

    def __init__(self, model: GimbalModel, mode: str, trajectory: ruckig.Trajectory,
                 recipe: Callable[[], OnlineMove]) -> None:
        self._model = model
        self.mode = mode
        self._trajectory = trajectory
        self._recipe = recipe
        self.duration: float = trajectory.duration
        self.final: Joints = _triple(trajectory.at_time(self.duration)[0])
        peak_v = [0.0, 0.0, 0.0]
        peak_a = [0.0, 0.0, 0.0]
        for k in range(_PEAK_SAMPLES + 1):
            _, v, a = trajectory.at_time(self.duration * k / _PEAK_SAMPLES)
            for j in range(3):
                peak_v[j] = max(peak_v[j], abs(v[j]))
                peak_a[j] = max(peak_a[j], abs(a[j]))
        self.peak_rates: Joints = _triple(peak_v)
        self.peak_accels: Joints = _triple(peak_a)

    def state(self, t: float) -> JointState:
        """Position, velocity and acceleration ``t`` s after the start (at rest past the end)."""
        if t >= self.duration:
            return JointState(self.final)
        p, v, a = self._trajectory.at_time(max(t, 0.0))
        return JointState(_triple(p), _triple(v), _triple(a))

    def sample(self, t: float) -> Joints:
        """The joint goals at ``t``."""
        return self.state(t).position

    def orientation(self, t: float) -> Quaternion:
        """The camera orientation the joints give at ``t``."""
        return self._model.forward(self.sample(t))

    def __reduce__(self) -> tuple[Callable[[Callable[[], OnlineMove]], OnlineMove],
                                  tuple[Callable[[], OnlineMove]]]:
        return (_remade, (self._recipe,))


def _remade(recipe: Callable[[], OnlineMove]) -> OnlineMove:
    return recipe()


def _input(joints: Sequence[Joint], start: JointState,
           speed_scale: float = 1.0) -> ruckig.InputParameter:
    import ruckig

    inp = ruckig.InputParameter(3)
    inp.current_position = list(start.position)
    inp.current_velocity = list(start.velocity)
    inp.current_acceleration = list(start.acceleration)
    inp.max_velocity = [j.max_speed * speed_scale for j in joints]
    inp.max_acceleration = [j.max_accel for j in joints]
    inp.max_jerk = [j.max_jerk for j in joints]
    return inp


def _calculate(inp: ruckig.InputParameter) -> ruckig.Trajectory:
    """ruckig's trajectory for ``inp``; MotionError when it finds none.

    ruckig can fail on a tiny displacement through a floating-point comparison
    (its issues 19 and 141); nudging the start by 1e-10 rad gets round it, so
    that is tried once before giving up.
    """
    import ruckig

    trajectory = ruckig.Trajectory(3)
    reason = ""
    for nudge in (0.0, 1e-10):
        if nudge:
            inp.current_position = [p + nudge for p in inp.current_position]
        try:
            result = ruckig.Ruckig(3).calculate(inp, trajectory)
        except ruckig.RuckigError as exc:  # input it cannot plan
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else "no reason"
            continue
        if result in (ruckig.Result.Working, ruckig.Result.Finished):
            return trajectory
        reason = f"ruckig: {result}"
    raise MotionError(f"no trajectory for this move ({reason})")


def joint_move(model: GimbalModel, start: JointState, goal: Sequence[float] | JointState, *,
               speed_scale: float = 1.0, duration: float | None = None) -> OnlineMove:
    """The time-optimal synchronised move from ``start`` (any state) to rest at ``goal``,
    or onto ``goal``'s motion when it is a joint state (a planned path joined on the way).

    From rest the joints move on a straight line in joint space (phase
    synchronisation), every joint arriving together; from a moving start the
    move blends out of the current motion.  ``speed_scale`` scales every
    joint's speed limit; ``duration`` makes the move last at least that long.
    """
    import ruckig

    inp = _input(model.joints, start, speed_scale)
    if isinstance(goal, JointState):
        inp.target_position = list(goal.position)
        inp.target_velocity = list(goal.velocity)
        inp.target_acceleration = list(goal.acceleration)
    else:
        inp.target_position = list(_triple(goal))
    inp.synchronization = ruckig.Synchronization.Phase
    if duration is not None:
        inp.minimum_duration = duration
    if duration is not None:
        check_within_a_day(duration)
    move = OnlineMove(model, "joint", _calculate(inp), partial(
        joint_move, model, start, goal, speed_scale=speed_scale, duration=duration))
    check_within_a_day(move.duration)
    return move


def check_within_a_day(seconds: float) -> None:
    """MotionError for a move longer than ``MAX_DURATION_S`` (or not a number of seconds):
    an input mistake, not a camera move."""
    if not seconds <= MAX_DURATION_S:
        raise MotionError(f"the move would take {seconds:.3g} s: more than a day "
                          "(is --speed or --duration what you meant?)")


def braking(model: GimbalModel, start: JointState) -> OnlineMove:
    """Every joint from ``start`` to a standstill as fast as its limits allow.

    Each joint brakes on its own (no synchronisation): without a jerk limit
    it stops within v²/2a of where it was.
    """
    import ruckig

    inp = _input(model.joints, start)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.synchronization = ruckig.Synchronization.No
    inp.target_velocity = [0.0, 0.0, 0.0]
    inp.target_acceleration = [0.0, 0.0, 0.0]
    return OnlineMove(model, "brake", _calculate(inp), partial(braking, model, start))


def track(model: GimbalModel, start: JointState, position: Sequence[float],
          velocity: Sequence[float], dt: float) -> JointState:
    """The state ``dt`` s along the fastest way from ``start`` onto a moving target.

    The target is at ``position`` now, moving on at ``velocity`` (each inside
    the joint limits).  Planned in the target's own moving frame (relative
    position and velocity to zero, the speed limits shifted by the target's
    speed), this is the time-optimal interception, not a chase of where the
    target was; re-planned every cycle it tracks a streamed setpoint with the
    velocity and acceleration continuous and within limits.
    """
    import ruckig

    target_v = [max(-0.999 * j.max_speed, min(0.999 * j.max_speed, v))
                for v, j in zip(velocity, model.joints, strict=True)]
    inp = _input(model.joints, JointState(
        _triple([p - q for p, q in zip(start.position, position, strict=True)]),
        _triple([v - w for v, w in zip(start.velocity, target_v, strict=True)]),
        start.acceleration))
    inp.max_velocity = [j.max_speed - w for j, w in zip(model.joints, target_v, strict=True)]
    inp.min_velocity = [-j.max_speed - w for j, w in zip(model.joints, target_v, strict=True)]
    inp.target_position = [0.0, 0.0, 0.0]
    inp.synchronization = ruckig.Synchronization.No
    try:
        trajectory = _calculate(inp)
    except MotionError:
        return _step_towards(model, start, position, target_v, dt)
    p, v, a = trajectory.at_time(min(dt, trajectory.duration))
    if dt >= trajectory.duration:
        p, v, a = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    return JointState(
        _triple([e + q + w * dt for e, q, w in zip(p, position, target_v, strict=True)]),
        _triple([e + w for e, w in zip(v, target_v, strict=True)]), _triple(a))


def _step_towards(model: GimbalModel, start: JointState, position: Sequence[float],
                  velocity: Sequence[float], dt: float) -> JointState:
    """A plain rate-limited step onto the target, for the rare input ruckig cannot plan:
    the target's velocity plus its offset closed over a few cycles, within the limits."""
    pos, vel, acc = [], [], []
    for p, v, q, w, j in zip(start.position, start.velocity, position, velocity,
                             model.joints, strict=True):
        wanted = w + (q - p) / max(dt, 0.05)
        new = max(v - j.max_accel * dt, min(v + j.max_accel * dt, wanted))
        new = max(-j.max_speed, min(j.max_speed, new))
        pos.append(p + 0.5 * (v + new) * dt)
        vel.append(new)
        acc.append((new - v) / dt if dt > 0 else 0.0)
    return JointState(_triple(pos), _triple(vel), _triple(acc))


def rest_to_rest_time(distance: float, joint: Joint) -> float:
    """The shortest time for one joint to move ``distance`` from rest to rest.

    The trapezoid (or triangle) at the joint's speed and acceleration limits;
    with a jerk limit, ruckig's time-optimal profile.  The reference a planned
    move is measured against.
    """
    d = abs(distance)
    if d == 0.0:
        return 0.0
    if math.isinf(joint.max_jerk):
        v, a = joint.max_speed, joint.max_accel
        if d <= v * v / a:
            return 2.0 * math.sqrt(d / a)
        return d / v + v / a
    import ruckig

    inp = ruckig.InputParameter(1)
    inp.current_position = [0.0]
    inp.target_position = [d]
    inp.max_velocity = [joint.max_speed]
    inp.max_acceleration = [joint.max_accel]
    inp.max_jerk = [joint.max_jerk]
    trajectory = ruckig.Trajectory(1)
    ruckig.Ruckig(1).calculate(inp, trajectory)
    return float(trajectory.duration)


def camera_speed(model: GimbalModel, plan: Plan) -> float:
    """The camera's peak angular speed along ``plan`` (rad/s), sampled finely."""
    if plan.duration <= 0.0:
        return 0.0
    dt = plan.duration / _PEAK_SAMPLES
    quats = [model.forward(plan.sample(k * dt)) for k in range(_PEAK_SAMPLES + 1)]
    return max(a.angle_to(b) for a, b in itertools.pairwise(quats)) / dt


def capped_joint_move(model: GimbalModel, start: JointState, goal: Sequence[float], *,
                      speed: float | None = None,
                      duration: float | None = None) -> OnlineMove:
    """``joint_move`` with the camera's angular speed kept within ``speed`` (rad/s).

    The joint speed limits are scaled down until the sampled camera speed is
    within the cap (a joint-space line turns the camera at a rate proportional
    to the joints' rate along it).
    """
    scale = 1.0
    move = joint_move(model, start, goal, duration=duration)
    for _ in range(8):
        if speed is None:
            break
        peak = camera_speed(model, move)
        if peak <= speed * 1.001:
            break
        scale *= 0.999 * speed / peak
        check_within_a_day(move.duration / scale)
        move = joint_move(model, start, goal, speed_scale=scale, duration=duration)
    return move
