"""Control tables and physical data of the simulated servo models, one table per model.

Every table names its source page.  Item names are the e-Manual's (or the vendor's)
names with underscores.  Values marked *unconfirmed* in a comment have no primary source
and are plausible settings of the simulation, not facts about the hardware.

A model's table is built the first time the model is asked for (``model_by_name``): a bus
holds one or two models, and building all six would take longer than opening it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from typing import TYPE_CHECKING, Literal, NamedTuple

from firmware_sim.protocols import dynamixel1, feetech, from_sign_magnitude, to_sign_magnitude

Protocol = Literal["dynamixel2", "dynamixel1", "feetech-sts", "feetech-scs"]
Encoding = Literal["unsigned", "twos", "sign_magnitude"]


class Fault(IntEnum):
    """Why the firmware refused an instruction; values are the Protocol 2.0 error numbers."""

    OK = 0x00
    RESULT_FAIL = 0x01
    INSTRUCTION = 0x02
    CRC = 0x03
    DATA_RANGE = 0x04
    DATA_LENGTH = 0x05
    DATA_LIMIT = 0x06
    ACCESS = 0x07


class Item(NamedTuple):
    """One control-table item and how its bytes encode a value.

    A named tuple, as ``FamilyRules``: a table holds hundreds, and a dataclass takes longer
    to define and to make, on every start of a simulated bus.
    """

    name: str
    address: int
    size: int
    access: Literal["R", "RW"]
    eeprom: bool
    default: int
    minimum: int
    maximum: int
    encoding: Encoding = "unsigned"
    sign_bit: int = 0  # for sign_magnitude

    def to_raw(self, value: int) -> int:
        """The unsigned field value that stores ``value``."""
        if self.encoding == "sign_magnitude":
            return to_sign_magnitude(value, self.sign_bit)
        return value & ((1 << (8 * self.size)) - 1)

    def from_raw(self, raw: int) -> int:
        """The value an unsigned field ``raw`` stores."""
        if self.encoding == "sign_magnitude":
            return from_sign_magnitude(raw, self.sign_bit)
        if self.encoding == "twos" and raw & (1 << (8 * self.size - 1)):
            return raw - (1 << (8 * self.size))
        return raw


class FamilyRules(NamedTuple):
    """Firmware rules shared by a protocol family, as data (names, masks, error bits)."""

    status_return_level: str  # the item that says which requests get a status reply
    srl_read_min: int  # lowest level at which reads are answered
    srl_all_min: int  # lowest level at which every instruction is answered
    # "torque": EEPROM writes refused while torque is on (X series);
    # "lock": refused while Lock = 1, and Lock stays 1 until power-off (AX series);
    # "unsaved": they apply, but survive power-off only if made while Lock = 0 (Feetech).
    eeprom_lock: Literal["torque", "lock", "unsaved"]
    lock_item: str | None  # Lock register (AX, Feetech)
    hardware_error_item: str | None  # register that latches hardware error bits
    shutdown_item: str  # mask of hardware errors that drop torque
    hardware_bits: Mapping[str, int]  # error kind -> bit
    fault_bits: Mapping[Fault, int]  # instruction fault -> error byte (P1 style) bits
    alert_bit: int  # set in every status while a hardware error is latched (0: none)
    offset_sign: int  # present = actual + sign * Homing_Offset


DYNAMIXEL2_RULES = FamilyRules(
    status_return_level="Status_Return_Level",
    srl_read_min=1,
    srl_all_min=2,
    eeprom_lock="torque",
    lock_item=None,
    hardware_error_item="Hardware_Error_Status",
    shutdown_item="Shutdown",
    # e-Manual X series "Shutdown (63)"/"Hardware Error Status (70)".
    hardware_bits={"voltage": 0x01, "overheating": 0x04, "encoder": 0x08, "shock": 0x10,
                   "overload": 0x20},
    fault_bits={},  # Protocol 2.0 sends the Fault number itself
    alert_bit=0x80,
    offset_sign=+1,
)

DYNAMIXEL1_RULES = FamilyRules(
    status_return_level="Status_Return_Level",
    srl_read_min=1,
    srl_all_min=2,
    eeprom_lock="lock",
    lock_item="Lock",
    hardware_error_item=None,
    shutdown_item="Shutdown",
    hardware_bits={"voltage": dynamixel1.ERR_VOLTAGE, "overheating": dynamixel1.ERR_OVERHEATING,
                   "overload": dynamixel1.ERR_OVERLOAD},
    # Protocol 1.0 has no access or length errors: the firmware reports them as Range.
    fault_bits={Fault.INSTRUCTION: dynamixel1.ERR_INSTRUCTION, Fault.CRC: dynamixel1.ERR_CHECKSUM,
                Fault.DATA_RANGE: dynamixel1.ERR_RANGE, Fault.DATA_LENGTH: dynamixel1.ERR_RANGE,
                Fault.ACCESS: dynamixel1.ERR_RANGE, Fault.DATA_LIMIT: dynamixel1.ERR_ANGLE_LIMIT},
    alert_bit=0,
    offset_sign=+1,
)

FEETECH_RULES = FamilyRules(
    status_return_level="Response_Status_Level",
    srl_read_min=0,
    srl_all_min=1,
    eeprom_lock="unsaved",
    lock_item="Lock",
    hardware_error_item="Status",
    shutdown_item="Unloading_Condition",
    hardware_bits={"voltage": feetech.ERR_VOLTAGE, "encoder": feetech.ERR_ANGLE_SENSOR,
                   "overheating": feetech.ERR_OVERHEAT, "shock": feetech.ERR_OVERCURRENT,
                   "overload": feetech.ERR_OVERLOAD},
    fault_bits={},  # Feetech reports no instruction faults (unconfirmed): write refused silently
    alert_bit=0,
    offset_sign=-1,
)

_FAMILY_RULES = {"dynamixel2": DYNAMIXEL2_RULES, "dynamixel1": DYNAMIXEL1_RULES}


@dataclass(frozen=True)
class ModelSpec:
    """A servo model: identity, control table, baud table and the physics the sim uses."""

    name: str
    model_number: int
    firmware_version: int
    protocol: Protocol
    source: str  # the datasheet / e-Manual page the table comes from
    items: Mapping[str, Item]
    baud_rates: Mapping[int, int]  # Baud_Rate register value -> bit/s
    ticks_per_rev: float
    rated_voltage: float  # V
    no_load_rpm: float  # at rated_voltage
    stall_torque: float  # N·m at rated_voltage
    stall_current: float  # A at rated_voltage
    velocity_unit_rpm: float  # rpm per unit of the velocity registers
    current_unit_a: float = 0.0  # A per unit of Present_Current (0: the model reports load)
    # Items that take only some values of their range (Baud_Rate: the baud table's keys).
    choices: Mapping[str, frozenset[int]] = field(default_factory=dict)
    # Indirect addressing banks: (first Indirect Address, first Indirect Data, count).
    indirect: tuple[tuple[int, int, int], ...] = ()
    _by_address: Mapping[int, Item] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_address", {i.address: i for i in self.items.values()})
        object.__setattr__(self, "choices", {**self.choices,
                                             "Baud_Rate": frozenset(self.baud_rates)})

    @property
    def rules(self) -> FamilyRules:
        """The firmware rules of this model's protocol family."""
        return _FAMILY_RULES.get(self.protocol, FEETECH_RULES)

    @property
    def byte_order(self) -> Literal["little", "big"]:
        """Word order of multi-byte items (only Feetech SCS is big-endian)."""
        return "big" if self.protocol == "feetech-scs" else "little"

    @functools.cached_property
    def table_size(self) -> int:
        """One past the last address of the control table."""
        return max(i.address + i.size for i in self.items.values())

    @functools.cached_property
    def eeprom_end(self) -> int:
        """The first address past the EEPROM area (worked out once: every servo asks as it
        saves its EEPROM)."""
        return min(i.address for i in self.items.values() if not i.eeprom)

    def item(self, name: str) -> Item:
        """The item called ``name``; KeyError naming the model otherwise."""
        try:
            return self.items[name]
        except KeyError:
            raise KeyError(f"{self.name} has no control-table item {name!r}") from None

    def has(self, name: str) -> bool:
        """Whether the model has an item called ``name``."""
        return name in self.items

    def first(self, *names: str) -> str:
        """The first of ``names`` this model has (item names differ between families)."""
        return next(n for n in names if n in self.items)

    def indirect_address_item(self, address: int) -> str | None:
        """The Indirect Address item that maps Indirect Data byte ``address``, if it is one."""
        number = 0
        for _, data, count in self.indirect:
            if data <= address < data + count:
                return f"Indirect_Address_{number + address - data + 1}"
            number += count
        return None

    def item_at(self, address: int) -> Item | None:
        """The item that starts at ``address``, if any."""
        return self._by_address.get(address)

    def baud_index(self, baudrate: int) -> int:
        """The Baud_Rate register value nearest ``baudrate``; ValueError if none is near."""
        index = min(self.baud_rates, key=lambda i: abs(self.baud_rates[i] - baudrate))
        if baud_matches(self.baud_rates[index], baudrate):
            return index
        raise ValueError(f"{self.name} does not support {baudrate} bit/s; it supports "
                         f"{sorted(set(self.baud_rates.values()))}")

    @property
    def no_load_speed(self) -> float:
        """Datasheet no-load speed in ticks per second."""
        return self.no_load_rpm / 60.0 * self.ticks_per_rev

    @property
    def velocity_unit(self) -> float:
        """Ticks per second per unit of the velocity registers."""
        return self.velocity_unit_rpm / 60.0 * self.ticks_per_rev


def baud_matches(a: float, b: float) -> bool:
    """Whether two UARTs at these rates understand each other (within 3 %)."""
    return abs(a - b) <= 0.03 * max(a, b)


def _table(rows: Iterable[tuple[object, ...]], eeprom_end: int) -> dict[str, Item]:
    """Items from rows (address, size, name, access, default, min, max[, encoding, bit])."""
    items: dict[str, Item] = {}
    for row in rows:
        address, size, name, access, default, minimum, maximum, *enc = row
        assert isinstance(address, int) and isinstance(size, int) and isinstance(name, str)
        encoding = enc[0] if enc else "unsigned"
        sign_bit = enc[1] if len(enc) > 1 else 0
        items[name] = Item(name, address, size, access, address < eeprom_end,  # type: ignore[arg-type]
                           default, minimum, maximum, encoding, sign_bit)  # type: ignore[arg-type]
    return items


_POS = 1_048_575  # extended-position goal range (e-Manual "Goal Position (116)")
_I32 = 2**31 - 1


def _x_series(*, volts: tuple[int, int, int], temp: int, vel_limit: tuple[int, int],
              shutdown: int, gains: tuple[int, int, int, int, int],
              current: tuple[str, int] | None, load_name: str, baud_max: int,
              protocol_type: tuple[int, int], indirect: tuple[tuple[int, int, int], ...],
              extra: tuple[tuple[object, ...], ...] = ()) -> dict[str, Item]:
    """The X-series layout shared by XL430-W250, XM430-W350 and XL330-M288 (addr 0..147).

    ``volts`` is (range minimum, Min Voltage Limit default, Max Voltage Limit = range
    maximum), ``vel_limit`` (Velocity Limit default, range maximum), ``indirect`` the
    indirect-addressing banks (e-Manual "Indirect Address", "Indirect Data"): each Indirect
    Address item (default: its own data byte) names the byte its Indirect Data stands for.
    """
    vel_i, vel_p, pos_d, pos_i, pos_p = gains
    volt_lo, min_volt, max_volt = volts
    vel_default, vel_max = vel_limit
    rows: list[tuple[object, ...]] = [
        (0, 2, "Model_Number", "R", 0, 0, 65535),
        (2, 4, "Model_Information", "R", 0, 0, _I32),
        (6, 1, "Firmware_Version", "R", 0, 0, 255),
        (7, 1, "ID", "RW", 1, 0, 252),
        (8, 1, "Baud_Rate", "RW", 1, 0, baud_max),
        (9, 1, "Return_Delay_Time", "RW", 250, 0, 254),
        (10, 1, "Drive_Mode", "RW", 0, 0, 13),
        (11, 1, "Operating_Mode", "RW", 3, 0, 16),
        (12, 1, "Secondary_ID", "RW", 255, 0, 255),
        (13, 1, "Protocol_Type", "RW", 2, *protocol_type),
        (20, 4, "Homing_Offset", "RW", 0, -1_044_479, 1_044_479, "twos"),
        (24, 4, "Moving_Threshold", "RW", 10, 0, 1023),
        (31, 1, "Temperature_Limit", "RW", temp, 0, 100),
        (32, 2, "Max_Voltage_Limit", "RW", max_volt, volt_lo, max_volt),
        (34, 2, "Min_Voltage_Limit", "RW", min_volt, volt_lo, max_volt),
        (36, 2, "PWM_Limit", "RW", 885, 0, 885),
        (44, 4, "Velocity_Limit", "RW", vel_default, 0, vel_max),
        (48, 4, "Max_Position_Limit", "RW", 4095, 0, 4095),
        (52, 4, "Min_Position_Limit", "RW", 0, 0, 4095),
        (60, 1, "Startup_Configuration", "RW", 0, 0, 3),
        (63, 1, "Shutdown", "RW", shutdown, 0, 255),
        (64, 1, "Torque_Enable", "RW", 0, 0, 1),
        (65, 1, "LED", "RW", 0, 0, 1),
        (68, 1, "Status_Return_Level", "RW", 2, 0, 2),
        (69, 1, "Registered_Instruction", "R", 0, 0, 1),
        (70, 1, "Hardware_Error_Status", "R", 0, 0, 255),
        (76, 2, "Velocity_I_Gain", "RW", vel_i, 0, 16383),
        (78, 2, "Velocity_P_Gain", "RW", vel_p, 0, 16383),
        (80, 2, "Position_D_Gain", "RW", pos_d, 0, 16383),
        (82, 2, "Position_I_Gain", "RW", pos_i, 0, 16383),
        (84, 2, "Position_P_Gain", "RW", pos_p, 0, 16383),
        (88, 2, "Feedforward_2nd_Gain", "RW", 0, 0, 16383),
        (90, 2, "Feedforward_1st_Gain", "RW", 0, 0, 16383),
        (98, 1, "Bus_Watchdog", "RW", 0, 0, 127),
        (100, 2, "Goal_PWM", "RW", 885, -885, 885, "twos"),
        (104, 4, "Goal_Velocity", "RW", 0, -vel_max, vel_max, "twos"),
        (108, 4, "Profile_Acceleration", "RW", 0, 0, 32767),
        (112, 4, "Profile_Velocity", "RW", 0, 0, 32767),
        (116, 4, "Goal_Position", "RW", 0, -_POS, _POS, "twos"),
        (120, 2, "Realtime_Tick", "R", 0, 0, 32767),
        (122, 1, "Moving", "R", 0, 0, 1),
        (123, 1, "Moving_Status", "R", 0, 0, 255),
        (124, 2, "Present_PWM", "R", 0, -885, 885, "twos"),
        (126, 2, load_name, "R", 0, -32768, 32767, "twos"),
        (128, 4, "Present_Velocity", "R", 0, -_I32, _I32, "twos"),
        (132, 4, "Present_Position", "R", 0, -_I32, _I32, "twos"),
        (136, 4, "Velocity_Trajectory", "R", 0, -_I32, _I32, "twos"),
        (140, 4, "Position_Trajectory", "R", 0, -_I32, _I32, "twos"),
        (144, 2, "Present_Input_Voltage", "R", 0, 0, 65535),
        (146, 1, "Present_Temperature", "R", 0, 0, 255),
        (147, 1, "Backup_Ready", "R", 0, 0, 1),
    ]
    number = 0
    last = max(data + count for _, data, count in indirect) - 1
    for address, data, count in indirect:
        for i in range(count):
            number += 1
            rows += [(address + 2 * i, 2, f"Indirect_Address_{number}", "RW", data + i, 64, last),
                     (data + i, 1, f"Indirect_Data_{number}", "RW", 0, 0, 255)]
    if current is not None:
        limit_name, limit = current
        rows += [(38, 2, limit_name, "RW", limit, 0, limit),
                 (102, 2, "Goal_Current", "RW", 0, -limit, limit, "twos")]
    return _table([*rows, *extra], eeprom_end=64)


_X430_BAUD = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000,
              6: 4_000_000, 7: 4_500_000}  # e-Manual control_table_baudrate_2.md
_X330_BAUD = {k: v for k, v in _X430_BAUD.items() if k != 7}
_AX_BAUD = {v: round(2_000_000 / (v + 1)) for v in range(255)}  # e-Manual AX: 2 Mbps/(v+1)
# FTServo_Python sms_sts.py SMS_STS_1M..SMS_STS_38400 (the vendor's, preferred over LeRobot's).
_FEETECH_BAUD = {0: 1_000_000, 1: 500_000, 2: 250_000, 3: 128_000, 4: 115_200, 5: 76_800,
                 6: 57_600, 7: 38_400}

# Indirect banks (e-Manual): X430 28 at 168/224 and 28 at 578/634; XL330 (firmware 52) 20
# at 168/208.
_X430_INDIRECT = ((168, 224, 28), (578, 634, 28))
_X330_INDIRECT = ((168, 208, 20),)
_RPM_X = 0.229  # X-series velocity unit (e-Manual "Velocity Limit (44)")
# Operating Mode values of models with current sensing (e-Manual "Operating Mode (11)").
_X_CURRENT_MODES = frozenset({0, 1, 3, 4, 5, 16})

def _xl430_w250() -> ModelSpec:
    """ROBOTIS XL430-W250."""
    return ModelSpec(
        name="XL430-W250", model_number=1060, firmware_version=52, protocol="dynamixel2",
        source="https://emanual.robotis.com/docs/en/dxl/x/xl430-w250/",
        items=_x_series(volts=(60, 60, 140), temp=72, vel_limit=(415, 1023), shutdown=52,
                        gains=(1000, 100, 4000, 0, 640), current=None, load_name="Present_Load",
                        baud_max=7, protocol_type=(1, 2), indirect=_X430_INDIRECT),
        choices={"Operating_Mode": frozenset({1, 3, 4, 16})},  # no current control on XL430
        indirect=_X430_INDIRECT,
        baud_rates=_X430_BAUD, ticks_per_rev=4096, rated_voltage=11.1, no_load_rpm=57.0,
        stall_torque=1.4, stall_current=1.3, velocity_unit_rpm=_RPM_X,
    )


def _xm430_w350() -> ModelSpec:
    """ROBOTIS XM430-W350."""
    return ModelSpec(
        name="XM430-W350", model_number=1020, firmware_version=52, protocol="dynamixel2",
        source="https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/",
        items=_x_series(volts=(95, 95, 160), temp=80, vel_limit=(350, 1023), shutdown=52,
                        gains=(1920, 100, 0, 0, 800), current=("Current_Limit", 1193),
                        load_name="Present_Current", baud_max=7, protocol_type=(1, 2),
                        indirect=_X430_INDIRECT),
        choices={"Operating_Mode": _X_CURRENT_MODES},
        indirect=_X430_INDIRECT,
        baud_rates=_X430_BAUD, ticks_per_rev=4096, rated_voltage=12.0, no_load_rpm=46.0,
        stall_torque=4.1, stall_current=2.3, velocity_unit_rpm=_RPM_X, current_unit_a=0.00269,
    )


def _xl330_m288() -> ModelSpec:
    """ROBOTIS XL330-M288."""
    return ModelSpec(
        name="XL330-M288", model_number=1200, firmware_version=52, protocol="dynamixel2",
        source="https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/",
        # Protocol Type: 2 (Protocol 2.0), 20 S.BUS, 21 iBUS, 22 RC-PWM; no Protocol 1.0.
        items=_x_series(volts=(31, 35, 70), temp=70, vel_limit=(445, 2047), shutdown=53,
                        gains=(1600, 180, 0, 0, 400), current=("Current_Limit", 1750),
                        load_name="Present_Current", baud_max=6, protocol_type=(2, 22),
                        indirect=_X330_INDIRECT,
                        extra=((62, 1, "PWM_Slope", "RW", 140, 1, 255),)),
        choices={"Operating_Mode": _X_CURRENT_MODES,
                 "Protocol_Type": frozenset({2, 20, 21, 22})},
        indirect=_X330_INDIRECT,
        baud_rates=_X330_BAUD, ticks_per_rev=4096, rated_voltage=5.0, no_load_rpm=103.0,
        stall_torque=0.52, stall_current=1.47, velocity_unit_rpm=_RPM_X, current_unit_a=0.001,
    )


def _ax_12a() -> ModelSpec:
    """ROBOTIS AX-12A (Protocol 1.0)."""
    return ModelSpec(
        name="AX-12A", model_number=12, firmware_version=24, protocol="dynamixel1",
        source="https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/",
        items=_table([
            (0, 2, "Model_Number", "R", 0, 0, 65535),
            (2, 1, "Firmware_Version", "R", 0, 0, 255),
            (3, 1, "ID", "RW", 1, 0, 253),
            (4, 1, "Baud_Rate", "RW", 1, 0, 254),
            (5, 1, "Return_Delay_Time", "RW", 250, 0, 254),
            (6, 2, "CW_Angle_Limit", "RW", 0, 0, 1023),
            (8, 2, "CCW_Angle_Limit", "RW", 1023, 0, 1023),
            (11, 1, "Temperature_Limit", "RW", 70, 0, 150),
            (12, 1, "Min_Voltage_Limit", "RW", 60, 50, 160),
            (13, 1, "Max_Voltage_Limit", "RW", 140, 50, 160),
            (14, 2, "Max_Torque", "RW", 1023, 0, 1023),
            (16, 1, "Status_Return_Level", "RW", 2, 0, 2),
            (17, 1, "Alarm_LED", "RW", 36, 0, 127),
            (18, 1, "Shutdown", "RW", 36, 0, 127),
            (24, 1, "Torque_Enable", "RW", 0, 0, 1),
            (25, 1, "LED", "RW", 0, 0, 1),
            (26, 1, "CW_Compliance_Margin", "RW", 1, 0, 255),
            (27, 1, "CCW_Compliance_Margin", "RW", 1, 0, 255),
            (28, 1, "CW_Compliance_Slope", "RW", 32, 0, 254),
            (29, 1, "CCW_Compliance_Slope", "RW", 32, 0, 254),
            (30, 2, "Goal_Position", "RW", 0, 0, 1023),
            (32, 2, "Moving_Speed", "RW", 0, 0, 2047),  # bit 10: direction in wheel mode
            (34, 2, "Torque_Limit", "RW", 1023, 0, 1023),
            (36, 2, "Present_Position", "R", 0, 0, 1023),
            (38, 2, "Present_Speed", "R", 0, -1023, 1023, "sign_magnitude", 10),
            (40, 2, "Present_Load", "R", 0, -1023, 1023, "sign_magnitude", 10),
            (42, 1, "Present_Voltage", "R", 0, 0, 255),
            (43, 1, "Present_Temperature", "R", 0, 0, 255),
            (44, 1, "Registered", "R", 0, 0, 1),
            (46, 1, "Moving", "R", 0, 0, 1),
            (47, 1, "Lock", "RW", 0, 0, 1),
            (48, 2, "Punch", "RW", 32, 32, 1023),
        ], eeprom_end=24),
        baud_rates=_AX_BAUD, ticks_per_rev=1024 * 360 / 300, rated_voltage=12.0, no_load_rpm=59.0,
        stall_torque=1.5, stall_current=1.5, velocity_unit_rpm=0.111,
    )


def _feetech(*, scs: bool, max_volt: int, min_volt: int) -> dict[str, Item]:
    """Feetech STS/SCS memory table (reference/feetech-sts-memory-table.md: Feetech's wiki
    ``memory-sts.md``/``memory-scscl.md``, FTServo ``sms_sts.py``/``scscl.py``, LeRobot
    ``feetech/tables.py``).

    Addresses and sizes agree across those sources where both name an item; where one
    source leaves an address undefined and a client library uses it (LeRobot's Acceleration
    at 41 on SCS, its writes to the factory block 80..86), the item is here so the write
    lands. Defaults of ID, Baud_Rate, Response_Status_Level, the position limits,
    Max_Temperature_Limit and the protection items come from the memory tables;
    Return_Delay_Time 250 follows servo-protocols.md §3.6, Unloading_Condition 44 a
    third-party table; the factory block's defaults, the firmware version and the other
    defaults are *unconfirmed*. Reads of undefined addresses inside the table return 0.
    """
    pos_max = 1023 if scs else 4095
    # STS positions are sign-magnitude (bit 15); SCS positions are unsigned 0..1023.
    position: tuple[object, ...] = () if scs else ("sign_magnitude", 15)
    rows: list[tuple[object, ...]] = [
        (0, 1, "Firmware_Major_Version", "R", 3, 0, 255),
        (1, 1, "Firmware_Minor_Version", "R", 10, 0, 255),
        (2, 1, "END", "R", int(scs), 0, 1),  # word order: 0 little-endian, 1 big-endian
        (3, 2, "Model_Number", "R", 0, 0, 65535),
        (5, 1, "ID", "RW", 1, 0, 253),
        (6, 1, "Baud_Rate", "RW", 0, 0, 7),
        (7, 1, "Return_Delay_Time", "RW", 250, 0, 254),
        (8, 1, "Response_Status_Level", "RW", 1, 0, 1),
        (9, 2, "Min_Position_Limit", "RW", 20 if scs else 0, 0, pos_max),
        (11, 2, "Max_Position_Limit", "RW", 1003 if scs else pos_max, 0, pos_max),
        (13, 1, "Max_Temperature_Limit", "RW", 70, 0, 100),
        (14, 1, "Max_Voltage_Limit", "RW", max_volt, 0, 254),
        (15, 1, "Min_Voltage_Limit", "RW", min_volt, 0, 254),
        (16, 2, "Max_Torque_Limit", "RW", 1000, 0, 1000),
        (18, 1, "Phase", "RW", 12, 0, 255),
        (19, 1, "Unloading_Condition", "RW", 44, 0, 255),
        (20, 1, "LED_Alarm_Condition", "RW", 47, 0, 255),
        (21, 1, "P_Coefficient", "RW", 32, 0, 254),
        (22, 1, "D_Coefficient", "RW", 32, 0, 254),
        (23, 1, "I_Coefficient", "RW", 0, 0, 254),
        (24, 2, "Minimum_Startup_Force", "RW", 16, 0, 1000),
        (26, 1, "CW_Dead_Zone", "RW", 1, 0, 16),
        (27, 1, "CCW_Dead_Zone", "RW", 1, 0, 16),
        (40, 1, "Torque_Enable", "RW", 0, 0, 2 if scs else 128),  # 2 damping, 128 midpoint
        (41, 1, "Acceleration", "RW", 0, 0, 254),
        (42, 2, "Goal_Position", "RW", 0, *((0, pos_max) if scs else (-32767, 32767)),
         *position),
        (44, 2, "Goal_Time", "RW", 0, 0, 65535),
        (46, 2, "Goal_Speed", "RW", 0, -32767, 32767, "sign_magnitude", 15),
        (56, 2, "Present_Position", "R", 0, *((0, 65535) if scs else (-32767, 32767)),
         *position),
        (58, 2, "Present_Speed", "R", 0, -32767, 32767, "sign_magnitude", 15),
        (60, 2, "Present_Load", "R", 0, -1000, 1000, "sign_magnitude", 10),
        (62, 1, "Present_Voltage", "R", 0, 0, 255),
        (63, 1, "Present_Temperature", "R", 0, 0, 255),
        (64, 1, "Registered", "R", 0, 0, 1),
        (65, 1, "Status", "R", 0, 0, 255),
        (66, 1, "Moving", "R", 0, 0, 1),
        (69, 2, "Present_Current", "R", 0, 0, 65535),
    ]
    if scs:
        rows += [(37, 1, "Protective_Torque", "RW", 20, 0, 100),
                 (38, 1, "Protection_Time", "RW", 200, 0, 254),
                 (39, 1, "Overload_Torque", "RW", 80, 0, 100),
                 (48, 1, "Lock", "RW", 0, 0, 1),
                 # Factory block (memory-scscl.md, 78..83).
                 (78, 1, "PWM_Max_Step", "RW", 20, 0, 255),
                 (79, 1, "Moving_Velocity_Threshold", "RW", 1, 0, 255),
                 (80, 1, "DTs", "RW", 20, 0, 255),
                 (81, 1, "Minimum_Velocity_Limit", "RW", 1, 0, 255),
                 (82, 1, "Maximum_Velocity_Limit", "RW", 20, 0, 255),
                 (83, 1, "Maximum_Acceleration", "RW", 20, 0, 255)]
    else:
        rows += [(28, 2, "Protection_Current", "RW", 500, 0, 2047),
                 (30, 1, "Angular_Resolution", "RW", 1, 1, 128),
                 (31, 2, "Homing_Offset", "RW", 0, -2047, 2047, "sign_magnitude", 11),
                 (33, 1, "Operating_Mode", "RW", 0, 0, 3),
                 (34, 1, "Protective_Torque", "RW", 20, 0, 100),
                 (35, 1, "Protection_Time", "RW", 200, 0, 254),
                 (36, 1, "Overload_Torque", "RW", 80, 0, 100),
                 (37, 1, "Speed_P_Coefficient", "RW", 10, 0, 254),
                 (38, 1, "Over_Current_Protection_Time", "RW", 200, 0, 254),
                 (39, 1, "Speed_I_Coefficient", "RW", 10, 0, 254),
                 (48, 2, "Torque_Limit", "RW", 1000, 0, 1000),
                 (55, 1, "Lock", "RW", 0, 0, 1),
                 (67, 2, "Target_Position", "R", 0, -32767, 32767, "sign_magnitude", 15),
                 (71, 2, "Goal_Position_2", "R", 0, 0, 65535),  # undefined in the wiki
                 # Factory block (memory-sts.md 80..86; LeRobot names, writes 85 = 254).
                 (80, 1, "Moving_Velocity_Threshold", "RW", 1, 0, 255),
                 (81, 1, "DTs", "RW", 20, 0, 255),
                 (82, 1, "Velocity_Unit_Factor", "RW", 1, 0, 255),
                 (83, 1, "Hts", "RW", 0, 0, 255),
                 (84, 1, "Maximum_Velocity_Limit", "RW", 254, 0, 255),
                 (85, 1, "Maximum_Acceleration", "RW", 254, 0, 255),
                 (86, 1, "Acceleration_Multiplier", "RW", 0, 0, 255)]
    return _table(rows, eeprom_end=40)


def _sts3215() -> ModelSpec:
    """Feetech STS3215."""
    return ModelSpec(
        name="STS3215", model_number=777, firmware_version=3, protocol="feetech-sts",
        source="https://wiki.juxitech.com/en/tutorials/accessories/feetech/"
               "Feetech-Magnetic_Encoder_STS_Servo-Memory_Table_Analysis.html",
        items=_feetech(scs=False, max_volt=140, min_volt=40),
        choices={"Torque_Enable": frozenset({0, 1, 2, 128})},
        baud_rates=_FEETECH_BAUD, ticks_per_rev=4096, rated_voltage=7.4, no_load_rpm=50.0,
        stall_torque=1.86, stall_current=2.7, velocity_unit_rpm=60.0 / 4096,  # 1 step/s per unit
        current_unit_a=0.0065,
    )


def _scs0009() -> ModelSpec:
    """Feetech SCS0009."""
    return ModelSpec(
        name="SCS0009", model_number=1284, firmware_version=3, protocol="feetech-scs",
        source="LeRobot src/lerobot/motors/feetech/tables.py SCS_SERIES_CONTROL_TABLE; "
               "physics *unconfirmed*",
        items=_feetech(scs=True, max_volt=80, min_volt=40),
        baud_rates=_FEETECH_BAUD, ticks_per_rev=1024 * 360 / 300, rated_voltage=6.0,
        no_load_rpm=100.0, stall_torque=0.23, stall_current=0.6, velocity_unit_rpm=60.0 / 1228.8,
    )


_MAKERS: dict[str, Callable[[], ModelSpec]] = {
    "XL430-W250": _xl430_w250, "XM430-W350": _xm430_w350, "XL330-M288": _xl330_m288,
    "AX-12A": _ax_12a, "STS3215": _sts3215, "SCS0009": _scs0009}
MODEL_NAMES = tuple(_MAKERS)
"""Every simulated model's name."""


@functools.cache
def model_by_name(name: str) -> ModelSpec:
    """The model called ``name`` (built once); ValueError naming the known models otherwise."""
    try:
        make = _MAKERS[name]
    except KeyError:
        raise ValueError(f"unknown servo model {name!r}; known models: "
                         f"{', '.join(MODEL_NAMES)}") from None
    return make()


if TYPE_CHECKING:
    MODELS: Mapping[str, ModelSpec]
    """Every model by name (building them all: ``model_by_name`` builds one)."""


def __getattr__(name: str) -> object:
    """``MODELS``, built when first asked for."""
    if name != "MODELS":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    models = globals()["MODELS"] = {n: model_by_name(n) for n in MODEL_NAMES}
    return models


