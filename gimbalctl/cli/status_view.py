"""The status for people: the lines ``gimbalctl status`` prints, from a status record.

One view for every way a status arrives (read from the bus, or a serve's ``GET
/api/status``): the record is what ``status --json`` prints.  Only math, so the lean
status through a serve (``cli.lean``) can print it without the gimbal's classes.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

TYPE_CHECKING = False  # (no typing import: see cli.lean)
if TYPE_CHECKING:
    from typing import Any

# A joint this close to its Euler angle (a 2π copy of it) is on the canonical branch.
_SAME_DEG = math.degrees(1e-4)


def status_lines(record: dict[str, Any]) -> list[str]:
    """The status record ``record`` (see ``records.status_record``) as text lines."""
    joints = record["joints_deg"]
    euler = record["euler_deg"]
    # The joints are Euler angles of the sequence too, on one of its two branches (and any
    # 2π copy): name theirs where it is not the canonical one printed.
    head = len(joints) == 2  # a pan-tilt head: its Euler angles end in a roll of 0
    off_branch = any(abs(math.remainder(j - e, 360.0)) > _SAME_DEG
                     for j, e in zip(joints.values(), euler[:len(joints)], strict=True))
    branch = f" (joints' branch {_degrees(joints.values())})" if off_branch else ""
    quaternion = ", ".join(f"{v:.5f}" for v in record["quaternion"])
    middle = list(joints)[1]
    pointing = record["pointing_deg"]
    lines = [
        f"orientation  q = [{quaternion}]  {record['sequence']} = ({_degrees(euler)})°{branch}",
        f"pointing     azimuth {pointing['azimuth']:.2f}°  elevation "
        f"{pointing['elevation']:.2f}°" + (f"  (roll residual {record['roll_residual_deg']:.2f}°"
                                           ": the head cannot roll)" if head else ""),
        "joints       " + "  ".join(f"{n} {v:.2f}°" for n, v in joints.items()),
        (f"keyhole      {record['lock_distance_deg']:.1f}° away (how far {middle} is from "
         "where the pan is undefined)") if head else
        (f"gimbal lock  {record['lock_distance_deg']:.1f}° away "
         f"(how far {middle} is from its singular angle)"),
        f"{'servo':>5} {'axis':<6} {'model':<11} {'temp':>6} {'volt':>6} {'load':>6} "
        f"{'torque':>6}  errors",
    ]
    lines += [f"{s['servo_id']:>5} {s['axis']:<6} {s['model']:<11} {s['temperature_c']:>4.0f}°C "
              f"{s['voltage_v']:>5.1f}V {s['load_pct']:>5.1f}% "
              f"{'on' if s['torque_on'] else 'off':>6}  {', '.join(s['hardware_errors']) or '-'}"
              for s in record["servos"]]
    earth = record.get("earth")
    axes = record.get("stabilise_axes") or {}
    held = ", ".join(f"{axis} {mode}" for axis, mode in axes.items())
    if earth is not None:
        lines.insert(1, f"earth frame  q = [{', '.join(f'{v:.5f}' for v in earth['quaternion'])}]"
                        f"  {record['sequence']} = ({_degrees(earth['euler_deg'])})°"
                        f"  (stabilising: {record['stabilise']}; {held})")
    elif record.get("stabilise") not in (None, "off", "waiting"):
        lines.insert(1, f"stabilising  {record['stabilise']} (no fresh attitude of the base)")
    if record.get("recording"):
        lines.append(f"recording    {record['recording']}")
    if record.get("recording_error"):
        lines.append(f"recording    {record['recording_error']}")
    return lines


def _degrees(values: Iterable[float]) -> str:
    return ", ".join(f"{v:.2f}" for v in values)
