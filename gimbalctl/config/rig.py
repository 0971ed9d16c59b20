"""The gimbal configuration: TOML read with tomllib into frozen dataclasses.

Every problem is a ConfigError whose one-line message names the file, the key
(``axes[2].max_deg``) and what is wrong, so a user can fix the file without reading code.
Standard library only: the CLI imports this on every start.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields, replace

from gimbalctl.bounds import MAX_DURATION_S
from gimbalctl.config.builtin_data import builtin_data
from gimbalctl.config.models import ServoModel, WireProtocol, servo_model, wire_protocols
from gimbalctl.config.source import chosen_config_file, chosen_port, read_text
from gimbalctl.debuglog import DebugLog
from gimbalctl.errors import ConfigError
from gimbalctl.orientation.euler import OPTICAL_AXIS, pointing_problem

log = DebugLog(__name__)

AXIS_LETTERS = ("x", "y", "z")
ATTITUDE_WORDS = {"z": "pan", "y": "tilt", "x": "roll"}
"""What a turn about each base axis is called in camera attitude (and in jog)."""
PATHS = ("auto", "orientation", "joint")
BUILTIN_SOURCE = "<built-in>"
SANE_RANGES = {
    "max_speed_dps": (0.1, 1e4), "max_accel_dps2": (0.1, 1e6), "max_jerk_dps3": (0.1, 1e9),
    "tolerance_deg": (1e-3, 45.0), "move_timeout_s": (0.1, MAX_DURATION_S),
    "following_error_deg": (1e-2, 360.0), "singular_tolerance_deg": (1e-6, 10.0),
    "follow_timeout_s": (1e-2, 3600.0), "status_hz": (0.1, 1000.0),
    "stale_after_s": (1e-2, 10.0), "ease_s": (1e-2, 60.0),
}
"""(low, high) of each positive number a config holds: outside is a typo, not a rig."""


@dataclass(frozen=True, slots=True)
class BusConfig:
    """The serial bus: protocol, port (path, pyserial URL or sim://NAME) and timing."""

    protocol: WireProtocol
    port: str
    baudrate: int
    timeout_ms: int = 50
    retries: int = 2


@dataclass(frozen=True, slots=True)
class ServoRef:
    """Which servo drives an axis."""

    id: int
    model: str

    @property
    def servo_model(self) -> ServoModel:
        """The model's facts (units, ranges, control table)."""
        return servo_model(self.model)


@dataclass(frozen=True, slots=True)
class AxisConfig:
    """One joint, base to camera: its axis letter, servo, limits and zero, in degrees."""

    name: str
    axis: str
    servo: ServoRef
    min_deg: float
    max_deg: float
    zero_ticks: int
    direction: int
    max_speed_dps: float
    max_accel_dps2: float
    max_jerk_dps3: float | None = None  # None: acceleration-limited moves

    def ticks(self, angle_deg: float) -> float:
        """The servo position (unrounded ticks) at joint angle ``angle_deg``."""
        return self.zero_ticks + self.direction * angle_deg / self.servo.servo_model.deg_per_tick

    def angle_deg(self, ticks: float) -> float:
        """The joint angle at servo position ``ticks``; the inverse of ``ticks``."""
        return (ticks - self.zero_ticks) * self.direction * self.servo.servo_model.deg_per_tick

    @property
    def needs_multi_turn(self) -> bool:
        """True when the joint range leaves the servo's single-turn tick range.

        A range of exactly one turn (±180° about mid-range) ends one tick past the
        last, where the servo already is at the first: that still fits one turn.
        """
        model = self.servo.servo_model
        return not all(model.tick_min - 1 <= round(self.ticks(limit)) <= model.tick_max + 1
                       for limit in (self.min_deg, self.max_deg))


@dataclass(frozen=True, slots=True)
class ControlConfig:
    """Control-loop settings; every key is optional in the file."""

    rate_hz: float = 100.0
    tolerance_deg: float = 0.5
    path: str = "auto"
    move_timeout_s: float = 10.0
    following_error_deg: float = 15.0
    singular_tolerance_deg: float = 0.05
    follow_timeout_s: float = 1.0  # a streamed setpoint older than this lapses: hold

# The loop rates a serial bus can carry: a loop slower than 1 Hz cannot brake in time,
# and one sync write and one sync read a cycle take half a millisecond even at 1 Mbaud.
RATE_HZ_RANGE = (1.0, 2000.0)
CYCLE_BYTES = {3: 50, 2: 38}  # by servos: fewer bytes than any protocol's cycle for them


@dataclass(frozen=True, slots=True)
class AnalysisConfig:
    """The optional [analysis] table: the working region ``gimbalctl analyze`` checks.

    ``region`` is in camera attitude, e.g. ``"pan=any, tilt=-30..90, roll=-20..20"``
    (positive tilt looks down); empty means none given.
    """

    region: str = ""


@dataclass(frozen=True, slots=True)
class MavlinkConfig:
    """The optional [mavlink] table: how ``gimbalctl serve`` speaks Gimbal Protocol v2.

    ``connection`` is a pymavlink connection string (None: no MAVLink unless
    ``serve --mavlink`` gives one); ``home`` is where the gimbal stands (latitude
    and longitude in degrees, altitude in metres), for regions of interest.
    """

    connection: str | None = None
    system_id: int = 1
    component_id: int = 154
    status_hz: float = 10.0
    home: tuple[float, float, float] | None = None
    autopilot: tuple[int, int] | None = None  # None: (system_id, 1), MAV_COMP_ID_AUTOPILOT1
    mount_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def autopilot_ids(self) -> tuple[int, int]:
        """The system and component whose attitude is trusted: the autopilot's."""
        return self.autopilot or (self.system_id, 1)


STABILISE_AXES = ("roll", "pitch", "yaw")
AXIS_MODES = ("lock", "follow")


@dataclass(frozen=True, slots=True)
class StabiliseConfig:
    """The optional [stabilise] table: holding the camera in the earth frame from a feed
    of the base's attitude (``Gimbal.base``, the API's, MAVLink's autopilot state).

    Each axis is "lock" (held to the horizon, or for yaw to the earth's zero heading)
    or "follow" (turns with the base); all three "follow" is the FPV camera.  A feed
    older than ``stale_after_s`` is stale: the camera eases to the base-relative target
    over ``ease_s``, and back when the feed returns.
    """

    enabled: bool = True
    roll: str = "lock"
    pitch: str = "lock"
    yaw: str = "follow"
    stale_after_s: float = 0.2
    ease_s: float = 1.0

    def axes(self, *, rolls: bool = True) -> dict[str, str]:
        """Each of roll, pitch and yaw: "lock" or "follow", and roll "not available" on a
        rig that cannot roll the camera (a pan-tilt head holds the optical axis in the
        earth frame, the base's roll included, but cannot level the image about it)."""
        return {"roll": self.roll if rolls else "not available", "pitch": self.pitch,
                "yaw": self.yaw}


@dataclass(frozen=True, slots=True)
class GimbalConfig:
    """A whole gimbal.  ``source`` says where it came from and takes no part in equality."""

    name: str
    bus: BusConfig
    axes: tuple[AxisConfig, ...]
    control: ControlConfig
    source: str = field(default="<config>", compare=False)
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig)
    mavlink: MavlinkConfig = field(default_factory=MavlinkConfig)
    stabilise: StabiliseConfig = field(default_factory=StabiliseConfig)

    @property
    def sequence(self) -> str:
        """The intrinsic Euler sequence of the mechanism, base to camera (``"ZYX"``); a
        two-axis head's ends in the free roll about the optical axis (pan-tilt: ``"ZYX"``)."""
        letters = "".join(axis.axis for axis in self.axes)
        return (letters + (OPTICAL_AXIS if len(self.axes) == 2 else "")).upper()

    def attitude_names(self) -> dict[str, str]:
        """Every word that names a turn -> pan, tilt or roll: the attitude words themselves,
        ``yaw`` and ``pitch`` (pan and tilt, as the aircraft words), and the config's other
        axis names by their axis letter (an axis named ``heading`` about z is pan)."""
        words = {word: word for word in ATTITUDE_WORDS.values()}
        words.update({axis.name: ATTITUDE_WORDS[axis.axis] for axis in self.axes
                      if axis.name not in words})
        for alias, word in (("yaw", "pan"), ("pitch", "tilt")):
            words.setdefault(alias, word)
        return words

    def with_port(self, port: str) -> GimbalConfig:
        """This config on another port."""
        return replace(self, bus=replace(self.bus, port=port))

    def with_baud(self, baudrate: int | None) -> GimbalConfig:
        """This config with its bus at another baud (unchanged for None)."""
        return self if baudrate is None else replace(self, bus=replace(self.bus,
                                                                       baudrate=baudrate))


def _keys(cls: type, *, leave_out: str = "") -> tuple[str, ...]:
    """The TOML keys of a config dataclass: its field names."""
    return tuple(f.name for f in fields(cls) if f.name != leave_out)


def _default(cls: type, name: str) -> int:
    """The default of field ``name`` (slots hide it from the class attribute)."""
    value = next(f.default for f in fields(cls) if f.name == name)
    assert isinstance(value, int)
    return value


def _kind(value: object) -> str:
    """The TOML name of a value's type, for error messages."""
    names = {bool: "a boolean", int: "an integer", float: "a float", str: "a string",
             list: "an array", dict: "a table"}
    return names.get(type(value), "a date/time")


class _Table:
    """One TOML table being read; it knows its key path so every error can name the key."""

    def __init__(self, data: object, path: str, source: str, known: Iterable[str]) -> None:
        self.path = path
        self.source = source
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: {path}: must be a table, not {_kind(data)}")
        self.data: dict[str, object] = data
        known = tuple(known)
        for key in data:
            if key not in known:
                import difflib

                close = [k for k in known if k.lower() == key.lower()]
                close += difflib.get_close_matches(key.lower(), known, n=1, cutoff=0.6)
                hint = f"did you mean {close[0]!r}?" if close else f"known: {', '.join(known)}"
                raise self.error(key, f"unknown key ({hint})")

    def key(self, name: str) -> str:
        """The full key path of ``name`` in this table."""
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, message: str) -> ConfigError:
        """A ConfigError about key ``name`` of this table."""
        return ConfigError(f"{self.source}: {self.key(name)}: {message}")

    def get(self, name: str, default: object = None) -> object:
        """The raw value of ``name``; its default when absent, an error if it has none."""
        if name in self.data:
            return self.data[name]
        if default is None:
            raise self.error(name, "missing")
        return default

    def text(self, name: str, default: str | None = None) -> str:
        """A non-empty string."""
        value = self.get(name, default)
        if not isinstance(value, str):
            raise self.error(name, f"must be a string, not {_kind(value)}")
        if not value.strip():
            raise self.error(name, "must not be empty")
        return value

    def choice(self, name: str, choices: Iterable[str], default: str | None = None) -> str:
        """A string from ``choices``."""
        value = self.text(name, default)
        choices = tuple(choices)
        if value not in choices:
            raise self.error(name, f"{value!r} is not one of {', '.join(choices)}")
        return value

    def integer(self, name: str, default: int | None = None) -> int:
        """An integer (never a boolean)."""
        value = self.get(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"must be an integer, not {_kind(value)}")
        return value

    def number(self, name: str, default: float | None = None) -> float:
        """A finite number; integers are accepted, booleans never."""
        value = self.get(name, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"must be a number, not {_kind(value)}")
        if isinstance(value, int) and abs(value) > sys.float_info.max:  # TOML ints of any size
            raise self.error(name, "is too large a number")
        if not math.isfinite(value):
            raise self.error(name, f"must be finite, not {value}")
        return float(value)

    def positive(self, name: str, default: float | None = None) -> float:
        """A number greater than zero in its SANE_RANGES range."""
        value = self.number(name, default)
        if value <= 0:
            raise self.error(name, f"must be greater than 0, not {value:g}")
        low, high = SANE_RANGES[name]
        if not low <= value <= high:
            raise self.error(name, f"{value:g} is outside the sane range {low:g}..{high:g}")
        return value

    def table(self, name: str, known: Iterable[str], *, optional: bool = False) -> _Table:
        """The sub-table ``name``; empty when optional and absent."""
        return _Table(self.get(name, {} if optional else None), self.key(name), self.source,
                      known)


def _parse_bus(table: _Table) -> BusConfig:
    """The [bus] table."""
    protocol = table.choice("protocol", wire_protocols(table.text("protocol")))
    baudrate = table.integer("baudrate")
    if baudrate <= 0:
        raise table.error("baudrate", f"must be greater than 0, not {baudrate}")
    timeout_ms = table.integer("timeout_ms", _default(BusConfig, "timeout_ms"))
    if not 0 < timeout_ms <= 10_000:
        raise table.error("timeout_ms", f"must be 1..10000, not {timeout_ms}")
    retries = table.integer("retries", _default(BusConfig, "retries"))
    if not 0 <= retries <= 100:
        raise table.error("retries", f"must be 0..100, not {retries}")
    return BusConfig(protocol, table.text("port"), baudrate, timeout_ms, retries)


def _parse_servo(table: _Table, bus: BusConfig, bus_table: _Table) -> ServoRef:
    """An axis's servo: a known model that speaks the bus protocol at the bus baud rate."""
    name = table.text("model")
    try:
        model = servo_model(name)
    except ValueError as exc:
        raise table.error("model", str(exc)) from None
    if model.protocol != bus.protocol:
        raise table.error("model", f"{model.name} speaks {model.protocol}, but bus.protocol "
                                   f"is {bus.protocol}")
    if bus.baudrate not in model.bauds:
        supported = ", ".join(str(baud) for baud in sorted(model.bauds))
        raise bus_table.error("baudrate", f"{model.name} ({table.path}) does not support "
                                          f"{bus.baudrate} baud; it supports {supported}")
    servo_id = table.integer("id")
    id_max = model.registers["ID"].max
    if not 0 <= servo_id <= id_max:
        raise table.error("id", f"must be 0..{id_max} on {model.protocol}, not {servo_id}")
    return ServoRef(servo_id, model.name)


def _parse_axis(table: _Table, bus: BusConfig, bus_table: _Table) -> AxisConfig:
    """One [[axes]] table, with joint limits the servo can reach."""
    name = table.text("name")
    letter = table.choice("axis", AXIS_LETTERS)
    servo = _parse_servo(table.table("servo", _keys(ServoRef)), bus, bus_table)
    min_deg = table.number("min_deg")
    max_deg = table.number("max_deg")
    if min_deg >= max_deg:
        raise table.error("min_deg", f"must be less than max_deg ({min_deg:g} >= {max_deg:g})")
    model = servo.servo_model
    zero_ticks = table.integer("zero_ticks")
    if not model.tick_min <= zero_ticks <= model.tick_max:
        raise table.error("zero_ticks", f"{zero_ticks} is outside {model.name}'s tick range "
                                        f"{model.tick_min}..{model.tick_max}")
    direction = table.integer("direction")
    if direction not in (1, -1):
        raise table.error("direction", f"must be 1 or -1, not {direction}")
    jerk = table.positive("max_jerk_dps3") if "max_jerk_dps3" in table.data else None
    axis = AxisConfig(name, letter, servo, min_deg, max_deg, zero_ticks, direction,
                      table.positive("max_speed_dps"), table.positive("max_accel_dps2"), jerk)
    low, high = model.position_range
    mode = "extended-position" if model.multi_turn else "single-turn"
    for key, limit in (("min_deg", min_deg), ("max_deg", max_deg)):
        ticks = axis.ticks(limit)
        if not low - 1e-6 <= ticks <= high + 1e-6:
            shown = f"{ticks:.1f}" if abs(ticks) < 1e9 else f"{ticks:.6g}"  # (1e300: 300 digits)
            raise table.error(key, f"{limit:g}° is servo position {shown}, outside "
                                   f"{model.name}'s {mode} range {low}..{high}")
    return axis


def _parse_axes(top: _Table, bus: BusConfig, bus_table: _Table) -> tuple[AxisConfig, ...]:
    """Three axes (pan-tilt-roll) or two (a pan-tilt head that can point the optical
    axis), with distinct adjacent letters, servo ids and names."""
    items = top.get("axes")
    if not isinstance(items, list):
        raise top.error("axes", f"must be an array of tables ([[axes]]), not {_kind(items)}")
    if len(items) not in (2, 3):
        raise top.error("axes", f"needs 3 axes (pan-tilt-roll) or 2 (pan-tilt), base to "
                                f"camera; found {len(items)}")
    tables = [_Table(item, f"axes[{i}]", top.source, _keys(AxisConfig))
              for i, item in enumerate(items)]
    axes = tuple(_parse_axis(table, bus, bus_table) for table in tables)
    for i in range(1, len(axes)):
        if axes[i].axis == axes[i - 1].axis:
            raise tables[i].error("axis", f"{axes[i].axis!r} repeats the axis of "
                                          f"axes[{i - 1}]; adjacent axes must differ")
    if len(axes) == 2 and (problem := pointing_problem(axes[0].axis, axes[1].axis)):
        raise tables[1].error("axis", f"{axes[0].axis!r} then {axes[1].axis!r} cannot point "
                                      f"the camera: {problem}")
    for i, axis in enumerate(axes):
        for j in range(i):
            if axis.servo.id == axes[j].servo.id:
                raise tables[i].error("servo.id", f"servo id {axis.servo.id} already "
                                                  f"drives axes[{j}] ({axes[j].name})")
            if axis.name == axes[j].name:
                raise tables[i].error("name", f"{axis.name!r} already names axes[{j}]")
    return axes


def max_rate_hz(baudrate: int, servos: int = 3) -> float:
    """The fastest loop ``baudrate`` can carry: a cycle (a sync write of the ``servos``'
    goals, a sync read and their replies) is at least ``CYCLE_BYTES`` on the wire, 10
    bits a byte."""
    return min(RATE_HZ_RANGE[1], baudrate / (10 * CYCLE_BYTES[servos]))


def _parse_control(table: _Table, bus: BusConfig, servos: int) -> ControlConfig:
    """The optional [control] table; the loop rate within what the bus can carry."""
    default = ControlConfig()
    top = max_rate_hz(bus.baudrate, servos)
    rate = table.number("rate_hz", min(default.rate_hz, top))
    if not RATE_HZ_RANGE[0] <= rate <= top:
        raise table.error("rate_hz", f"must be {RATE_HZ_RANGE[0]:g} to {top:.0f} at "
                                     f"{bus.baudrate} baud, not {rate:g}")
    return ControlConfig(
        rate_hz=rate,
        tolerance_deg=table.positive("tolerance_deg", default.tolerance_deg),
        path=table.choice("path", PATHS, default.path),
        move_timeout_s=table.positive("move_timeout_s", default.move_timeout_s),
        following_error_deg=table.positive("following_error_deg", default.following_error_deg),
        singular_tolerance_deg=table.positive("singular_tolerance_deg",
                                              default.singular_tolerance_deg),
        follow_timeout_s=table.positive("follow_timeout_s", default.follow_timeout_s),
    )


def _parse_analysis(table: _Table, names: Mapping[str, str]) -> AnalysisConfig:
    """The optional [analysis] table; the region is checked here, where its key is known."""
    region = table.text("region") if "region" in table.data else ""
    if region:
        from gimbalctl.orientation.region import Region

        try:
            Region.parse(region, names)
        except ValueError as exc:
            raise table.error("region", str(exc)) from None
    return AnalysisConfig(region)


_HOME_BOUNDS = (90.0, 180.0, 1e5)  # latitude, longitude (degrees), altitude (m, ±100 km)


def _parse_mavlink(table: _Table) -> MavlinkConfig:
    """The optional [mavlink] table."""
    home = None
    if "home" in table.data:
        raw = table.data["home"]
        if not (isinstance(raw, list) and len(raw) == 3 and all(
                isinstance(v, int | float) and not isinstance(v, bool)
                and abs(v) <= sys.float_info.max for v in raw)):  # finite: no NaN, no 1e400
            raise table.error("home", "must be [latitude_deg, longitude_deg, altitude_m]")
        home = (float(raw[0]), float(raw[1]), float(raw[2]))
        for value, what, bound in zip(home, ("latitude", "longitude", "altitude"),
                                      _HOME_BOUNDS, strict=True):
            if abs(value) > bound:
                raise table.error("home", f"{what} {value:g} is outside ±{bound:g}"
                                          f"{'°' if what != 'altitude' else ' m'}")
    ids = {}
    for key in ("system_id", "component_id"):
        ids[key] = table.integer(key, _default(MavlinkConfig, key))
        if not 1 <= ids[key] <= 255:
            raise table.error(key, f"must be 1 to 255, not {ids[key]}")
    autopilot = None
    if "autopilot" in table.data:
        raw = table.data["autopilot"]
        if not (isinstance(raw, list) and len(raw) == 2 and all(
                isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 255
                for v in raw)):
            raise table.error("autopilot", "must be [system_id, component_id], each 1 to 255")
        autopilot = (int(raw[0]), int(raw[1]))
    mount = (0.0, 0.0, 0.0)
    if "mount_deg" in table.data:
        raw = table.data["mount_deg"]
        if not (isinstance(raw, list) and len(raw) == 3 and all(
                isinstance(v, int | float) and not isinstance(v, bool) and abs(v) <= 360.0
                for v in raw)):
            raise table.error("mount_deg", "must be [roll, pitch, yaw] in degrees, each "
                                           "within ±360")
        mount = (float(raw[0]), float(raw[1]), float(raw[2]))
    return MavlinkConfig(
        connection=table.text("connection") if "connection" in table.data else None,
        status_hz=table.positive("status_hz", MavlinkConfig().status_hz), home=home,
        autopilot=autopilot, mount_deg=mount, **ids)


def _parse_stabilise(table: _Table) -> StabiliseConfig:
    """The optional [stabilise] table."""
    default = StabiliseConfig()
    enabled = table.data.get("enabled", default.enabled)
    if not isinstance(enabled, bool):
        raise table.error("enabled", f"must be true or false, not {_kind(enabled)}")
    modes = {axis: table.choice(axis, AXIS_MODES, getattr(default, axis))
             for axis in STABILISE_AXES}
    return StabiliseConfig(enabled=enabled, **modes,
                           stale_after_s=table.positive("stale_after_s", default.stale_after_s),
                           ease_s=table.positive("ease_s", default.ease_s))


def parse_config(data: Mapping[str, object], source: str = "<config>") -> GimbalConfig:
    """Validate parsed TOML ``data`` into a GimbalConfig; ``source`` names it in errors."""
    top = _Table(dict(data), "", source, _keys(GimbalConfig, leave_out="source"))
    name = top.text("name")
    bus_table = top.table("bus", _keys(BusConfig))
    bus = _parse_bus(bus_table)
    axes = _parse_axes(top, bus, bus_table)
    control = _parse_control(top.table("control", _keys(ControlConfig), optional=True), bus,
                             len(axes))
    mavlink = _parse_mavlink(top.table("mavlink", _keys(MavlinkConfig), optional=True))
    stabilise = _parse_stabilise(top.table("stabilise", _keys(StabiliseConfig), optional=True))
    config = GimbalConfig(name, bus, axes, control, source, mavlink=mavlink,
                          stabilise=stabilise)
    analysis = _parse_analysis(top.table("analysis", _keys(AnalysisConfig), optional=True),
                               config.attitude_names())
    return replace(config, analysis=analysis)


def read_toml(path: str | os.PathLike[str], what: str = "config") -> dict[str, object]:
    """The TOML file at ``path`` (see read_text)."""
    text = read_text(path, what)
    import tomllib  # here: the built-in config needs no parser (builtin_data)

    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{os.fspath(path)}: TOML syntax error: {exc}") from None
    except ValueError:  # an integer of more digits than Python reads (4300)
        raise ConfigError(f"{os.fspath(path)}: a number has too many digits") from None


def load_config(path: str | os.PathLike[str]) -> GimbalConfig:
    """Read and validate the TOML config file at ``path``."""
    return parse_config(read_toml(path), os.fspath(path))


def default_config() -> GimbalConfig:
    """The built-in simulated gimbal (three XM430-W350 on sim://default)."""
    return parse_config(builtin_data(), BUILTIN_SOURCE)


def resolve_config(path: str | None = None, port: str | None = None,
                   environ: Mapping[str, str] | None = None) -> GimbalConfig:
    """The config to use: flag > environment (GIMBALCTL_CONFIG, GIMBALCTL_PORT) > the
    user's file ($XDG_CONFIG_HOME/gimbalctl/config.toml) > built-in default.  A port from a
    flag or the environment replaces bus.port.
    """
    env = os.environ if environ is None else environ
    config_path = chosen_config_file(path, env)
    config = load_config(config_path) if config_path else default_config()
    log.debug("config %s (%s)", config.source, config.name)
    port = chosen_port(port, env)
    if port:
        log.debug("port %s replaces bus.port %s", port, config.bus.port)
    return config.with_port(port) if port else config


def _toml_value(value: object) -> str:
    """``value`` as a TOML literal (strings, numbers and inline tables of dataclasses)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        # JSON string escapes are valid TOML basic-string escapes; DEL must be escaped too.
        import json

        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    items = (f"{name} = {_toml_value(getattr(value, name))}" for name in _keys(type(value)))
    return "{ " + ", ".join(items) + " }"


def _toml_table(header: str, value: object) -> list[str]:
    """A ``[header]`` line and one ``key = value`` line per field of ``value`` (None: left out)."""
    return [header, *(f"{name} = {_toml_value(getattr(value, name))}"
                      for name in _keys(type(value)) if getattr(value, name) is not None)]


def config_to_toml(config: GimbalConfig) -> str:
    """The TOML text of ``config``, without comments; parse_config reads it back equal."""
    lines = [f"name = {_toml_value(config.name)}", "", *_toml_table("[bus]", config.bus)]
    for axis in config.axes:
        lines += ["", *_toml_table("[[axes]]", axis)]
    lines += ["", *_toml_table("[control]", config.control)]
    if config.analysis != AnalysisConfig():
        lines += ["", *_toml_table("[analysis]", config.analysis)]
    if config.mavlink != MavlinkConfig():
        lines += ["", *_toml_table("[mavlink]", config.mavlink)]
    if config.stabilise != StabiliseConfig():
        lines += ["", *_toml_table("[stabilise]", config.stabilise)]
    return "\n".join(lines) + "\n"
