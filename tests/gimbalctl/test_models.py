"""The driver's servo-model table, pinned against datasheet values and the installed SDKs."""

from __future__ import annotations

from importlib import resources
from itertools import pairwise

import pytest
import scservo_sdk
from hypothesis import given
from hypothesis import strategies as st

from gimbalctl.config.models import (
    MAX_SERVO_ID,
    PROTOCOLS,
    SERVO_MODELS,
    Register,
    ServoModel,
    servo_model,
)

X_SERIES_FILES = {"XL430-W250": "xl430_w250", "XM430-W350": "xm430_w350",
                  "XL330-M288": "xl330_m288_fw52"}


def _sdk_table(stem: str) -> str:
    """A control-table file shipped in dynamixel_easy_sdk (part of the dynamixel-sdk wheel)."""
    folder = resources.files("dynamixel_easy_sdk").joinpath("control_table")
    return folder.joinpath(f"{stem}.model").read_text(encoding="utf-8")


def _sdk_section(text: str, section: str) -> list[list[str]]:
    """The tab-separated rows of one ``[section]`` of an SDK .model file, header dropped."""
    rows: list[list[str]] = []
    inside = False
    for line in text.splitlines():
        if line.startswith("["):
            inside = line == f"[{section}]"
        elif inside and line.strip():
            rows.append(line.split("\t"))
    return rows[1:]


def _our_name(sdk_name: str) -> str:
    return sdk_name.replace("Secondary(Shadow) ID", "Secondary ID").replace(" ", "_")


# Model numbers: e-Manual pages (X-series, AX-12A) and LeRobot's Feetech table.
@pytest.mark.parametrize(("name", "number"), [
    ("XM430-W350", 1020), ("XL430-W250", 1060), ("XL330-M288", 1200), ("AX-12A", 12),
    ("STS3215", 777), ("SCS0009", 1284)])
def test_model_numbers(name: str, number: int) -> None:
    assert servo_model(name).model_number == number


@pytest.mark.parametrize("name", list(X_SERIES_FILES))
def test_x_series_model_number_matches_sdk_list(name: str) -> None:
    rows = _sdk_section("[x]\n" + _sdk_table("dynamixel"), "x")
    numbers = {stem.removesuffix(".model"): int(number) for number, stem in rows}
    assert numbers[X_SERIES_FILES[name].removesuffix("_fw52")] == servo_model(name).model_number


@pytest.mark.parametrize(("name", "goal", "present"), [
    ("XL430-W250", (116, 4), (132, 4)), ("XM430-W350", (116, 4), (132, 4)),
    ("XL330-M288", (116, 4), (132, 4)), ("AX-12A", (30, 2), (36, 2)),
    ("STS3215", (42, 2), (56, 2)), ("SCS0009", (42, 2), (56, 2))])
def test_position_registers(name: str, goal: tuple[int, int], present: tuple[int, int]) -> None:
    model = servo_model(name)
    assert (model.register("Goal_Position").address, model.register("Goal_Position").size) == goal
    assert (model.register("Present_Position").address,
            model.register("Present_Position").size) == present
    assert model.register("Present_Position").access == "R"


@pytest.mark.parametrize("name", list(X_SERIES_FILES))
def test_x_series_table_matches_sdk_model_file(name: str) -> None:
    """Every item of the SDK's machine-readable table sits at our address with our size."""
    registers = servo_model(name).registers
    rows = _sdk_section(_sdk_table(X_SERIES_FILES[name]), "control table")
    # The "Indirect ... Write/Read" rows are the SDK's own aliases, not control-table items.
    items = [(int(addr), int(size), _our_name(item)) for addr, size, item in rows
             if not item.endswith(("Write", "Read"))]
    assert len(items) > 50
    for address, size, item in items:
        assert (registers[item].address, registers[item].size) == (address, size), item


@pytest.mark.parametrize("name", list(X_SERIES_FILES))
def test_x_series_position_range_matches_sdk_type_info(name: str) -> None:
    info = dict(_sdk_section(_sdk_table(X_SERIES_FILES[name]), "type info"))
    model = servo_model(name)
    assert model.tick_min == int(info["value_of_min_radian_position"])
    assert model.tick_max == int(info["value_of_max_radian_position"])
    assert model.ticks_per_rev == 4096


@pytest.mark.parametrize("model", list(SERVO_MODELS.values()), ids=list(SERVO_MODELS))
def test_registers_do_not_overlap_and_respect_bounds(model: ServoModel) -> None:
    registers = sorted(model.registers.items(), key=lambda item: item[1].address)
    for (name, reg), (next_name, following) in pairwise(registers):
        assert reg.address + reg.size <= following.address, (name, next_name)
    for name, reg in registers:
        assert reg.min <= reg.max, name
        assert reg.encode(reg.min) >= 0 and reg.encode(reg.max) < 1 << (8 * reg.size), name
    baud = model.register("Baud_Rate")
    assert all(baud.min <= value <= baud.max for value in model.bauds.values())
    assert len(set(model.bauds.values())) == len(model.bauds)


@pytest.mark.parametrize("model", list(SERVO_MODELS.values()), ids=list(SERVO_MODELS))
def test_eeprom_area_and_common_names(model: ServoModel) -> None:
    assert model.protocol in PROTOCOLS
    registers = model.registers
    # The RAM area starts at Torque Enable on every model; EEPROM items lie below it
    # (the Feetech factory block at 80..86 is EEPROM too).
    ram_start = registers["Torque_Enable"].address
    for name, reg in registers.items():
        if reg.address < ram_start:
            assert reg.eeprom, name
    for name in ("Model_Number", "Firmware_Version", "ID", "Baud_Rate", "Return_Delay_Time",
                 "Min_Position_Limit", "Max_Position_Limit", "Torque_Enable",
                 "Status_Return_Level", "Goal_Position", "Moving", "Present_Position",
                 "Present_Velocity", "Present_Input_Voltage", "Present_Temperature"):
        assert name in registers, name


def test_x_series_differences() -> None:
    xl430, xm430, xl330 = (servo_model(n) for n in ("XL430-W250", "XM430-W350", "XL330-M288"))
    assert "Present_Load" in xl430.registers and "Present_Current" not in xl430.registers
    assert xm430.register("Present_Current").address == 126
    assert xm430.register("Current_Limit").max == 1193
    assert xl330.register("Current_Limit").max == 1750
    assert 4_500_000 in xm430.bauds and 4_500_000 not in xl330.bauds
    assert xm430.bauds[57600] == 1 and xl330.bauds[4_000_000] == 6
    assert xl330.register("Indirect_Data_1").address == 208
    assert xm430.register("Indirect_Data_29").address == 634
    assert xm430.register("Shutdown").address == 63
    assert xm430.register("Hardware_Error_Status").address == 70
    assert all(m.multi_turn for m in (xl430, xm430, xl330))


def test_ax12a_units_and_bauds() -> None:
    ax = servo_model("AX-12A")
    assert ax.protocol == "dynamixel1"
    assert ax.ticks_per_rev == pytest.approx(1228.8)
    assert (ax.tick_max - ax.tick_min + 1) * ax.deg_per_tick == pytest.approx(300.0)
    assert not ax.multi_turn and ax.position_range == (0, 1023)
    for baud, value in ax.bauds.items():
        assert 2_000_000 / (value + 1) == pytest.approx(baud, rel=0.03)
    assert ax.bauds[1_000_000] == 1


def test_feetech_facts() -> None:
    sts, scs = servo_model("STS3215"), servo_model("SCS0009")
    assert (sts.protocol, scs.protocol) == ("feetech-sts", "feetech-scs")
    assert (sts.byteorder, scs.byteorder) == ("little", "big")
    assert sts.register("Lock").address == 55 and scs.register("Lock").address == 48
    assert sts.register("Homing_Offset").encoding == "sign-magnitude:11"
    assert sts.register("Goal_Speed").address == 46 and sts.register("Goal_Time").address == 44
    assert sts.register("Acceleration").address == 41 and sts.register("Status").address == 65
    assert sts.bauds[1_000_000] == 0 and sts.bauds[57600] == 6
    assert scs.ticks_per_rev == pytest.approx(1228.8)


def test_no_load_speeds_from_datasheets() -> None:
    assert servo_model("XM430-W350").max_speed_dps == pytest.approx(276.0)  # 46 rpm @ 12 V
    assert servo_model("XL430-W250").max_speed_dps == pytest.approx(342.0)  # 57 rpm @ 11.1 V
    assert servo_model("AX-12A").max_speed_dps == pytest.approx(354.0)  # 59 rpm @ 12 V


def test_unknown_model_and_register_are_named() -> None:
    with pytest.raises(ValueError, match=r"'XM430-W999'.*XM430-W350.*STS3215"):
        servo_model("XM430-W999")
    with pytest.raises(ValueError, match=r"AX-12A has no register 'Goal_Current'"):
        servo_model("AX-12A").register("Goal_Current")


@given(st.integers(min_value=-(2**15 - 1), max_value=2**15 - 1), st.sampled_from([10, 11, 15]))
def test_sign_magnitude_matches_scservo_sdk(value: int, bit: int) -> None:
    reg = Register(0, 2, "RW", False, f"sign-magnitude:{bit}", -(2**bit - 1), 2**bit - 1)
    if abs(value) >= 2**bit:
        with pytest.raises(ValueError):
            reg.encode(value)
        return
    raw = reg.encode(value)
    assert raw == scservo_sdk.SCS_TOSCS(value, bit) & 0xFFFF
    assert reg.decode(raw) == scservo_sdk.SCS_TOHOST(raw, bit) == value


@given(st.integers(min_value=-(2**31), max_value=2**31 - 1))
def test_twos_complement_round_trip(value: int) -> None:
    reg = servo_model("XM430-W350").register("Present_Position")
    raw = reg.encode(value)
    assert raw == int.from_bytes(value.to_bytes(4, "little", signed=True), "little")
    assert reg.decode(raw) == value


def test_encode_refuses_values_outside_the_register_range() -> None:
    reg = servo_model("XM430-W350").register("Goal_Position")
    assert reg.encode(-1) == 0xFFFFFFFF
    with pytest.raises(ValueError, match="outside"):
        reg.encode(1_048_576)


# Units from the e-Manual X-series and AX-12A pages and FTServo_Python sms_sts.py:
# (model, register, unit asked, one raw step in that unit).
UNITS = [
    ("XM430-W350", "Present_Velocity", "°/s", 0.229 * 6),  # 0.229 rpm
    ("XM430-W350", "Present_Velocity", "rpm", 0.229),
    ("XM430-W350", "Profile_Acceleration", "°/s²", 214.577 * 360 / 3600),  # 214.577 rev/min²
    ("XM430-W350", "Present_Current", "mA", 2.69),
    ("XL330-M288", "Goal_Current", "mA", 1.0),
    ("XL430-W250", "Goal_Position", "°", 360 / 4096),
    ("AX-12A", "Moving_Speed", "°/s", 0.111 * 6),  # 0.111 rpm
    ("AX-12A", "Goal_Position", "°", 300 / 1024),
    ("AX-12A", "Present_Load", "%", 100 / 1023),  # 0..1023 is 0..100 %
    ("XL430-W250", "Present_Load", "%", 0.1),
    ("STS3215", "Goal_Speed", "°/s", 360 / 4096),  # steps per second
    ("STS3215", "Acceleration", "°/s²", 100 * 360 / 4096),  # 100 steps/s²
    ("SCS0009", "Present_Velocity", "°/s", 300 / 1024),
    ("SCS0009", "Return_Delay_Time", "µs", 2.0),
]


@pytest.mark.parametrize(("name", "register", "unit", "step"), UNITS)
def test_registers_carry_their_units(name: str, register: str, unit: str, step: float) -> None:
    assert servo_model(name).register(register).per(unit) == pytest.approx(step, rel=1e-12)


def test_a_register_without_the_unit_says_so() -> None:
    xm430 = servo_model("XM430-W350")
    with pytest.raises(ValueError, match=r"has no value in mA \(its unit: rpm\)"):
        xm430.register("Present_Velocity").per("mA")
    with pytest.raises(ValueError, match=r"has no value in ° \(its unit: none\)"):
        xm430.register("Torque_Enable").per("°")
    assert "Present_Current" not in servo_model("XL430-W250").registers


@pytest.mark.parametrize(("name", "top"), [("XM430-W350", 252), ("XL330-M288", 252),
                                           ("AX-12A", 253), ("STS3215", 253),
                                           ("SCS0009", 253)])
def test_servo_ids_per_family(name: str, top: int) -> None:
    # e-Manual: Protocol 2.0 IDs 0..252 (253 is reserved, 254 broadcast); AX-12A and
    # Feetech 0..253 (254 broadcast).
    assert servo_model(name).ids == range(top + 1)
    assert MAX_SERVO_ID == 253
