"""Streamed-target tracking on the simulated gimbal, against the optimum and a proven bound.

The tracker under test is ``Gimbal.follow`` on the simulator in stepped time: setpoints go
out at the first step at or after their times, the errors are sampled on the stepped
clock's grid after each step: the rig's loop period (10 ms; 20 ms on the XL430 head, whose
57600 baud runs its loop at 50 Hz).  Each case prints the worst orientation error,
commanded and measured (on a two-axis head the pointing error: the angle between the
camera's optical axis and the target's, the roll the head cannot give left out), beside:

- the optimum (track_optimum): the least worst error any joint motion within the rig's
  position, speed and acceleration limits keeps on the same samples, by direct
  transcription with casadi + ipopt from several initial guesses, proved on the fine grid.
  It starts at the gimbal's start joints, moving as the target's own exact solution does
  there (the tracker starts at rest: the lead-in before the errors count is its catch-up);
- the proven lower bound (track_bound): no controller does better, whatever it knows; the
  optimum is never below it (the bench aborts if it is), and where the gap between them
  exceeds 5 % ipopt may have stopped in a local optimum: the ratios against the bound are
  printed too;
- naive Euler decomposition: the same stream and limits, the joints tracking ``as_euler``
  of the target (no nearest solution, no hold), in pure simulation.

Default: three scenarios on the built-in rig and on each shipped two-axis head, a target
turning 30°/s streamed at 20 Hz with feed-forward, far from the lock and passing 1° and
0.1° from it (on a head, from its keyhole: the zenith, the pan undefined there).

``--family N`` (default 240): N seeded passages spread over the rigs (the built-in one,
each bench-only config in bench/track_rigs/, whose locks are inside their joint ranges,
and the shipped two-axis heads, configs/pan-tilt-*.toml).  A passage is the camera's
last-joint axis (a head's optical axis) crossing near the rig's lock direction (the first
joint's axis; of the two, the one whose middle angle lies deeper inside the middle joint's
range) on a near-great circle: closest approach 0.05°-10°, 5-90°/s, any direction of
travel and roll offset about the last axis, starting on the branch the nearest solution
picks or on the other one where that is within the limits, with and without rate
feed-forward, setpoints at 10, 20 or 50 Hz with ±20 % seeded jitter on each interval;
drawn again where the rig cannot reach the whole path.  It prints per rig and overall the
distribution of measured/optimal and commanded/optimal (denominators at least 0.02°), how
many passages meet the targets, the worst passages, and naive decomposition beside them;
then the tracking step's CPU per control cycle (the way to pass the lock, the joint target,
the trajectory step), the family's passages replayed at the loop's rate, beside the loop's
period.  ``--quick``: the first 12 passages of the family.

The optima, bounds and the far-from-lock lags (the measured error of a pan about the first
axis at the passage's speed and stream, 60° from the lock, on the same rig) are cached in
bench/.track_cache/, keyed by VERSION, the seed, the rig file's hash and the passage (the
lags also by the hash of gimbalctl's code, which they measure).

Run: ``python bench/bench_track.py [--family N | --quick] [--seed S]``.
"""

from __future__ import annotations

import argparse
import collections
import functools
import hashlib
import itertools
import json
import math
import random
import statistics
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import NamedTuple

import track_bound
import track_optimum

from gimbalctl import Quaternion, default_config, load_config
from gimbalctl.config.rig import GimbalConfig
from gimbalctl.config.source import builtin_text
from gimbalctl.errors import UnreachableError
from gimbalctl.gimbal import Gimbal
from gimbalctl.mechanism.kinematics import GimbalModel, Joints
from gimbalctl.motion.passage import Passage as Way
from gimbalctl.motion.tracking import Setpoint, joint_target
from gimbalctl.motion.trajectory import JointState, track
from gimbalctl.orientation.quaternion import AXES, Vector
from gimbalctl.orientation.targets import JointAngles

R = math.radians
RATE = R(30.0)
SETPOINT_HZ = 20.0
LEAD_S = 0.5  # a passage's lead-in, before its errors count
HALF_ARC = R(25.0)  # a passage's counted arc on either side of the closest approach
JITTER = 0.2  # a setpoint interval's spread, as a fraction of it
FAR_FROM_LOCK = R(60.0)  # the lag's pan: the middle joint this far from its lock
FAR_MAX_S = 2.0  # the lag's pan: counted for at most this long
FLOOR_DEG = 0.02  # the least denominator of a ratio, degrees
GAP = 0.05  # optimum over bound beyond which the bound is the reference too
PROVED = 0.001  # an optimum this near the bound is the optimum: no more guesses tried
RECOVERED_DEG = 0.5
RECOVERY_SLACK_S = 0.3
QUICK = 12
VERSION = 2
HERE = Path(__file__).resolve().parent
CACHE = HERE / ".track_cache"
RIG_DIR = HERE / "track_rigs"
HEADS = (HERE.parent / "configs" / "pan-tilt-xl430.toml",
         HERE.parent / "configs" / "pan-tilt-sts3215.toml")
CODE = HERE.parent / "gimbalctl"
_names = itertools.count()

Path_ = Callable[[float], Quaternion]
Errors = list[float]


class Rig(NamedTuple):
    """A rig the bench runs on: its config, its model and the hash of its file's text."""

    name: str
    config: GimbalConfig
    model: GimbalModel
    digest: str

    @property
    def dt(self) -> float:
        """The sample grid's step: the loop's period."""
        return 1.0 / self.config.control.rate_hz


def _rig(name: str, config: GimbalConfig, text: str) -> Rig:
    """A rig from its loaded config and the text it was loaded from."""
    return Rig(name, config, GimbalModel.from_config(config),
               hashlib.sha256(text.encode()).hexdigest())


def rigs() -> list[Rig]:
    """The built-in rig, the bench-only rigs in bench/track_rigs/, the shipped heads."""
    return [_rig("built-in", default_config(), builtin_text()),
            *(_rig(path.stem, load_config(path), path.read_text())
              for path in (*sorted(RIG_DIR.glob("*.toml")), *HEADS))]


def lock_middle(model: GimbalModel) -> float:
    """The lock the rig's passages pass: of the middle joint's two singular angles, the one
    deeper inside its range (the first on a tie).  A head's tilt often stops at one of
    them (the STS3215 head's at -90°, the zenith) or short of the other."""
    lo, hi = model.joints[1].min_rad, model.joints[1].max_rad
    first, second = model.sequence.lock_middle
    return second if min(second - lo, hi - second) > min(first - lo, hi - first) else first


def error_at(model: GimbalModel, joints: Sequence[float], target: Quaternion) -> float:
    """The error (degrees) of the camera at ``joints`` (on a head the pointing error)."""
    return math.degrees(model.miss(joints, target))


class Case(NamedTuple):
    """A streamed target on a rig: its samples, feed-forward, when setpoints go out."""

    rig: Rig
    targets: tuple[Quaternion, ...]  # at k * dt, k = 0..n
    omega: Vector | None  # the target's angular velocity (base frame), if fed forward
    first: int  # the first counted sample
    sends: frozenset[int]  # the steps before which a setpoint goes out
    start: Joints

    @property
    def n(self) -> int:
        """The number of steps."""
        return len(self.targets) - 1

    def start_velocity(self) -> Joints:
        """The joint velocity of the target's own exact solution at the start."""
        nxt = self.rig.model.solve(self.targets[1], self.start)
        return tuple((b - a) / self.dt  # type: ignore[return-value]
                     for a, b in zip(self.start, nxt, strict=True))

    @property
    def dt(self) -> float:
        """The sample grid's step."""
        return self.rig.dt


Sends = Callable[[int, float], frozenset[int]]


def make_case(rig: Rig, path: Path_, omega: Vector | None, seconds: float, first: float,
              sends: Sends, start: Joints | None = None) -> Case:
    """The case of ``path`` over ``seconds``, counted from ``first`` s on (start: the
    nearest solution if not given)."""
    n = round(seconds / rig.dt)
    targets = tuple(path(k * rig.dt) for k in range(n + 1))
    return Case(rig, targets, omega, round(first / rig.dt) + 1, sends(n, rig.dt),
                rig.model.solve(targets[0]) if start is None else start)


def schedule(hz: float, jitter: float, seed: int) -> Sends:
    """The steps (of n, dt apart) before which a setpoint goes out: intervals of 1/hz, each
    spread by ±jitter of itself (seeded), each sent at the first step at or after its time."""
    def sends(n: int, dt: float) -> frozenset[int]:
        rng, out, t = random.Random(seed), set(), 0.0
        while t < n * dt:
            out.add(math.ceil(t / dt - 1e-9))
            t += (1.0 + rng.uniform(-jitter, jitter)) / hz
        return frozenset(k for k in out if k < n)
    return sends


def ours(case: Case) -> tuple[Errors, Errors]:
    """Commanded and measured errors (degrees) at every sample, the tracker on the simulator."""
    name = f"bench-track{next(_names)}"
    config = case.rig.config.with_port(f"sim://{name}?state=none&clock=manual")
    commanded, measured = [0.0], [0.0]
    model, dt = case.rig.model, case.dt
    with Gimbal.open(config) as gimbal:
        gimbal.goto(JointAngles(case.start[:model.driven]))
        gimbal.step(dt)  # onto the loop's own schedule: the sample grid starts here
        t0 = gimbal.clock.monotonic()
        for k in range(case.n):
            if k in case.sends:
                gimbal.follow(case.targets[k], case.omega, "base")
            # The one cycle due, to the next grid time (a follow's first reads take wire
            # time, and the clock's sums round: half a step short of it is safe on both).
            gimbal.step(t0 + (k + 0.5) * dt - gimbal.clock.monotonic())
            if abs(gimbal.clock.monotonic() - t0 - (k + 1) * dt) > 1e-6:
                raise RuntimeError("the stepped clock left the sample grid")
            target = case.targets[k + 1]
            commanded.append(error_at(model, gimbal.commanded.position, target))
            measured.append(error_at(model, gimbal.joints, target))
    return commanded, measured


def naive(case: Case) -> Errors:
    """Errors (degrees) at every sample tracking as_euler of the latest setpoint, clamped to
    the limits; with feed-forward, extrapolated at its rate to the next sample (a flip: at
    most full speed)."""
    model, dt = case.rig.model, case.dt
    seq = model.sequence.text

    def goal(k: int) -> Joints:
        a = case.targets[k].as_euler(seq)
        return tuple(min(max(v, j.min_rad), j.max_rad)  # type: ignore[return-value]
                     for v, j in zip(a, model.joints, strict=True))

    current, held = JointState(goal(0)), 0
    errors = [0.0]
    for k in range(1, case.n + 1):
        if k - 1 in case.sends:
            held = k - 1
        p = goal(held)
        v = (0.0, 0.0, 0.0) if case.omega is None else tuple(
            max(-j.max_speed, min(j.max_speed, (b - a) / dt))
            for a, b, j in zip(p, goal(held + 1), model.joints, strict=True))
        p_now = tuple(a + w * (k - held) * dt for a, w in zip(p, v, strict=True))
        current = track(model, current, p_now, v, dt)
        errors.append(error_at(model, current.position, case.targets[k]))
    return errors


def recovery(errors: Errors, closest: int, dt: float) -> float:
    """Seconds after the closest approach (sample ``closest``, ``dt`` apart) until the error
    stays within RECOVERED_DEG."""
    last_out = max((k for k in range(closest, len(errors)) if errors[k] > RECOVERED_DEG),
                   default=closest - 1)
    return math.inf if last_out == len(errors) - 1 else (last_out + 1 - closest) * dt


def _cached(kind: str, key: dict[str, object],
            compute: Callable[[], dict[str, float | str]]) -> dict[str, float | str]:
    """``compute()``, kept in CACHE under ``kind`` and a hash of VERSION and ``key``."""
    text = json.dumps({"version": VERSION, "kind": kind, **key}, sort_keys=True)
    file = CACHE / f"{kind}-{hashlib.sha256(text.encode()).hexdigest()[:32]}.json"
    if file.exists():
        value: dict[str, float | str] = json.loads(file.read_text())["value"]
        return value
    value = compute()
    CACHE.mkdir(exist_ok=True)
    file.write_text(json.dumps({"key": json.loads(text), "value": value}, indent=1) + "\n")
    return value


def _code_digest() -> str:
    """A hash of gimbalctl's code (what a measured lag depends on)."""
    digest = hashlib.sha256()
    for path in sorted(CODE.rglob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()


def solved(case: Case, closest: int) -> dict[str, float | str]:
    """The optimum (worst error, its recovery, the winning guess, solve time) and the bound,
    checked against each other: the optimum below the bound aborts the bench.  The guesses
    stop once one is within PROVED of the bound."""
    model = case.rig.model
    bound = track_bound.lower_bound(model, case.targets, case.first, case.start, case.dt)
    best = track_optimum.optimum(model, case.targets, case.first, case.start,
                                 case.start_velocity(), case.dt, enough=bound * (1 + PROVED))
    worst = best.worst(case.first)
    if worst < bound - 1e-4:
        sys.exit(f"PROPERTY VIOLATED on {case.rig.name}: the optimum {worst:.6f}° is below "
                 f"the proven lower bound {bound:.6f}°: the bound or the transcription is wrong")
    return {"optimum_deg": worst, "bound_deg": bound, "guess": best.guess,
            "solve_s": best.solve_s, "recovery_s": recovery(best.errors_deg, closest, case.dt)}


def scenarios(rig: Rig) -> list[tuple[str, Case]]:
    """The default mode's cases: 30°/s far from the lock, and passing 1° and 0.1° from it,
    from 75° before it (tilt 15°: the nadir on a three-axis rig, the zenith on a head,
    ``lock_middle``).  A head's passage runs from pan -90° over the top towards pan 90°,
    inside the STS3215 head's pan range (±175°)."""
    sends, first = schedule(SETPOINT_HZ, 0.0, 0), 1.0
    far_start = Quaternion.from_euler("ZYX", (0, 30, 0), degrees=True)
    out = [("30°/s far (pan at tilt 30°)", make_case(
        rig, lambda t: Quaternion.from_axis_angle((0, 0, 1), RATE * t) * far_start,
        (0.0, 0.0, RATE), 4.0, first, sends))]
    down = math.copysign(1.0, lock_middle(rig.model))  # -1: up, to the zenith
    side = Quaternion.from_axis_angle((0, 0, 1), R(-90.0 if rig.model.two_axis else 0.0))
    start = side * Quaternion.from_euler("ZYX", (0, 15 * down, 0), degrees=True)
    rate = down * RATE
    for d in (1.0, 0.1):
        axis = side.rotate((math.sin(R(d)), math.cos(R(d)), 0.0))

        def path(t: float, axis: Vector = axis) -> Quaternion:
            return Quaternion.from_axis_angle(axis, rate * t) * start

        out.append((f"30°/s passing {d:g}° from the lock",
                    make_case(rig, path, (rate * axis[0], rate * axis[1], rate * axis[2]),
                              3.4, first, sends)))
    return out


def run_scenarios() -> None:
    """The default mode's table, for the built-in rig and each head."""
    print(f"target turning 30°/s, streamed at {SETPOINT_HZ:g} Hz with feed-forward; worst "
          "orientation error (on a head, pointing error) after the first second, degrees")
    for rig in rigs():
        if rig.name == "built-in" or rig.model.two_axis:
            scenario_table(rig)


def scenario_table(rig: Rig) -> None:
    """The default mode's table for one rig."""
    print(f"{rig.name} ({rig.model.sequence.text}"
          f"{', a two-axis head' if rig.model.two_axis else ''}):")
    print(f"{'case':36} {'commanded':>10} {'measured':>9} {'optimum':>8} {'bound':>7} "
          f"{'naive':>7} {'meas/opt':>9}")
    for name, case in scenarios(rig):
        commanded, measured = (max(e[case.first:]) for e in ours(case))
        best = _cached("scenario", {"name": name, "rig": rig.digest},
                       functools.partial(solved, case, case.n))
        opt = float(best["optimum_deg"])
        ratio = f"{measured / opt:9.2f}" if opt >= FLOOR_DEG else f"{'-':>9}"
        print(f"{name:36} {commanded:10.3f} {measured:9.3f} {opt:8.3f} "
              f"{float(best['bound_deg']):7.3f} {max(naive(case)[case.first:]):7.2f} {ratio}")


class Passage(NamedTuple):
    """A target whose last-joint axis crosses the neighbourhood of the rig's lock."""

    miss_deg: float  # closest approach to the lock
    speed_dps: float
    heading_deg: float  # the direction of travel (the first joint that would follow it)
    roll_deg: float  # the camera's turn about its last-joint axis
    feed_forward: bool
    setpoint_hz: float
    other_branch: bool  # start on the branch the nearest solution does not pick, if within
    jitter_seed: int

    @property
    def seconds(self) -> float:
        """The lead-in and the counted arc."""
        return LEAD_S + 2 * HALF_ARC / R(self.speed_dps)

    def closest(self, dt: float) -> int:
        """The sample (``dt`` apart) of the closest approach."""
        return round((LEAD_S + HALF_ARC / R(self.speed_dps)) / dt)

    def path(self, model: GimbalModel) -> tuple[Path_, Vector]:
        """The target over time and its angular velocity, in the rig's own lock's frame.

        The camera at the lock (first joint at the heading, middle joint at its singular
        angle ``lock_middle``, last joint at the roll) is turned by the miss about the axis
        square to the first and middle joints' axes, then the target turns about the middle
        joint's axis (at the heading) from HALF_ARC plus the lead-in before to HALF_ARC
        after that."""
        seq = model.sequence
        f, m = AXES[seq.axes[0]], AXES[seq.axes[1]]
        turn = Quaternion.from_axis_angle(f, R(self.heading_deg))
        side = (m[1] * f[2] - m[2] * f[1], m[2] * f[0] - m[0] * f[2], m[0] * f[1] - m[1] * f[0])
        mid = turn * Quaternion.from_axis_angle(side, R(self.miss_deg)) * Quaternion(
            *seq.to_quaternion(0.0, lock_middle(model), R(self.roll_deg)))
        across = turn.rotate(m)
        omega = R(self.speed_dps)
        half = HALF_ARC + omega * LEAD_S

        def path(t: float) -> Quaternion:
            return Quaternion.from_axis_angle(across, omega * t - half) * mid
        return path, (omega * across[0], omega * across[1], omega * across[2])

    def case(self, rig: Rig) -> Case:
        """The passage on ``rig`` (UnreachableError where some sample is out of its reach)."""
        path, omega = self.path(rig.model)
        sends = schedule(self.setpoint_hz, JITTER, self.jitter_seed)
        ff = omega if self.feed_forward else None
        case = make_case(rig, path, ff, self.seconds, LEAD_S, sends)
        for q in case.targets:
            rig.model.solve(q)
        other = inside(rig.model, track_optimum.flip(rig.model, case.start, case.start))
        return case._replace(start=other) if self.other_branch and other else case

    def far(self, rig: Rig) -> Case:
        """A pan about the first joint's axis at this passage's speed and stream, the middle
        joint FAR_FROM_LOCK from its lock, symmetric about the first joint's zero."""
        seq = rig.model.sequence
        low, high = seq.lock_middle
        rest = Quaternion(*seq.to_quaternion(
            0.0, low + math.copysign(FAR_FROM_LOCK, high - low), 0.0))
        f, omega = AXES[seq.axes[0]], R(self.speed_dps)
        seconds = min(self.seconds, LEAD_S + FAR_MAX_S)

        def path(t: float) -> Quaternion:
            return Quaternion.from_axis_angle(f, omega * (t - seconds / 2)) * rest
        vector = (omega * f[0], omega * f[1], omega * f[2])
        return make_case(rig, path, vector if self.feed_forward else None, seconds, LEAD_S,
                         schedule(self.setpoint_hz, JITTER, self.jitter_seed))


def inside(model: GimbalModel, joints: Joints) -> Joints | None:
    """``joints`` with each angle at its 2π copy inside its limits nearest it; None if some
    joint has none."""
    out = []
    for a, joint in zip(joints, model.joints, strict=True):
        copies = [a + 2 * math.pi * k for k in track_bound.TURNS
                  if joint.min_rad <= a + 2 * math.pi * k <= joint.max_rad]
        if not copies:
            return None
        out.append(_nearest(copies, a))
    return out[0], out[1], out[2]


def _nearest(values: Sequence[float], a: float) -> float:
    """The value nearest ``a``."""
    return min(values, key=lambda c: abs(c - a))


def _draw(rng: random.Random) -> Passage:
    """One passage's parameters."""
    return Passage(math.exp(rng.uniform(math.log(0.05), math.log(10.0))),
                   rng.uniform(5.0, 90.0), rng.uniform(-180.0, 180.0),
                   rng.uniform(-180.0, 180.0), rng.random() < 0.5,
                   rng.choice((10.0, 20.0, 50.0)), rng.random() < 0.5, rng.getrandbits(32))


def family(n: int, seed: int, all_rigs: Sequence[Rig]) -> list[tuple[Rig, Passage, Case]]:
    """``n`` seeded passages, rig by rig in turn, each drawn again until its rig reaches
    every sample of it."""
    rng = random.Random(seed)
    out = []
    for i in range(n):
        rig = all_rigs[i % len(all_rigs)]
        while True:
            passage = _draw(rng)
            try:
                out.append((rig, passage, passage.case(rig)))
                break
            except UnreachableError:
                continue
    return out


class Result(NamedTuple):
    """One passage's figures (degrees, seconds)."""

    rig: str
    passage: Passage
    other: bool  # started on the branch the nearest solution does not pick
    past: bool  # started with the middle joint past its lock (tilt past 90°)
    commanded: float
    measured: float
    naive: float
    optimum: float
    bound: float
    lag: float
    recovery: float  # inf: not back within the passage
    optimum_recovery: float
    guess: str  # the initial guess the optimum came from
    solve_s: float

    @property
    def gap(self) -> float:
        """How far the optimum lies above the bound, relative to it."""
        return (self.optimum - self.bound) / max(self.optimum, FLOOR_DEG)

    def ratio(self, value: float, reference: float | None = None) -> float:
        """``value`` over the optimum (or ``reference``), the denominator floored."""
        return value / max(self.optimum if reference is None else reference, FLOOR_DEG)

    @property
    def commanded_ok(self) -> bool:
        """Commanded within 1.25 x optimum + 0.02°."""
        return self.commanded <= 1.25 * self.optimum + 0.02

    @property
    def measured_ok(self) -> bool:
        """Measured within 1.25 x optimum + the far-from-lock lag."""
        return self.measured <= 1.25 * self.optimum + self.lag

    @property
    def measured_never(self) -> bool:
        """Measured above 2 x optimum + the lag (never allowed)."""
        return self.measured > 2 * self.optimum + self.lag

    @property
    def naive_ok(self) -> bool:
        """Commanded no worse than naive decomposition's by more than 0.05°."""
        return self.commanded <= self.naive + 0.05

    @property
    def recovery_ok(self) -> bool | None:
        """Back within 0.5° measured by the optimum's own recovery + 0.3 s (None where the
        far-from-lock lag alone is 0.5° or more: no tracker gets back within it)."""
        if self.lag >= RECOVERED_DEG:
            return None
        return self.recovery <= self.optimum_recovery + RECOVERY_SLACK_S


TARGETS: list[tuple[str, Callable[[Result], bool | None]]] = [
    ("commanded <= 1.25 x optimum + 0.02°", lambda r: r.commanded_ok),
    ("measured <= 1.25 x optimum + far lag (>= 95 %)", lambda r: r.measured_ok),
    ("measured > 2 x optimum + far lag (none)", lambda r: r.measured_never),
    ("commanded <= naive's + 0.05°", lambda r: r.naive_ok),
    ("recovered <= optimum's + 0.3 s (where lag < 0.5°)", lambda r: r.recovery_ok),
]


def measure(rig: Rig, passage: Passage, case: Case, seed: int) -> Result:
    """Run the tracker and naive decomposition; the optimum and the lag from the cache."""
    key = {"seed": seed, "rig": rig.digest, "passage": passage._asdict()}
    best = _cached("optimum", key, lambda: solved(case, passage.closest(case.dt)))
    lag = _cached("lag", {**key, "code": _code_digest()},
                  lambda: {"lag_deg": max(ours(passage.far(rig))[1][case.first:])})
    commanded, measured = ours(case)
    q = case.targets[0]
    other = abs(case.start[1] - rig.model.solve(q)[1]) > 1e-6
    past = abs(_wrap(case.start[1] - rig.model.sequence.angles_of(q.w, q.x, q.y, q.z)[1])) > 1e-6
    return Result(rig.name, passage, other, past,
                  max(commanded[case.first:]), max(measured[case.first:]),
                  max(naive(case)[case.first:]), float(best["optimum_deg"]),
                  float(best["bound_deg"]), float(lag["lag_deg"]),
                  recovery(measured, passage.closest(case.dt), case.dt),
                  float(best["recovery_s"]), str(best["guess"]), float(best["solve_s"]))


def _wrap(angle: float) -> float:
    """``angle`` wrapped to [-π, π)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _quantile(values: Sequence[float], p: float) -> float:
    """The nearest-rank p-quantile."""
    ordered = sorted(values)
    return ordered[max(0, math.ceil(p * len(ordered)) - 1)]


def _spread(values: Sequence[float]) -> str:
    """Median, p90, p95 and max of ``values``."""
    return (f"median {statistics.median(values):6.2f}  p90 {_quantile(values, 0.9):6.2f}  "
            f"p95 {_quantile(values, 0.95):6.2f}  max {max(values):7.2f}")


def _count(results: Sequence[Result], test: Callable[[Result], bool | None]) -> str:
    """How many of ``results`` pass ``test``, of those it applies to (not None), and the
    percentage."""
    verdicts = [v for v in map(test, results) if v is not None]
    k = sum(verdicts)
    share = f"{100.0 * k / len(verdicts):.0f} %" if verdicts else "-"
    return f"{k} of {len(verdicts)} ({share})"


def summary(title: str, results: Sequence[Result]) -> None:
    """The distributions and the targets for one group of passages."""
    others, past = sum(r.other for r in results), sum(r.past for r in results)
    print(f"{title}: {len(results)} passages, starting on the branch the nearest solution "
          f"picks in {len(results) - others}, on the other in {others}; with the middle joint "
          f"past its lock in {past}")
    print(f"  measured / optimal   {_spread([r.ratio(r.measured) for r in results])}")
    print(f"  commanded / optimal  {_spread([r.ratio(r.commanded) for r in results])}")
    for label, test in TARGETS:
        print(f"  {label:48} {_count(results, test)}")
    gapped = [r for r in results if r.gap > GAP]
    print(f"  {'optimum more than 5 % above the bound':48} {len(gapped)}")
    if gapped:
        print(f"    there, measured / bound   "
              f"{_spread([r.ratio(r.measured, r.bound) for r in gapped])}")
        print(f"    there, commanded / bound  "
              f"{_spread([r.ratio(r.commanded, r.bound) for r in gapped])}")


def _row(r: Result) -> str:
    """One passage's line."""
    p = r.passage
    return (f"    {r.rig:20} miss {p.miss_deg:5.2f}° {p.speed_dps:4.0f}°/s heading "
            f"{p.heading_deg:6.1f}° roll {p.roll_deg:6.1f}° {'other' if r.other else 'near '} "
            f"ff {'y' if p.feed_forward else 'n'} {p.setpoint_hz:2.0f} Hz: commanded "
            f"{r.commanded:6.3f} measured {r.measured:6.3f} optimum {r.optimum:6.3f} bound "
            f"{r.bound:6.3f} lag {r.lag:5.3f} naive {r.naive:6.2f} recovery "
            f"{r.recovery:4.2f}/{r.optimum_recovery:4.2f} s")


def worst(results: Sequence[Result], n: int = 5) -> None:
    """The worst passages by commanded / optimal and by measured over its target."""
    print(f"the worst {n} by commanded / optimal:")
    for r in sorted(results, key=lambda r: -r.ratio(r.commanded))[:n]:
        print(_row(r) + f"  ({r.ratio(r.commanded):.2f}x)")
    print(f"the worst {n} by measured over 1.25 x optimum + lag:")
    for r in sorted(results, key=lambda r: r.optimum * 1.25 + r.lag - r.measured)[:n]:
        print(_row(r) + f"  ({r.measured - 1.25 * r.optimum - r.lag:+.3f}°)")


def tracking_cost(cases: Iterable[Case]) -> list[float]:
    """CPU seconds of each control cycle's tracking step (the way to pass the lock, the
    joint target and the trajectory step onto it, as the loop works them), replaying each
    case at the loop's rate: setpoints as the case streams them, the joints as commanded."""
    costs = []
    for case in cases:
        model, dt = case.rig.model, case.dt
        hold = math.radians(case.rig.config.control.singular_tolerance_deg)
        state, way, setpoint = JointState(case.start), Way(), None
        for k in range(case.n):
            t = k * dt
            if k in case.sends:
                setpoint = Setpoint.make(case.targets[k], case.omega, "base", t,
                                         1.0).after(setpoint)
            if setpoint is None:
                continue
            began = time.thread_time()
            how = way.way_at(model, setpoint, t, state.position, state.velocity, hold)
            try:
                goal, rate = joint_target(model, setpoint, t, state.position, hold, way=how)
            except UnreachableError:
                goal, rate = state.position, (0.0, 0.0, 0.0)
            state = track(model, state, goal, rate, dt)
            costs.append(time.thread_time() - began)
    return costs


def report_cost(cases: Sequence[Case]) -> None:
    """The tracking step's CPU per cycle beside the loops' periods (target: p99 <= 1 ms)."""
    costs = sorted(tracking_cost(cases))
    periods = " or ".join(f"{1e3 * dt:g}" for dt in sorted({case.dt for case in cases}))
    print(f"tracking step CPU per cycle over {len(costs)} cycles of {len(cases)} passages: "
          f"median {1e3 * _quantile(costs, 0.5):.3f} ms, p99 {1e3 * _quantile(costs, 0.99):.3f}"
          f" ms, max {1e3 * costs[-1]:.3f} ms, against the loop's {periods} ms period "
          "(target: p99 <= 1 ms)")


def run_family(n: int, seed: int) -> None:
    """Every passage measured, then the summaries per rig and overall."""
    began = time.perf_counter()
    all_rigs = rigs()
    results = []
    passages = family(n, seed, all_rigs)
    for i, (rig, passage, case) in enumerate(passages):
        results.append(measure(rig, passage, case, seed))
        if (i + 1) % 20 == 0:
            print(f"  {i + 1} of {n} passages, {time.perf_counter() - began:.0f} s",
                  file=sys.stderr, flush=True)
    print(f"{n} passages (seed {seed}), worst orientation error over each after its "
          f"{LEAD_S:g} s lead-in, degrees")
    heads = {rig.name for rig in all_rigs if rig.model.two_axis}
    for rig in all_rigs:
        summary(f"{rig.name} ({rig.model.sequence.text}"
                f"{', a two-axis head: pointing error' if rig.name in heads else ''})",
                [r for r in results if r.rig == rig.name])
    summary("three-axis rigs", [r for r in results if r.rig not in heads])
    summary("two-axis heads", [r for r in results if r.rig in heads])
    summary("all rigs", results)
    wins = collections.Counter(r.guess for r in results)
    print(f"optima: solve {_spread([r.solve_s for r in results])} s (up to 4 guesses, "
          "when not cached); won from " + ", ".join(f"{g} {k}" for g, k in wins.most_common()))
    worst(results)
    report_cost([case for _, _, case in passages])
    print(f"ran in {time.perf_counter() - began:.1f} s")


def main(argv: Iterable[str] | None = None) -> None:
    """Parse the command line and run the mode it asks for."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--family", type=int, nargs="?", const=240, default=0,
                        help="run a seeded family of this many passages (default 240)")
    parser.add_argument("--quick", action="store_true",
                        help=f"run the family's first {QUICK} passages")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(None if argv is None else list(argv))
    if args.family or args.quick:
        run_family(QUICK if args.quick else args.family, args.seed)
    else:
        run_scenarios()


if __name__ == "__main__":
    main()
