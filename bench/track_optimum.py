"""The optimum a tracker could reach on a streamed target: direct transcription, casadi + ipopt.

The joints move as a double integrator sampled at the bench's clock (``dt``): position,
velocity and acceleration at every sample are the decision variables, the acceleration
constant over each interval, within each joint's position, speed and acceleration limits.
The objective is the worst orientation error over the counted samples, written smoothly as
an epigraph: ``1 - (q(p_k)·q_k)² <= s`` (the sine squared of half the error), plus a small
weight (``MEAN_WEIGHT``) on the mean of the same terms, which makes the optimum also recover
soon after the passage instead of idling at its worst error; it costs the worst error at most
a factor sqrt(1 + MEAN_WEIGHT).

On a two-axis head the error is the pointing error (``GimbalModel.miss``): the angle between
the camera's optical axis (x) and the target's, the roll about it free.  Only the head's two
joints are variables, and the epigraph is ``(1 - u(p_k)·t_k) / 2 <= s`` with u and t the
two optical axes: again the sine squared of half the error.

ipopt finds local optima, so it runs from several initial guesses (the exact nearest solution
sample by sample, the first joint held, the other branch, a straight line through) and keeps
the best, stopping early once one meets a proven lower bound.  Each answer is then proved on
the fine grid: the accelerations are integrated again from the start (no solver tolerance is
relied on) and every limit is checked at ``DENSE`` points in each interval; the position
limits are shrunk by the most a constant acceleration can overshoot between two samples
inside the limits (a·dt²/8), so none is crossed between.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import casadi

from gimbalctl import Quaternion
from gimbalctl.errors import UnreachableError
from gimbalctl.mechanism.kinematics import GimbalModel, Joint, Joints

MEAN_WEIGHT = 0.01
DENSE = 10  # points checked inside each interval
SCALE = 1.0 / math.sin(math.radians(0.5)) ** 2  # s in units of a 1° error's
LIMIT_TOL = 1e-7  # rad, rad/s, rad/s²: what the check allows beyond a limit
_IPOPT: dict[str, float | str | bool] = {
    "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 3000,
    "ipopt.tol": 1e-9, "ipopt.acceptable_tol": 1e-7}

Trajectory = list[tuple[float, ...]]  # the driven joints at every sample
OPTICAL = (1.0, 0.0, 0.0)  # the camera looks along its own x


def driven(model: GimbalModel) -> tuple[Joint, ...]:
    """The joints the optimum moves: a head's two (its free roll costs no error)."""
    return model.joints[:model.driven]


class Optimum(NamedTuple):
    """The best trajectory found: its errors (degrees, every sample) and where it came from."""

    errors_deg: list[float]
    guess: str
    solve_s: float

    def worst(self, first: int) -> float:
        """The worst error in degrees over samples ``first`` onwards."""
        return max(self.errors_deg[first:])


def _elementary(axis: int, angle: casadi.SX) -> list[casadi.SX]:
    """The quaternion (w, x, y, z) of a turn by ``angle`` about base axis ``axis``."""
    q = [casadi.cos(angle / 2), casadi.SX(0), casadi.SX(0), casadi.SX(0)]
    q[axis + 1] = casadi.sin(angle / 2)
    return q


def _product(p: Sequence[casadi.SX], q: Sequence[casadi.SX]) -> list[casadi.SX]:
    """The Hamilton product p q of two quaternions (w, x, y, z)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return [pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw]


def _forward(model: GimbalModel, p: casadi.SX) -> list[casadi.SX]:
    """The camera's quaternion of the driven joints ``p``, symbolic (the mechanism is
    intrinsic)."""
    axes = model.sequence.axes
    q = _elementary(axes[0], p[0])
    for i in range(1, model.driven):
        q = _product(q, _elementary(axes[i], p[i]))
    return q


def _term(model: GimbalModel, q: Sequence[casadi.SX], target: Quaternion) -> casadi.SX:
    """The sine squared of half the error (``GimbalModel.miss``) of the symbolic camera
    ``q``."""
    w, x, y, z = q
    if model.two_axis:  # the optical axis: the first column of q's rotation matrix
        t = target.rotate(OPTICAL)
        u = (1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y))
        return (1 - (u[0] * t[0] + u[1] * t[1] + u[2] * t[2])) / 2
    d = w * target.w + x * target.x + y * target.y + z * target.z
    return 1 - d * d


class _Problem(NamedTuple):
    """The transcribed problem: its solver and the bounds on x and g."""

    solver: casadi.Function
    lbx: list[float]
    ubx: list[float]
    lbg: list[float]
    ubg: list[float]
    n: int


def _bounds(model: GimbalModel, n: int, start: Sequence[float], velocity: Sequence[float],
            dt: float) -> tuple[list[float], list[float]]:
    """Bounds on x = (p, v per sample; a per interval; s), the start fixed."""
    lo: list[float] = []
    hi: list[float] = []
    joints = driven(model)
    for k in range(n + 1):
        for j, joint in enumerate(joints):
            margin = joint.max_accel * dt * dt / 8
            lo.append(start[j] if k == 0 else joint.min_rad + margin)
            hi.append(start[j] if k == 0 else joint.max_rad - margin)
        for j, joint in enumerate(joints):
            lo.append(velocity[j] if k == 0 else -joint.max_speed)
            hi.append(velocity[j] if k == 0 else joint.max_speed)
    for _ in range(n):
        lo.extend(-j.max_accel for j in joints)
        hi.extend(j.max_accel for j in joints)
    return [*lo, 0.0], [*hi, SCALE]


def _problem(model: GimbalModel, targets: Sequence[Quaternion], first: int,
             start: Sequence[float], velocity: Sequence[float], dt: float) -> _Problem:
    """The NLP: dynamics as equalities, the epigraph as inequalities."""
    n, m = len(targets) - 1, model.driven
    x = casadi.SX.sym("x", 2 * m * (n + 1) + m * n + 1)
    pos = [x[2 * m * k: 2 * m * k + m] for k in range(n + 1)]
    vel = [x[2 * m * k + m: 2 * m * (k + 1)] for k in range(n + 1)]
    acc = [x[2 * m * (n + 1) + m * k: 2 * m * (n + 1) + m * (k + 1)] for k in range(n)]
    s = x[-1]
    g: list[casadi.SX] = []
    for k in range(n):
        g.append(pos[k + 1] - pos[k] - vel[k] * dt - acc[k] * (dt * dt / 2))
        g.append(vel[k + 1] - vel[k] - acc[k] * dt)
    terms = []
    for k in range(first, n + 1):
        terms.append(_term(model, _forward(model, pos[k]), targets[k]) * SCALE)
    g.extend(term - s for term in terms)
    objective = s + MEAN_WEIGHT * casadi.sum1(casadi.vertcat(*terms)) / len(terms)
    solver = casadi.nlpsol("optimum", "ipopt", {"x": x, "f": objective,
                                                "g": casadi.vertcat(*g)}, _IPOPT)
    lbx, ubx = _bounds(model, n, start, velocity, dt)
    equal = 2 * m * n
    return _Problem(solver, lbx, ubx, [0.0] * equal + [-casadi.inf] * len(terms),
                    [0.0] * (equal + len(terms)), n)


def _initial(model: GimbalModel, path: Trajectory, velocity: Sequence[float],
             dt: float) -> list[float]:
    """x0 from a joint path: velocities and accelerations by differences, within limits."""
    n, joints = len(path) - 1, driven(model)
    vel = [tuple(velocity)] + [tuple((b - a) / dt for a, b in zip(path[k - 1], path[k],
                                                                  strict=True))
                               for k in range(1, n + 1)]
    x0: list[float] = []
    for k in range(n + 1):
        x0.extend(_clamp(path[k], [(j.min_rad, j.max_rad) for j in joints]))
        x0.extend(_clamp(vel[k], [(-j.max_speed, j.max_speed) for j in joints]))
    for k in range(n):
        x0.extend(_clamp([(b - a) / dt for a, b in zip(vel[k], vel[k + 1], strict=True)],
                         [(-j.max_accel, j.max_accel) for j in joints]))
    return [*x0, 1.0]


def _clamp(values: Sequence[float], ranges: Sequence[tuple[float, float]]) -> list[float]:
    """Each value inside its range."""
    return [min(max(v, lo), hi) for v, (lo, hi) in zip(values, ranges, strict=True)]


def flip(model: GimbalModel, joints: Joints, near: Joints) -> Joints:
    """The other exact branch of ``joints``, each angle at its 2π copy nearest ``near``."""
    mirror = 0.0 if model.sequence.proper else math.pi
    other = (joints[0] + math.pi, mirror - joints[1], joints[2] + math.pi)
    return tuple(a + 2 * math.pi * round((c - a) / (2 * math.pi))  # type: ignore[return-value]
                 for a, c in zip(other, near, strict=True))


def guesses(model: GimbalModel, targets: Sequence[Quaternion],
            start: Joints) -> dict[str, Trajectory]:
    """Initial joint paths (of the driven joints): the nearest exact solution chained from
    ``start``, its other branch, the first joint held at its start, and a straight line to
    the exact end."""
    exact, held, current = [start], [start], start
    for q in targets[1:]:
        current = model.solve(q, current)
        exact.append(current)
        held.append(model.held(q, (start[0], *held[-1][1:])) or current)
    other = [start]
    for joints in exact[1:]:
        other.append(flip(model, joints, other[-1]))
    n = len(targets) - 1
    end = exact[-1]
    line = [tuple(a + (b - a) * k / n for a, b in zip(start, end, strict=True))
            for k in range(n + 1)]
    paths: dict[str, list[Joints]] = {"exact": exact, "held": held, "other branch": other,
                                      "straight": line}  # type: ignore[dict-item]
    return {name: [p[:model.driven] for p in path] for name, path in paths.items()}


def rollout(model: GimbalModel, x: Sequence[float], n: int, start: Sequence[float],
            velocity: Sequence[float], dt: float) -> Trajectory:
    """The samples of the solution's accelerations integrated from the start, every limit
    checked at DENSE points per interval (UnreachableError names what is crossed)."""
    m = model.driven
    p, v = list(start), list(velocity)
    out = [tuple(p)]
    for k in range(n):
        a = x[2 * m * (n + 1) + m * k: 2 * m * (n + 1) + m * (k + 1)]
        for j, joint in enumerate(driven(model)):
            _check_interval(joint.name, p[j], v[j], a[j], dt, joint.min_rad, joint.max_rad,
                            joint.max_speed, joint.max_accel)
            p[j] += v[j] * dt + a[j] * dt * dt / 2
            v[j] += a[j] * dt
        out.append(tuple(p))
    return out


def _check_interval(name: str, p: float, v: float, a: float, dt: float, lo: float, hi: float,
                    speed: float, accel: float) -> None:
    """Raise UnreachableError if one interval's motion leaves a limit anywhere in it."""
    if abs(a) > accel + LIMIT_TOL:
        raise UnreachableError(f"{name}: acceleration {a:.6g} rad/s² beyond {accel:.6g}")
    for i in range(DENSE + 1):
        tau = dt * i / DENSE
        at, speed_now = p + v * tau + a * tau * tau / 2, abs(v + a * tau)
        if not lo - LIMIT_TOL <= at <= hi + LIMIT_TOL:
            raise UnreachableError(f"{name}: position {at:.6g} rad outside {lo:.6g}..{hi:.6g}")
        if speed_now > speed + LIMIT_TOL:
            raise UnreachableError(f"{name}: speed {speed_now:.6g} rad/s beyond {speed:.6g}")


def errors(model: GimbalModel, path: Trajectory, targets: Sequence[Quaternion]) -> list[float]:
    """The error (degrees, ``GimbalModel.miss``) of each sample of ``path``."""
    return [math.degrees(model.miss(p, q)) for p, q in zip(path, targets, strict=True)]


def optimum(model: GimbalModel, targets: Sequence[Quaternion], first: int, start: Joints,
            velocity: Joints, dt: float, enough: float = 0.0,
            log: Callable[[str], None] | None = None) -> Optimum:
    """The best of the guesses' local optima, proved on the fine grid; the guesses left are
    not tried once one is within ``enough`` degrees (a proven bound's: none does better).
    On a head only its two joints move (of ``start`` and ``velocity``, the first two)."""
    began = time.perf_counter()
    p0, v0 = start[:model.driven], velocity[:model.driven]
    problem = _problem(model, targets, first, p0, v0, dt)
    best: Optimum | None = None
    for name, path in guesses(model, targets, start).items():
        answer = problem.solver(x0=_initial(model, path, v0, dt), lbx=problem.lbx,
                                ubx=problem.ubx, lbg=problem.lbg, ubg=problem.ubg)
        x = [float(v) for v in answer["x"].full().ravel()]
        try:
            found = errors(model, rollout(model, x, problem.n, p0, v0, dt), targets)
        except UnreachableError as exc:
            if log is not None:
                log(f"guess {name!r} left a limit: {exc}")
            continue
        if best is None or max(found[first:]) < best.worst(first):
            best = Optimum(found, name, 0.0)
        if best.worst(first) <= enough:
            break
    if best is None:
        raise RuntimeError("no guess gave a trajectory within the limits")
    return best._replace(solve_s=time.perf_counter() - began)
