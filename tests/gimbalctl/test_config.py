"""Config loading: every error names its file and key; round trips; precedence; examples."""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import tomllib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalctl.config.rig import (
    SANE_RANGES,
    AxisConfig,
    BusConfig,
    ControlConfig,
    GimbalConfig,
    ServoRef,
    config_to_toml,
    default_config,
    load_config,
    parse_config,
    resolve_config,
)
from gimbalctl.errors import ConfigError

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
SIM = CONFIGS / "sim-xm430-w350.toml"
AX12A = CONFIGS / "ax12a-protocol1.toml"
STS = CONFIGS / "sts3215-so100.toml"
DELETE = object()


def _data(path: Path = SIM) -> dict[str, object]:
    with open(path, "rb") as file:
        return tomllib.load(file)


def _edit(data: dict[str, object], key: str, value: object) -> dict[str, object]:
    """A deep copy of ``data`` with ``key`` (``axes[1].servo.id``) set, or deleted."""
    data = copy.deepcopy(data)
    parts = [int(p) if p.isdigit() else p for p in re.findall(r"[^.\[\]]+", key)]
    node: object = data
    for part in parts[:-1]:
        node = node[part]  # type: ignore[index]
    if value is DELETE:
        del node[parts[-1]]  # type: ignore[attr-defined]
    else:
        node[parts[-1]] = value  # type: ignore[index]
    return data


def _error(data: dict[str, object], source: str = "rig.toml") -> str:
    with pytest.raises(ConfigError) as info:
        parse_config(data, source)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{source}: ")
    assert isinstance(info.value, ValueError)
    return message


@pytest.mark.parametrize(("key", "value", "expected"), [
    ("name", DELETE, "rig.toml: name: missing"),
    ("name", "  ", "name: must not be empty"),
    ("bus", DELETE, "bus: missing"),
    ("bus", "sim://default", "bus: must be a table, not a string"),
    ("bus.port", DELETE, "bus.port: missing"),
    ("bus.port", 7, "bus.port: must be a string, not an integer"),
    ("bus.protocol", "dynamixel3", "bus.protocol: 'dynamixel3' is not one of dynamixel2, "
                                   "dynamixel1, feetech-sts, feetech-scs"),
    ("bus.baudrate", True, "bus.baudrate: must be an integer, not a boolean"),
    ("bus.baudrate", 1e6, "bus.baudrate: must be an integer, not a float"),
    ("bus.baudrate", 12345, "bus.baudrate: XM430-W350 (axes[0].servo) does not support 12345"),
    ("bus.timeout_ms", 0, "bus.timeout_ms: must be 1..10000"),
    ("bus.retries", -1, "bus.retries: must be 0..100"),
    ("bus.retries", 10**6, "bus.retries: must be 0..100"),
    ("bus.prot", "dynamixel2", "bus.prot: unknown key (did you mean 'port'?)"),
    ("buss", {}, "buss: unknown key (did you mean 'bus'?)"),
    ("colour", "red", "colour: unknown key (known: name, bus, axes, control, analysis, mavlink, "
     "stabilise)"),
    ("axes", {}, "axes: must be an array of tables ([[axes]]), not a table"),
    ("axes[1]", 3, "axes[1]: must be a table, not an integer"),
    ("axes[1].max_deg", DELETE, "axes[1].max_deg: missing"),
    ("axes[2].max_deg", "90", "axes[2].max_deg: must be a number, not a string"),
    ("axes[0].min_deg", True, "axes[0].min_deg: must be a number, not a boolean"),
    ("axes[0].min_deg", float("nan"), "axes[0].min_deg: must be finite, not nan"),
    ("axes[0].max_deg", float("inf"), "axes[0].max_deg: must be finite, not inf"),
    ("axes[1].min_deg", 130.0, "axes[1].min_deg: must be less than max_deg (130 >= 120)"),
    ("axes[1].min_deg", 120.0, "axes[1].min_deg: must be less than max_deg (120 >= 120)"),
    ("axes[0].max_sped_dps", 1.0,
     "axes[0].max_sped_dps: unknown key (did you mean 'max_speed_dps'?)"),
    ("axes[0].axis", "w", "axes[0].axis: 'w' is not one of x, y, z"),
    ("axes[0].axis", "Z", "axes[0].axis: 'Z' is not one of x, y, z"),
    ("axes[1].axis", "z", "axes[1].axis: 'z' repeats the axis of axes[0]"),
    ("axes[2].axis", "y", "axes[2].axis: 'y' repeats the axis of axes[1]"),
    ("axes[2].servo.id", 1, "axes[2].servo.id: servo id 1 already drives axes[0] (pan)"),
    ("axes[0].servo.id", 253, "axes[0].servo.id: must be 0..252 on dynamixel2, not 253"),
    ("axes[0].servo.id", "1", "axes[0].servo.id: must be an integer, not a string"),
    ("axes[0].servo", 1, "axes[0].servo: must be a table, not an integer"),
    ("axes[0].servo.ID", 1, "axes[0].servo.ID: unknown key (did you mean 'id'?)"),
    ("axes[1].name", "pan", "axes[1].name: 'pan' already names axes[0]"),
    ("axes[0].direction", 2, "axes[0].direction: must be 1 or -1, not 2"),
    ("axes[0].direction", 0, "axes[0].direction: must be 1 or -1, not 0"),
    ("axes[0].direction", 1.0, "axes[0].direction: must be an integer, not a float"),
    ("axes[0].max_speed_dps", 0, "axes[0].max_speed_dps: must be greater than 0, not 0"),
    ("axes[2].max_accel_dps2", -5.0, "axes[2].max_accel_dps2: must be greater than 0, not -5"),
    ("axes[0].max_speed_dps", 5e-324, "axes[0].max_speed_dps: 4.94066e-324 is outside the sane"),
    ("axes[1].max_speed_dps", 1e300, "axes[1].max_speed_dps: 1e+300 is outside the sane"),
    ("axes[0].servo.model", "XM430-W999", "axes[0].servo.model: unknown servo model "
                                          "'XM430-W999'; known models: XL430-W250, XM430-W350"),
    ("axes[1].servo.model", "STS3215", "axes[1].servo.model: STS3215 speaks feetech-sts, "
                                       "but bus.protocol is dynamixel2"),
    ("axes[0].zero_ticks", 5000, "axes[0].zero_ticks: 5000 is outside XM430-W350's tick "
                                 "range 0..4095"),
    ("axes[0].zero_ticks", -1, "axes[0].zero_ticks: -1 is outside"),
    ("axes[0].max_deg", 1e6, "axes[0].max_deg: 1e+06° is servo position 11379825.8, outside "
                             "XM430-W350's extended-position range -1048575..1048575"),
    ("control.path", "curvy", "control.path: 'curvy' is not one of auto, orientation, joint"),
    ("control.rate_hz", 0, "control.rate_hz: must be 1 to 2000 at 1000000 baud, not 0"),
    ("control.rate_hz", 0.001, "control.rate_hz: must be 1 to 2000 at 1000000 baud, not 0.001"),
    ("control.rate_hz", 1e-300, "control.rate_hz: must be 1 to 2000 at 1000000 baud, not 1e-300"),
    ("control.rate_hz", 1e6, "control.rate_hz: must be 1 to 2000 at 1000000 baud, not 1e+06"),
    ("control.follow_timeout_s", 0, "control.follow_timeout_s: must be greater than 0"),
    ("axes[1].max_jerk_dps3", -1.0, "axes[1].max_jerk_dps3: must be greater than 0, not -1"),
    ("axes[1].max_jerk_dps3", math.inf, "axes[1].max_jerk_dps3: must be finite, not inf"),
    ("control.rate", 50.0, "control.rate: unknown key (did you mean 'rate_hz'?)"),
    ("control", [], "control: must be a table, not an array"),
])
def test_errors_name_the_key(key: str, value: object, expected: str) -> None:
    assert expected in _error(_edit(_data(), key, value))


def test_three_axes_or_two() -> None:
    data = _data()
    axes = data["axes"]
    assert isinstance(axes, list)
    for count in (1, 4):
        edited = _edit(data, "axes", (axes * 2)[:count])
        assert (f"axes: needs 3 axes (pan-tilt-roll) or 2 (pan-tilt), base to camera; "
                f"found {count}") in _error(edited)
    head = parse_config(_edit(data, "axes", axes[:2]))  # pan z, tilt y: a pan-tilt head
    assert [a.name for a in head.axes] == ["pan", "tilt"] and head.sequence == "ZYX"


def test_two_axis_pairs_that_cannot_point_are_refused() -> None:
    """The camera joint about the optical axis (x) only rolls the image; two joints about
    one axis only sweep a circle.  Pan-tilt (z, y), tilt-pan (y, z) and the x-first pairs
    (which can point anywhere, the keyhole straight ahead) are accepted."""
    data = _data()
    axes = data["axes"]
    assert isinstance(axes, list)

    def head(first: str, second: str) -> dict[str, object]:
        edited = _edit(data, "axes", axes[:2])
        edited = _edit(edited, "axes[0].axis", first)
        return _edit(edited, "axes[1].axis", second)

    for first in "yz":
        assert "axes[1].axis: " + repr(first) + " then 'x' cannot point the camera: the " \
            "camera joint turns about the optical axis (x)" in _error(head(first, "x"))
    assert "repeats the axis" in _error(head("z", "z"))
    for first, second in (("z", "y"), ("y", "z"), ("x", "y"), ("x", "z")):
        assert parse_config(head(first, second)).sequence == f"{first}{second}x".upper()


def test_single_turn_servo_limits() -> None:
    """AX-12A spans 300° (0..1023) and STS3215 one turn (0..4095), with no extended mode."""
    message = _error(_edit(_data(AX12A), "axes[0].max_deg", 200.0))
    assert ("axes[0].max_deg: 200° is servo position 1194.7, outside AX-12A's single-turn "
            "range 0..1023") in message
    # Centred at 512, -150° is tick 0 but +150° would be tick 1024, one past the last.
    assert parse_config(_edit(_data(AX12A), "axes[0].min_deg", -150.0)).axes[0].min_deg == -150
    assert "axes[0].max_deg: 150° is servo position 1024.0" in _error(
        _edit(_data(AX12A), "axes[0].max_deg", 150.0))
    assert "axes[2].max_deg: 180° is servo position 4096.0" in _error(
        _edit(_data(STS), "axes[2].max_deg", 180.0))
    # A reversed servo maps the joint's upper limit to the low end of its ticks.
    reversed_roll = _edit(_edit(_data(STS), "axes[2].direction", -1), "axes[2].min_deg", -180.0)
    assert "axes[2].min_deg: -180° is servo position 4096.0, outside" in _error(reversed_roll)
    # A huge limit is named in a line a person reads, not a 300-digit tick count.
    huge = _error(_edit(_data(), "axes[0].min_deg", -1e300))
    assert "axes[0].min_deg: -1e+300° is servo position -1.13778e+301, outside" in huge
    assert len(huge) < 160


def test_multi_turn_servo_allows_wide_ranges() -> None:
    data = _edit(_edit(_data(), "axes[0].min_deg", -720), "axes[0].max_deg", 720)
    pan = parse_config(data).axes[0]
    assert (pan.min_deg, pan.max_deg) == (-720.0, 720.0)
    assert isinstance(pan.min_deg, float)
    assert pan.needs_multi_turn
    assert not parse_config(data).axes[1].needs_multi_turn


def test_protocol_specific_id_range() -> None:
    config = parse_config(_edit(_data(AX12A), "axes[0].servo.id", 253))
    assert config.axes[0].servo == ServoRef(253, "AX-12A")


def test_non_adjacent_repeat_is_a_proper_euler_sequence() -> None:
    config = parse_config(_edit(_data(), "axes[2].axis", "z"))
    assert config.sequence == "ZYZ"


def test_control_is_optional_and_defaults() -> None:
    config = parse_config(_edit(_data(), "control", DELETE))
    assert config.control == ControlConfig()
    partial = parse_config(_edit(_edit(_data(), "control", DELETE), "control", {"rate_hz": 50}))
    assert partial.control == dataclasses.replace(ControlConfig(), rate_hz=50.0)


def test_bus_defaults() -> None:
    data = _edit(_edit(_data(), "bus.timeout_ms", DELETE), "bus.retries", DELETE)
    assert parse_config(data).bus == BusConfig("dynamixel2", "sim://default", 1_000_000, 50, 2)


def test_file_errors(tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(missing))}: cannot read config: "
                                          r"No such file"):
        load_config(missing)
    with pytest.raises(ConfigError, match=r"cannot read config"):
        load_config(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[bus\nport = 1\n')
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(bad))}: TOML syntax error: .*line 2"):
        load_config(bad)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b'name = "\xff"\n')
    with pytest.raises(ConfigError, match=r"binary\.toml: not UTF-8 text"):
        load_config(binary)


def test_non_finite_number_in_a_file(tmp_path: Path) -> None:
    text = SIM.read_text().replace("max_deg = 120.0", "max_deg = inf")
    path = tmp_path / "inf.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"inf.toml: axes\[1\].max_deg: must be finite"):
        load_config(path)


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.toml")), ids=lambda p: p.name)
def test_every_example_config_loads_and_round_trips(path: Path) -> None:
    config = load_config(path)
    assert config.source == str(path)
    assert len(config.axes) == (2 if path.name.startswith("pan-tilt-") else 3)
    assert path.read_text().count("#") >= 10, "examples are commented for users"
    assert parse_config(tomllib.loads(config_to_toml(config))) == config


def test_examples_cover_each_protocol() -> None:
    protocols = {load_config(path).bus.protocol for path in CONFIGS.glob("*.toml")}
    assert {"dynamixel2", "dynamixel1", "feetech-sts"} <= protocols


def test_builtin_equals_the_sim_example() -> None:
    builtin = default_config()
    example = load_config(SIM)
    assert builtin == example
    assert builtin.source == "<built-in>" and example.source == str(SIM)
    assert builtin.bus.port == "sim://default" and builtin.bus.baudrate == 1_000_000
    assert builtin.sequence == "ZYX"
    assert [a.name for a in builtin.axes] == ["pan", "tilt", "roll"]
    assert all(a.max_speed_dps <= a.servo.servo_model.max_speed_dps for a in builtin.axes)


def test_yaw_roll_pitch_sequence() -> None:
    assert load_config(CONFIGS / "yaw-roll-pitch.toml").sequence == "ZXY"


def test_ticks_and_angles() -> None:
    ax = load_config(AX12A).axes[0]
    assert ax.ticks(0.0) == 512 and ax.ticks(150.0) == pytest.approx(1024.0)
    xm = dataclasses.replace(default_config().axes[1], direction=-1)
    assert xm.ticks(90.0) == pytest.approx(1024.0)
    assert xm.angle_deg(1024.0) == pytest.approx(90.0)


def test_configs_are_frozen() -> None:
    config = default_config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.name = "other"  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.axes[0].min_deg = 0.0  # type: ignore[misc]


def test_with_port_replaces_only_the_port() -> None:
    config = default_config()
    moved = config.with_port("/dev/ttyUSB1")
    assert moved.bus.port == "/dev/ttyUSB1"
    assert moved == dataclasses.replace(config, bus=dataclasses.replace(config.bus,
                                                                        port="/dev/ttyUSB1"))
    assert moved != config


def test_precedence() -> None:
    sts = load_config(STS)
    assert resolve_config(environ={}) == default_config()
    assert resolve_config(environ={"GIMBALCTL_CONFIG": "", "GIMBALCTL_PORT": ""}) == \
        default_config()
    assert resolve_config(environ={"GIMBALCTL_CONFIG": str(STS)}) == sts
    # A flag beats the environment.
    assert resolve_config(str(AX12A), environ={"GIMBALCTL_CONFIG": str(STS)}) == \
        load_config(AX12A)
    # The port: flag > environment > file.
    env = {"GIMBALCTL_CONFIG": str(STS), "GIMBALCTL_PORT": "socket://127.0.0.1:9000"}
    assert resolve_config(environ=env) == sts.with_port("socket://127.0.0.1:9000")
    assert resolve_config(port="loop://", environ=env) == sts.with_port("loop://")
    assert resolve_config(port="sim://other", environ={}) == default_config().with_port(
        "sim://other")
    with pytest.raises(ConfigError, match=r"^missing\.toml: cannot read config"):
        resolve_config(environ={"GIMBALCTL_CONFIG": "missing.toml"})


SEQUENCES = ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx",
             "xyx", "xzx", "yxy", "yzy", "zxz", "zyz")
finite = st.floats(allow_nan=False, allow_infinity=False)


def sane(key: str) -> st.SearchStrategy[float]:
    low, high = SANE_RANGES[key]
    return st.floats(min_value=low, max_value=high, allow_nan=False)


names = st.text(min_size=1, max_size=20).filter(lambda s: bool(s.strip()))


@st.composite
def gimbal_configs(draw: st.DrawFn) -> GimbalConfig:
    """Valid configs on XM430-W350 (multi-turn), with arbitrary text and numbers."""
    sequence = draw(st.sampled_from(SEQUENCES))
    axis_names = draw(st.lists(names, min_size=3, max_size=3, unique=True))
    ids = draw(st.lists(st.integers(0, 252), min_size=3, max_size=3, unique=True))
    axes = tuple(
        AxisConfig(axis_names[i], sequence[i], ServoRef(ids[i], "XM430-W350"),
                   draw(st.floats(-90_000, -1e-3)), draw(st.floats(1e-3, 90_000)),
                   draw(st.integers(0, 4095)), draw(st.sampled_from([1, -1])),
                   draw(sane("max_speed_dps")), draw(sane("max_accel_dps2")),
                   draw(st.none() | sane("max_jerk_dps3")))
        for i in range(3))
    bus = BusConfig("dynamixel2", draw(names), draw(st.sampled_from([57600, 1_000_000])),
                    draw(st.integers(1, 10_000)), draw(st.integers(0, 10)))
    control = ControlConfig(draw(st.floats(1.0, 100.0)), draw(sane("tolerance_deg")),
                            draw(st.sampled_from(["auto", "orientation", "joint"])),
                            draw(sane("move_timeout_s")), draw(sane("following_error_deg")),
                            draw(sane("singular_tolerance_deg")),
                            draw(sane("follow_timeout_s")))
    return GimbalConfig(draw(names), bus, axes, control)


@settings(max_examples=200, deadline=None)
@given(gimbal_configs())
def test_round_trip(config: GimbalConfig) -> None:
    assert parse_config(tomllib.loads(config_to_toml(config))) == config


@given(sane("move_timeout_s"))
def test_numbers_round_trip_exactly(value: float) -> None:
    config = default_config()
    control = dataclasses.replace(config.control, move_timeout_s=value)
    config = dataclasses.replace(config, control=control)
    assert parse_config(tomllib.loads(config_to_toml(config))).control.move_timeout_s == \
        control.move_timeout_s


def test_the_loop_rate_is_bounded_by_what_the_bus_carries() -> None:
    slow = _edit(_edit(_data(), "bus.baudrate", 57600), "control.rate_hz", 200.0)
    assert "control.rate_hz: must be 1 to 115 at 57600 baud, not 200" in _error(slow)
    unset = _edit(_edit(_data(), "bus.baudrate", 57600), "control", DELETE)
    assert parse_config(unset).control.rate_hz == 100.0


def test_analysis_region_is_optional_and_checked() -> None:
    assert parse_config(_data()).analysis.region == "pan=any, tilt=-30..90, roll=-20..20"
    bare = _edit(_data(), "analysis", DELETE)
    assert parse_config(bare).analysis.region == ""
    assert "analysis.region: region part 'tilt=up'" in _error(
        _edit(_data(), "analysis.region", "pan=any, tilt=up"))
    assert "analysis.region: must not be empty" in _error(_edit(_data(), "analysis.region", ""))
