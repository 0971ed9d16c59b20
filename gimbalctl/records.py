"""The JSON records that the CLI's ``--json`` and serve's API share, and their reading back.

Degrees and plain types throughout, rounded for people and scripts alike.  Kept
light (no bus, no SDK): the CLI imports it at start-up.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

from gimbalctl.plain import degrees_by_name, rounded

if TYPE_CHECKING:
    from gimbalctl.control.timing import LoopStats
    from gimbalctl.gimbal import GimbalStatus
    from gimbalctl.mechanism.kinematics import GimbalModel, Joints
    from gimbalctl.motion.trajectory import Plan


PER_SERVO_COUNTING = ("total counts each packet on the bus once; per_servo counts every "
                      "packet that addressed the servo, so one sync read of three servos is "
                      "1 in the total and 1 for each of them")


def plan_record(names: tuple[str, ...], plan: Plan) -> dict[str, Any]:
    """A plan as data: path, duration, peak joint rates, final goal."""
    record = {"path": plan.mode, "duration_s": rounded(plan.duration),
              "peak_rates_dps": degrees_by_name(names, plan.peak_rates),
              "goal_deg": degrees_by_name(names, plan.final)}
    if len(names) == 2:  # a head: the roll its goal lacks (the free joint's angle)
        record["roll_residual_deg"] = residual_deg(plan.final[2])
    return record


def where_record(model: GimbalModel, joints: Joints) -> dict[str, Any]:
    """Where a move left the camera, as ``goto --json`` and the serve's answers say it:
    the orientation it has (a head's without the roll it cannot give), the driven joints,
    and on a head the roll residual."""
    where: dict[str, Any] = {
        "quaternion": [rounded(v, 9) for v in model.camera(joints).as_wxyz()],
        "joints_deg": degrees_by_name(model.names, joints)}
    if model.two_axis:
        where["roll_residual_deg"] = residual_deg(joints[2])
    return where


def residual_deg(free_roll: float) -> float:
    """A head's roll residual in degrees, within ±180, from its free joint's angle."""
    return rounded(math.degrees(math.remainder(free_roll, 2.0 * math.pi)))


def status_record(status: GimbalStatus) -> dict[str, Any]:
    """A status as data (what ``status --json`` prints and ``GET /api/status`` answers)."""
    names = tuple(status.joints)
    return {
        "name": status.name,
        "quaternion": [rounded(v, 9) for v in status.orientation.as_wxyz()],
        "euler_deg": [rounded(math.degrees(v)) for v in status.euler],
        "sequence": status.sequence,
        "joints_deg": degrees_by_name(names, tuple(status.joints.values())),
        "lock_distance_deg": rounded(math.degrees(status.lock_distance)),
        "pointing_deg": {"azimuth": rounded(math.degrees(status.pointing[0])),
                         "elevation": rounded(math.degrees(status.pointing[1]))},
        "roll_residual_deg": rounded(math.degrees(status.roll_residual)),
        "servos": [{**s._asdict(), "position_deg": rounded(math.degrees(s.position_rad)),
                    "velocity_dps": rounded(math.degrees(s.velocity_rad_s)),
                    "hardware_errors": list(s.hardware_errors)}
                   for s in status.servos],
        "loop": loop_record(status.loop),
        "bus": {"total": asdict(status.bus.total),
                "per_servo": {str(k): asdict(v) for k, v in status.bus.per_servo.items()},
                "counting": PER_SERVO_COUNTING},
        "recording": status.recording,
        "recording_error": status.recording_error,
        "stabilise": status.stabilise,
        "stabilise_axes": status.stabilise_axes,
        "earth": None if status.earth is None else {
            "quaternion": [rounded(v, 9) for v in status.earth.as_wxyz()],
            "euler_deg": [rounded(math.degrees(v))
                          for v in status.earth.as_euler(status.sequence)]},
    }


def status_from_record(record: dict[str, Any]) -> GimbalStatus:
    """The status a record describes (for printing a status that came over the API)."""
    from gimbalctl.bus.joints import ServoStatus
    from gimbalctl.bus.stats import BusStats, Counts
    from gimbalctl.gimbal import GimbalStatus
    from gimbalctl.orientation.quaternion import Quaternion

    servo_fields = set(ServoStatus._fields)
    servos = [ServoStatus(**{**{k: v for k, v in s.items() if k in servo_fields},
                             "hardware_errors": tuple(s["hardware_errors"])})
              for s in record["servos"]]
    bus = BusStats(Counts(**record["bus"]["total"]),
                   {int(k): Counts(**v) for k, v in record["bus"]["per_servo"].items()})
    euler = tuple(math.radians(v) for v in record["euler_deg"])
    return GimbalStatus(
        orientation=Quaternion(*record["quaternion"]).normalized(),
        euler=(euler[0], euler[1], euler[2]), sequence=record["sequence"],
        joints={k: math.radians(v) for k, v in record["joints_deg"].items()},
        lock_distance=math.radians(record["lock_distance_deg"]), servos=servos,
        pointing=(math.radians(record["pointing_deg"]["azimuth"]),
                  math.radians(record["pointing_deg"]["elevation"])),
        roll_residual=math.radians(record["roll_residual_deg"]),
        loop=_loop_stats(record["loop"]), bus=bus, name=record.get("name", ""),
        recording=record.get("recording"), recording_error=record.get("recording_error"),
        stabilise=record.get("stabilise", "off"),
        stabilise_axes=record.get("stabilise_axes", {}),
        earth=None if record.get("earth") is None
        else Quaternion(*record["earth"]["quaternion"]).normalized())


_PERIODS = ("p50", "p99", "max")


def loop_record(loop: LoopStats) -> dict[str, Any]:
    """The control loop's regularity: the periods between cycles in ms, null until the loop
    has run two cycles (a one-shot command runs none)."""
    timed = loop.cycles > 1
    return {"cycles": loop.cycles, "rate_hz": loop.rate_hz,
            **{f"period_{k}_ms": rounded(getattr(loop, k) * 1e3, 3) if timed else None
               for k in _PERIODS},
            "overruns": loop.overruns}


def _loop_stats(record: dict[str, Any]) -> LoopStats:
    from gimbalctl.control.timing import LoopStats

    p50, p99, longest = ((record[f"period_{k}_ms"] or 0.0) / 1e3 for k in _PERIODS)
    return LoopStats(record["cycles"], record["rate_hz"], p50, p99, longest, record["overruns"])
