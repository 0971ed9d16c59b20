"""MAVLink's frames and gimbalctl's, converted once, here at the MAVLink edge.

MAVLink speaks the vehicle frame FRD (x forward, y right, z down) and the
earth frame NED, with pitch up and yaw right positive; gimbalctl speaks the
base frame FLU of ROS REP-103 (x forward, y left, z up).  Relabelling FRD as
FLU is the half turn about x, C = diag(1, -1, -1), so a rotation R becomes
C R C: the quaternion (w, x, y, z) becomes (w, x, -y, -z), and an angular
velocity (x, y, z) becomes (x, -y, -z).  MAVLink pitch -30° (looking down) is
tilt +30°; yaw +20° (right) is pan -20°.

The same relabelling turns NED into gimbalctl's earth frame (x north, y west, z up),
so the autopilot's attitude (NED <- FRD) becomes the base's (earth <- FLU) as it is,
turned by the mount (the base in the vehicle's body frame).  MAVLink's vehicle frame
is the earth frame turned about the vertical to the vehicle's heading: roll and pitch
are horizon-referenced.  With a fresh attitude feed the serve stabilises, and a
setpoint in it is a target in the stabiliser's frame (yaw following the heading, or
locked to north for earth-frame yaw); without one the base is taken as level: the
vehicle frame is the base, and earth-frame yaw (YAW_IN_EARTH_FRAME, or the legacy
YAW_LOCK without YAW_IN_VEHICLE_FRAME) is turned into it with the heading the
autopilot last reported (north until then).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from gimbalctl.config.rig import AxisConfig
from gimbalctl.motion.tracking import Vector, turning
from gimbalctl.orientation.quaternion import Quaternion

RETRACT, NEUTRAL, ROLL_LOCK, PITCH_LOCK, YAW_LOCK = 1, 2, 4, 8, 16
YAW_IN_VEHICLE_FRAME, YAW_IN_EARTH_FRAME = 32, 64
EARTH_RADIUS_M = 6_371_000.0
_DOWN = (0.0, 0.0, 1.0)
_UP = (0.0, 0.0, 1.0)  # (in gimbalctl's frames: about it is a turn to the left)
ESTIMATOR_ATTITUDE = 1  # ESTIMATOR_STATUS_FLAGS: the attitude estimate is good
_RATE_STEP_S = 0.01  # the step over which the camera's turning is taken from the joints'


def relabel(q: Quaternion) -> Quaternion:
    """FRD <-> FLU: the same rotation written in the other frame (its own inverse)."""
    return Quaternion(q.w, q.x, -q.y, -q.z)


def rates_to_base(x: float, y: float, z: float) -> tuple[float, float, float]:
    """A MAVLink angular velocity (roll right, pitch up, yaw right) about the base's axes."""
    return x, -y, -z


def yaw_in_earth_frame(flags: int) -> bool:
    """Whether a setpoint's yaw is relative to north (else to the vehicle's heading)."""
    if flags & YAW_IN_EARTH_FRAME:
        return True
    return bool(flags & YAW_LOCK) and not flags & YAW_IN_VEHICLE_FRAME


def heading_of(vehicle: Quaternion) -> float:
    """The vehicle's heading (rad, clockwise from north) from its attitude (NED <- FRD)."""
    return vehicle.as_euler("ZYX")[0]


def setpoint(values: Sequence[float]) -> Quaternion | None:
    """A MAVLink quaternion field as an orientation; None when it means nothing (any NaN,
    or zero)."""
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        return None
    if math.fsum(v * v for v in values) < 1e-12:
        return None
    return Quaternion(*values).normalized()


def to_base(q: Quaternion, *, earth: bool, heading: float) -> Quaternion:
    """A MAVLink attitude setpoint (vehicle frame, or earth frame with ``earth``) as a
    camera orientation in the base frame."""
    if earth:
        q = Quaternion.from_axis_angle(_DOWN, -heading) * q
    return relabel(q)


def to_mavlink(q: Quaternion) -> Quaternion:
    """A camera orientation in the base frame as MAVLink's vehicle-frame attitude."""
    return relabel(q)


def mount(roll_pitch_yaw_deg: Sequence[float]) -> Quaternion:
    """The base in the vehicle's body frame, from the config's ``mount_deg`` (REP-103)."""
    roll, pitch, yaw = (math.radians(v) for v in roll_pitch_yaw_deg)
    return Quaternion.from_euler("ZYX", (yaw, pitch, roll))


def base_of(vehicle: Quaternion, mounted: Quaternion) -> Quaternion:
    """The base's attitude in gimbalctl's earth frame from the vehicle's (NED <- FRD)."""
    return (relabel(vehicle) * mounted).normalized()


def in_vehicle_frame(camera: Quaternion, base: Quaternion | None) -> Quaternion:
    """The camera's attitude (in the base) in MAVLink's vehicle frame: the earth frame
    turned to the base's heading; without the base's attitude, the base's frame."""
    if base is None:
        return to_mavlink(camera)
    level = Quaternion.from_axis_angle(_UP, heading_of(relabel(base)))  # back from the heading
    return to_mavlink(level * base * camera)


def camera_rates(before: Quaternion, after: Quaternion, base: Quaternion | None,
                 base_rate: Vector) -> tuple[Vector, float]:
    """The camera's angular velocity in MAVLink's vehicle frame (FRD axes, rad/s) from
    its orientation in the base ``before`` and _RATE_STEP_S later, and the heading's
    rate (NED, rad/s: delta_yaw_velocity; NaN without the base's attitude)."""
    spin = turning(before, after, _RATE_STEP_S)
    if base is None:
        return rates_to_base(*spin), math.nan
    x, y, z = base.rotate(spin)
    bx, by, bz = base_rate
    level = Quaternion.from_axis_angle(_UP, heading_of(relabel(base)))
    return rates_to_base(*level.rotate((x + bx, y + by, z))), -bz


def step_ahead(joints: Sequence[float], velocity: Sequence[float]) -> tuple[float, float,
                                                                             float]:
    """The joints _RATE_STEP_S on at ``velocity`` (for ``camera_rates``)."""
    a, b, c = (j + v * _RATE_STEP_S for j, v in zip(joints, velocity, strict=True))
    return a, b, c


def pitch_yaw(pitch: float, yaw: float) -> Quaternion:
    """The vehicle-frame attitude of ``pitch`` (up) then ``yaw`` (right), roll level (rad)."""
    return Quaternion.from_euler("ZYX", (yaw, pitch, 0.0))


def pitch_yaw_rates(pitch_rate: float, yaw_rate: float, yaw: float) -> tuple[float, float,
                                                                                float]:
    """The angular velocity (vehicle frame) of pitch and yaw changing at these rates (rad/s)
    from ``yaw``: the yaw about the vertical, the pitch about the camera's level horizontal
    axis, which the yaw has turned away from the vehicle's y."""
    return -pitch_rate * math.sin(yaw), pitch_rate * math.cos(yaw), yaw_rate


def pitch_yaw_of(q: Quaternion) -> tuple[float, float]:
    """(pitch, yaw) of a vehicle-frame attitude (rad)."""
    yaw, pitch, _ = q.as_euler("ZYX")
    return pitch, yaw


def limits(axes: Sequence[AxisConfig]) -> dict[str, float]:
    """Each MAVLink axis's range (rad; NaN where the mechanism has no such joint, and
    on a pan-tilt head a roll range of 0: it points the optical axis, never rolls).

    A joint about the base's y or z axis turns against MAVLink's pitch or yaw, so
    its range is mirrored."""
    out = {f"{name}_{end}": math.nan for name in ("roll", "pitch", "yaw")
           for end in ("min", "max")}
    for axis in axes:
        name, sign = {"x": ("roll", 1), "y": ("pitch", -1), "z": ("yaw", -1)}[axis.axis]
        lo, hi = sorted((sign * math.radians(axis.min_deg), sign * math.radians(axis.max_deg)))
        out[f"{name}_min"], out[f"{name}_max"] = lo, hi
    if len(axes) == 2:  # (whatever its joints: the roll about the optical axis is free)
        out["roll_min"] = out["roll_max"] = 0.0
    return out


def roi_direction(home: tuple[float, float, float], target: tuple[float, float, float],
                  heading: float) -> tuple[float, float, float]:
    """The base-frame direction from ``home`` to ``target`` (latitude °, longitude °,
    altitude m), flat earth (good to a few kilometres)."""
    lat0, lon0, alt0 = home
    lat, lon, alt = target
    north = math.radians(lat - lat0) * EARTH_RADIUS_M
    east = math.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    down = alt0 - alt
    c, s = math.cos(heading), math.sin(heading)
    forward, right = c * north + s * east, -s * north + c * east
    return forward, -right, -down
