"""What the controller knows about each servo model: units, ranges, bauds, control tables.

This is the driver side's own record, written from the datasheets and e-Manual pages cited
next to each entry, independently of the simulator's tables (a typo shared by both would
hide in both).

Register names are the manual's names with underscores.  Where two models hold the same
quantity under different manual names, the table uses one name so the bus layer can address
it alike on every model: ``Min_Position_Limit``/``Max_Position_Limit`` (AX-12A "CW/CCW Angle
Limit", Feetech "Min/Max Angle Limit"), ``Present_Velocity`` (AX-12A and Feetech "Present
Speed"), ``Present_Input_Voltage`` (AX-12A and Feetech "Present Voltage"),
``Status_Return_Level`` (Feetech "Response Status Level"), ``Registered_Instruction``,
``Temperature_Limit`` and ``Operating_Mode`` (Feetech "Mode").  Registers without a
counterpart keep their own names (Feetech ``Goal_Speed``, ``Goal_Time``, ``Acceleration``,
``Lock``, ``Status``; AX-12A ``Moving_Speed``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Literal, NamedTuple

from gimbalctl.config import plugins

#: The wire protocol of a bus, one per servo family (and byte order, for Feetech): one of
#: ``PROTOCOLS``, or one a package adds through the ``gimbalctl.backends`` entry points.
WireProtocol = str
PROTOCOLS: tuple[WireProtocol, ...] = ("dynamixel2", "dynamixel1", "feetech-sts",
                                       "feetech-scs")

Access = Literal["R", "RW"]

# Units the bus layer converts to: (from, to) -> factor.
_CONVERSIONS: Mapping[tuple[str, str], float] = {("rpm", "°/s"): 6.0,
                                                 ("rev/min²", "°/s²"): 360.0 / 3600.0}


class Register(NamedTuple):
    """One control-table item.

    ``encoding`` says how a signed value sits in the raw bytes: ``"unsigned"``, ``"twos"``
    (two's complement, Dynamixel) or ``"sign-magnitude:<bit>"`` (Feetech and the AX-12A's
    direction bit).  ``min``/``max`` bound the values a write may carry, in decoded units.
    A named tuple: a model's table holds a hundred or more, and a dataclass takes longer
    to define and to make, on every start.
    """

    address: int
    size: int
    access: Access
    eeprom: bool
    encoding: str
    min: int
    max: int
    unit: str = ""  # the physical unit of one raw step ("" where it has none)
    step: float = 0.0  # how many ``unit`` one raw step is

    def per(self, unit: str) -> float:
        """How many ``unit`` one raw step is (``"°/s"`` from rpm, too); ValueError if none."""
        factor = 1.0 if unit == self.unit else _CONVERSIONS.get((self.unit, unit))
        if factor is None or not self.step:
            raise ValueError(f"a raw step of this register has no value in {unit} (its unit: "
                             f"{self.unit or 'none'})")
        return self.step * factor

    @property
    def sign_bit(self) -> int | None:
        """The sign bit of a sign-magnitude register, else None."""
        kind, _, bit = self.encoding.partition(":")
        return int(bit) if kind == "sign-magnitude" else None

    def encode(self, value: int) -> int:
        """The raw unsigned register content for ``value``; ValueError outside min..max."""
        if not self.min <= value <= self.max:
            raise ValueError(f"{value} is outside {self.min}..{self.max}")
        bit = self.sign_bit
        if bit is not None:
            return (-value | (1 << bit)) if value < 0 else value
        return value & ((1 << (8 * self.size)) - 1)

    def decode(self, raw: int) -> int:
        """The value held by the raw unsigned register content ``raw``."""
        bit = self.sign_bit
        if bit is not None:
            return -(raw & ~(1 << bit)) if raw & (1 << bit) else raw
        if self.encoding == "twos" and raw >= 1 << (8 * self.size - 1):
            return raw - (1 << (8 * self.size))
        return raw


@dataclass(frozen=True, slots=True)
class ServoModel:
    """A servo model as the driver sees it.

    Positions: ``tick_min..tick_max`` is the single-turn position range and ``deg_per_tick``
    its resolution (the AX-12A and SCS0009 span 300° with 1024 ticks).  ``multi_turn`` says
    an extended position mode exists; its range is then that of ``Goal_Position``.
    ``bauds`` maps each supported baud rate to the value of the ``Baud_Rate`` register.
    ``byteorder`` is the order of multi-byte registers on the wire.
    """

    name: str
    protocol: WireProtocol
    model_number: int
    deg_per_tick: float
    tick_min: int
    tick_max: int
    multi_turn: bool
    bauds: Mapping[int, int]
    max_speed_dps: float
    byteorder: Literal["little", "big"]
    registers: Mapping[str, Register]

    @property
    def ticks_per_rev(self) -> float:
        """Ticks per 360° (1228.8 for the 300°/1024-tick models)."""
        return 360.0 / self.deg_per_tick

    @property
    def position_range(self) -> tuple[int, int]:
        """The widest tick range a goal may take: extended mode's when there is one."""
        if self.multi_turn:
            goal = self.registers["Goal_Position"]
            return goal.min, goal.max
        return self.tick_min, self.tick_max

    @property
    def ids(self) -> range:
        """The IDs a servo of this model can have (its ID register's range)."""
        reg = self.registers["ID"]
        return range(reg.min, reg.max + 1)

    def register(self, name: str) -> Register:
        """The register called ``name``; ValueError naming the model and the known names."""
        try:
            return self.registers[name]
        except KeyError:
            known = ", ".join(self.registers)
            raise ValueError(f"{self.name} has no register {name!r}; it has: {known}") from None


def _reg(address: int, size: int, access: Access, eeprom: bool, lo: int | None, hi: int | None,
         encoding: str) -> Register:
    """A Register whose missing bounds default to the full range of its encoding."""
    bits = 8 * size
    if encoding == "unsigned":
        full = (0, (1 << bits) - 1)
    elif encoding == "twos":
        full = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1)
    else:
        magnitude = (1 << int(encoding.partition(":")[2])) - 1
        full = (-magnitude, magnitude)
    return Register(address, size, access, eeprom, encoding,
                    full[0] if lo is None else lo, full[1] if hi is None else hi)


def _e(address: int, size: int, lo: int | None = None, hi: int | None = None,
       encoding: str = "unsigned", access: Access = "RW") -> Register:
    """An EEPROM register (kept through power cycles, writable only with torque off)."""
    return _reg(address, size, access, True, lo, hi, encoding)


def _m(address: int, size: int, lo: int | None = None, hi: int | None = None,
       encoding: str = "unsigned", access: Access = "RW") -> Register:
    """A RAM register."""
    return _reg(address, size, access, False, lo, hi, encoding)


def _ro(address: int, size: int, encoding: str = "unsigned", eeprom: bool = False) -> Register:
    """A read-only register."""
    return _reg(address, size, "R", eeprom, None, None, encoding)


def _x_series(*, voltage: tuple[int, int], current_limit: int | None, velocity_limit: int,
              bauds: Mapping[int, int], drive_mode_max: int, protocol_type: tuple[int, int],
              indirect: int, second_indirect_bank: bool, pwm_slope: bool,
              ) -> dict[str, Register]:
    """The X-series control table (e-Manual XL430-W250 / XM430-W350 / XL330-M288 pages).

    The three share one layout; they differ in the voltage limits, the current items
    (absent on XL430, whose 126 is Present Load), the velocity, baud, Drive Mode and
    Protocol Type ranges, the indirect banks and the XL330's PWM Slope.  Goal Position
    spans ±1,048,575 (extended position mode); in position mode the servo bounds it by
    Min/Max Position Limit.
    """
    table: dict[str, Register] = {
        "Model_Number": _ro(0, 2, eeprom=True),
        "Model_Information": _ro(2, 4, eeprom=True),
        "Firmware_Version": _ro(6, 1, eeprom=True),
        "ID": _e(7, 1, 0, 252),
        "Baud_Rate": _e(8, 1, 0, max(bauds.values())),
        "Return_Delay_Time": _e(9, 1, 0, 254),
        "Drive_Mode": _e(10, 1, 0, drive_mode_max),
        "Operating_Mode": _e(11, 1, 0, 16),
        "Secondary_ID": _e(12, 1, 0, 255),  # 253..255 switch the secondary ID off
        "Protocol_Type": _e(13, 1, *protocol_type),
        "Homing_Offset": _e(20, 4, -1_044_479, 1_044_479, "twos"),
        "Moving_Threshold": _e(24, 4, 0, 1023),
        "Temperature_Limit": _e(31, 1, 0, 100),
        "Max_Voltage_Limit": _e(32, 2, *voltage),
        "Min_Voltage_Limit": _e(34, 2, *voltage),
        "PWM_Limit": _e(36, 2, 0, 885),
        "Velocity_Limit": _e(44, 4, 0, velocity_limit),
        "Max_Position_Limit": _e(48, 4, 0, 4095),
        "Min_Position_Limit": _e(52, 4, 0, 4095),
        "Startup_Configuration": _e(60, 1, 0, 3),
        "Shutdown": _e(63, 1, 0, 255),
        "Torque_Enable": _m(64, 1, 0, 1),
        "LED": _m(65, 1, 0, 1),
        "Status_Return_Level": _m(68, 1, 0, 2),
        "Registered_Instruction": _ro(69, 1),
        "Hardware_Error_Status": _ro(70, 1),
        "Velocity_I_Gain": _m(76, 2, 0, 16383),
        "Velocity_P_Gain": _m(78, 2, 0, 16383),
        "Position_D_Gain": _m(80, 2, 0, 16383),
        "Position_I_Gain": _m(82, 2, 0, 16383),
        "Position_P_Gain": _m(84, 2, 0, 16383),
        "Feedforward_2nd_Gain": _m(88, 2, 0, 16383),
        "Feedforward_1st_Gain": _m(90, 2, 0, 16383),
        # Reads -1 once the watchdog has fired, hence two's complement.
        "Bus_Watchdog": _m(98, 1, 0, 127, "twos"),
        "Goal_PWM": _m(100, 2, -885, 885, "twos"),
        "Goal_Velocity": _m(104, 4, -velocity_limit, velocity_limit, "twos"),
        "Profile_Acceleration": _m(108, 4, 0, 32767),
        "Profile_Velocity": _m(112, 4, 0, 32767),
        "Goal_Position": _m(116, 4, -1_048_575, 1_048_575, "twos"),
        "Realtime_Tick": _ro(120, 2),
        "Moving": _ro(122, 1),
        "Moving_Status": _ro(123, 1),
        "Present_PWM": _ro(124, 2, "twos"),
        "Present_Velocity": _ro(128, 4, "twos"),
        "Present_Position": _ro(132, 4, "twos"),
        "Velocity_Trajectory": _ro(136, 4, "twos"),
        "Position_Trajectory": _ro(140, 4, "twos"),
        "Present_Input_Voltage": _ro(144, 2),
        "Present_Temperature": _ro(146, 1),
        "Backup_Ready": _ro(147, 1),
    }
    if current_limit is None:
        table["Present_Load"] = _ro(126, 2, "twos")
    else:
        table["Current_Limit"] = _e(38, 2, 0, current_limit)
        table["Goal_Current"] = _m(102, 2, -current_limit, current_limit, "twos")
        table["Present_Current"] = _ro(126, 2, "twos")
    if pwm_slope:
        table["PWM_Slope"] = _e(62, 1, 1, 255)
    data_start = 168 + 2 * indirect
    for i in range(indirect):
        table[f"Indirect_Address_{i + 1}"] = _m(168 + 2 * i, 2, 64, data_start + indirect - 1)
        table[f"Indirect_Data_{i + 1}"] = _m(data_start + i, 1, 0, 255)
    if second_indirect_bank:
        for i in range(indirect):
            table[f"Indirect_Address_{indirect + i + 1}"] = _m(578 + 2 * i, 2, 64, 661)
            table[f"Indirect_Data_{indirect + i + 1}"] = _m(634 + i, 1, 0, 255)
    return dict(sorted(table.items(), key=lambda item: item[1].address))


# Baud Rate (8), e-Manual include control_table_baudrate_2.md: X430 goes to 4.5 Mbps
# (index 7), X330 stops at 4 Mbps.
_X330_BAUDS = {9600: 0, 57600: 1, 115200: 2, 1_000_000: 3, 2_000_000: 4, 3_000_000: 5,
               4_000_000: 6}
_X430_BAUDS = {**_X330_BAUDS, 4_500_000: 7}

# AX-12A Baud Rate (4) holds v with baud = 2,000,000 / (v + 1); these are the e-Manual's
# listed settings (control_table_baudrate.md), 115200 and 57600 being the nearest
# (117647 and 57143 bps, within the UART's tolerance).
_AX_BAUDS = {1_000_000: 1, 500_000: 3, 400_000: 4, 250_000: 7, 200_000: 9, 115200: 16,
             57600: 34, 19200: 103, 9600: 207}

# Feetech Baud Rate (6), FTServo_Python sms_sts.py / scscl.py (SMS_STS_1M = 0 ... 38400 = 7);
# LeRobot's table shifts 57600 to 5 but the vendor SDK is preferred.
_FEETECH_BAUDS = {1_000_000: 0, 500_000: 1, 250_000: 2, 128_000: 3, 115200: 4, 76800: 5,
                  57600: 6, 38400: 7}


def _ax12a_table() -> dict[str, Register]:
    """AX-12A control table, e-Manual docs/en/dxl/ax/ax-12a.md (Protocol 1.0)."""
    return {
        "Model_Number": _ro(0, 2, eeprom=True),
        "Firmware_Version": _ro(2, 1, eeprom=True),
        "ID": _e(3, 1, 0, 253),
        "Baud_Rate": _e(4, 1, 0, 254),
        "Return_Delay_Time": _e(5, 1, 0, 254),
        "Min_Position_Limit": _e(6, 2, 0, 1023),  # "CW Angle Limit"
        "Max_Position_Limit": _e(8, 2, 0, 1023),  # "CCW Angle Limit"
        "Temperature_Limit": _e(11, 1, 0, 99),
        "Min_Voltage_Limit": _e(12, 1, 50, 250),
        "Max_Voltage_Limit": _e(13, 1, 50, 250),
        "Max_Torque": _e(14, 2, 0, 1023),
        "Status_Return_Level": _e(16, 1, 0, 2),
        "Alarm_LED": _e(17, 1, 0, 127),
        "Shutdown": _e(18, 1, 0, 127),
        "Torque_Enable": _m(24, 1, 0, 1),
        "LED": _m(25, 1, 0, 1),
        "CW_Compliance_Margin": _m(26, 1, 0, 255),
        "CCW_Compliance_Margin": _m(27, 1, 0, 255),
        "CW_Compliance_Slope": _m(28, 1, 0, 254),
        "CCW_Compliance_Slope": _m(29, 1, 0, 254),
        "Goal_Position": _m(30, 2, 0, 1023),
        # 0.111 rpm per unit in joint mode (0 = no speed control); bit 10 is the
        # direction in wheel mode.
        "Moving_Speed": _m(32, 2, 0, 2047),
        "Torque_Limit": _m(34, 2, 0, 1023),
        "Present_Position": _ro(36, 2),
        "Present_Velocity": _ro(38, 2, "sign-magnitude:10"),  # "Present Speed"
        "Present_Load": _ro(40, 2, "sign-magnitude:10"),
        "Present_Input_Voltage": _ro(42, 1),  # "Present Voltage", 0.1 V
        "Present_Temperature": _ro(43, 1),
        "Registered_Instruction": _ro(44, 1),  # "Registered"
        "Moving": _ro(46, 1),
        "Lock": _m(47, 1, 0, 1),
        "Punch": _m(48, 2, 32, 1023),
    }


def _feetech_common() -> dict[str, Register]:
    """The EEPROM head and feedback block shared by STS and SCS.

    Sources: FTServo_Python sms_sts.py / scscl.py and LeRobot feetech/tables.py, which agree
    on these addresses.
    """
    return {
        "Firmware_Version": _ro(0, 1, eeprom=True),  # the major version
        "Firmware_Minor_Version": _ro(1, 1, eeprom=True),
        "Model_Number": _ro(3, 2, eeprom=True),
        "ID": _e(5, 1, 0, 253),
        "Baud_Rate": _e(6, 1, 0, 7),
        "Return_Delay_Time": _e(7, 1, 0, 254),
        "Status_Return_Level": _e(8, 1, 0, 1),  # "Response Status Level"
        "Min_Position_Limit": _e(9, 2),
        "Max_Position_Limit": _e(11, 2),
        "Temperature_Limit": _e(13, 1, 0, 100),  # "Max Temperature"
        "Max_Voltage_Limit": _e(14, 1),
        "Min_Voltage_Limit": _e(15, 1),
        "Max_Torque_Limit": _e(16, 2, 0, 1000),
        "Phase": _e(18, 1),
        "Unloading_Condition": _e(19, 1),
        "LED_Alarm_Condition": _e(20, 1),
        "P_Coefficient": _e(21, 1),
        "D_Coefficient": _e(22, 1),
        "I_Coefficient": _e(23, 1),
        "Minimum_Startup_Force": _e(24, 2, 0, 1000),
        "CW_Dead_Zone": _e(26, 1),
        "CCW_Dead_Zone": _e(27, 1),
        "Torque_Enable": _m(40, 1, 0, 1),
        "Goal_Position": _m(42, 2, encoding="sign-magnitude:15"),
        "Goal_Time": _m(44, 2),
        "Goal_Speed": _m(46, 2, encoding="sign-magnitude:15"),
        "Present_Position": _ro(56, 2, "sign-magnitude:15"),
        "Present_Velocity": _ro(58, 2, "sign-magnitude:15"),  # "Present Speed"
        "Present_Load": _ro(60, 2, "sign-magnitude:10"),
        "Present_Input_Voltage": _ro(62, 1),  # "Present Voltage", 0.1 V
        "Present_Temperature": _ro(63, 1),
        "Registered_Instruction": _ro(64, 1),
        "Status": _ro(65, 1),
        "Moving": _ro(66, 1),
        "Present_Current": _ro(69, 2),
    }


def _sts3215_table() -> dict[str, Register]:
    """STS3215: the common Feetech table plus the STS/SMS items (sms_sts.py, LeRobot)."""
    table = _feetech_common()
    table.update({
        "Min_Position_Limit": _e(9, 2, 0, 4095),
        "Max_Position_Limit": _e(11, 2, 0, 4095),
        "Protection_Current": _e(28, 2),
        "Angular_Resolution": _e(30, 1),
        "Homing_Offset": _e(31, 2, -2047, 2047, "sign-magnitude:11"),  # "Offset"
        "Operating_Mode": _e(33, 1, 0, 3),  # "Mode": position, velocity, PWM, step
        "Protective_Torque": _e(34, 1, 0, 100),
        "Protection_Time": _e(35, 1),
        "Overload_Torque": _e(36, 1, 0, 100),
        "Speed_P_Coefficient": _e(37, 1),
        "Over_Current_Protection_Time": _e(38, 1),
        "Speed_I_Coefficient": _e(39, 1),
        "Acceleration": _m(41, 1, 0, 254),
        "Torque_Limit": _m(48, 2, 0, 1000),
        "Lock": _m(55, 1, 0, 1),
        # Factory block (LeRobot STS_SMS_SERIES_CONTROL_TABLE, "Factory").
        "Moving_Velocity_Threshold": _e(80, 1),
        "DTs": _e(81, 1),
        "Velocity_Unit_Factor": _e(82, 1),
        "Hts": _e(83, 1),
        "Maximum_Velocity_Limit": _e(84, 1),
        "Maximum_Acceleration": _e(85, 1),
        "Acceleration_Multiplier": _e(86, 1),
    })
    return dict(sorted(table.items(), key=lambda item: item[1].address))


def _scs0009_table() -> dict[str, Register]:
    """SCS0009: the common Feetech table plus the SCS items (scscl.py, LeRobot SCS table)."""
    table = _feetech_common()
    table.update({
        "Min_Position_Limit": _e(9, 2, 0, 1023),
        "Max_Position_Limit": _e(11, 2, 0, 1023),
        "Protective_Torque": _e(37, 1, 0, 100),
        "Protection_Time": _e(38, 1),
        "Goal_Position": _m(42, 2, 0, 1023),
        "Lock": _m(48, 1, 0, 1),
    })
    return dict(sorted(table.items(), key=lambda item: item[1].address))


Unit = tuple[str, float]  # (unit, how many of it one raw step is)

# Physical units of raw register values, by family.  Positions are in the model's degrees
# per tick and currents in its mA per unit (``_model``).  Sources: the e-Manual X-series and
# AX-12A pages; FTServo_Python sms_sts.py (Feetech speeds in steps/s, acceleration in
# 100 steps/s²); the Return Delay Time is 2 µs per unit on all of them.
_COMMON_UNITS: Mapping[str, Unit] = {
    "Return_Delay_Time": ("µs", 2.0), "Temperature_Limit": ("°C", 1.0),
    "Present_Temperature": ("°C", 1.0), "Max_Voltage_Limit": ("V", 0.1),
    "Min_Voltage_Limit": ("V", 0.1), "Present_Input_Voltage": ("V", 0.1),
    "Present_Load": ("%", 0.1)}
_DXL2_UNITS: Mapping[str, Unit] = {
    **_COMMON_UNITS,
    **dict.fromkeys(("Velocity_Limit", "Goal_Velocity", "Present_Velocity",
                     "Velocity_Trajectory", "Moving_Threshold", "Profile_Velocity"),
                    ("rpm", 0.229)),
    "Profile_Acceleration": ("rev/min²", 214.577),
    **dict.fromkeys(("PWM_Limit", "Goal_PWM", "Present_PWM"), ("%", 0.113)),
    "Bus_Watchdog": ("ms", 20.0), "Realtime_Tick": ("ms", 1.0)}
_DXL1_UNITS: Mapping[str, Unit] = {
    **_COMMON_UNITS, "Moving_Speed": ("rpm", 0.111), "Present_Velocity": ("rpm", 0.111),
    "Max_Torque": ("%", 0.1), "Torque_Limit": ("%", 0.1),
    "Present_Load": ("%", 100.0 / 1023)}  # 0..1023 is 0..100 % ("about 0.1 %")
_FEETECH_UNITS: Mapping[str, Unit] = {
    **_COMMON_UNITS, "Max_Torque_Limit": ("%", 0.1), "Torque_Limit": ("%", 0.1),
    "Goal_Time": ("ms", 1.0)}
_POSITIONS = ("Goal_Position", "Present_Position", "Min_Position_Limit", "Max_Position_Limit",
              "Homing_Offset", "Position_Trajectory")
_CURRENTS = ("Current_Limit", "Goal_Current", "Present_Current")


def _feetech_units(deg_per_tick: float) -> dict[str, Unit]:
    """Feetech units: speeds count position steps per second, acceleration 100 steps/s²."""
    return {**_FEETECH_UNITS, "Present_Velocity": ("°/s", deg_per_tick),
            "Goal_Speed": ("°/s", deg_per_tick), "Acceleration": ("°/s²", 100.0 * deg_per_tick)}


def _model(name: str, protocol: WireProtocol, model_number: int, deg_per_tick: float,
           tick_max: int, multi_turn: bool, bauds: Mapping[int, int], max_speed_dps: float,
           registers: Mapping[str, Register], units: Mapping[str, Unit],
           byteorder: Literal["little", "big"] = "little", ma_per_unit: float | None = None,
           ) -> ServoModel:
    """A ServoModel with its registers' units and read-only mappings (the table is shared
    by every caller)."""
    units = {**units, **dict.fromkeys(_POSITIONS, ("°", deg_per_tick))}
    if ma_per_unit is not None:
        units.update(dict.fromkeys(_CURRENTS, ("mA", ma_per_unit)))
    table = {n: r._replace(unit=units[n][0], step=units[n][1]) if n in units else r
             for n, r in registers.items()}
    return ServoModel(name, protocol, model_number, deg_per_tick, 0, tick_max, multi_turn,
                      MappingProxyType(dict(bauds)), max_speed_dps, byteorder,
                      MappingProxyType(table))


_X_TICK = 360.0 / 4096  # 0.0879°: 4096 pulses per revolution (e-Manual "Present Position")
_RPM = 6.0  # °/s per rpm


class _BuiltIn(Mapping[str, ServoModel]):
    """The built-in models by name, each one's table made the first time it is looked up:
    a gimbal has one or two models, and making all six takes longer than a command's start."""

    def __init__(self, makers: Mapping[str, Callable[[], ServoModel]]) -> None:
        self._makers = makers
        self._made: dict[str, ServoModel] = {}

    def __getitem__(self, name: str) -> ServoModel:
        model = self._made.get(name)
        if model is None:
            model = self._made[name] = self._makers[name]()
        return model

    def __iter__(self) -> Iterator[str]:
        return iter(self._makers)

    def __len__(self) -> int:
        return len(self._makers)


SERVO_MODELS: Mapping[str, ServoModel] = _BuiltIn({
    # e-Manual docs/en/dxl/x/xl430-w250.md: model 1060, no load 57 rpm @ 11.1 V.
    "XL430-W250": lambda: _model(
        "XL430-W250", "dynamixel2", 1060, _X_TICK, 4095, True, _X430_BAUDS, 57 * _RPM,
        _x_series(voltage=(60, 140), current_limit=None, velocity_limit=1023,
                  bauds=_X430_BAUDS, drive_mode_max=13, protocol_type=(1, 2),
                  indirect=28, second_indirect_bank=True, pwm_slope=False),
        _DXL2_UNITS),
    # e-Manual docs/en/dxl/x/xm430-w350.md: model 1020, no load 46 rpm @ 12 V,
    # Current Limit 0..1193 (2.69 mA).
    "XM430-W350": lambda: _model(
        "XM430-W350", "dynamixel2", 1020, _X_TICK, 4095, True, _X430_BAUDS, 46 * _RPM,
        _x_series(voltage=(95, 160), current_limit=1193, velocity_limit=1023,
                  bauds=_X430_BAUDS, drive_mode_max=13, protocol_type=(1, 2),
                  indirect=28, second_indirect_bank=True, pwm_slope=False),
        _DXL2_UNITS, ma_per_unit=2.69),
    # e-Manual docs/en/dxl/x/xl330-m288.md: model 1200, no load 103 rpm @ 5 V,
    # Current Limit 0..1750 (1 mA), Velocity Limit 0..2047, Protocol Type 2..22 (2.0,
    # S.BUS, iBUS, RC-PWM), 20 indirect items with data at 208 (firmware v52 on; the
    # SDK's xl330_m288.model for older firmware has the X430 layout, data at 224).
    "XL330-M288": lambda: _model(
        "XL330-M288", "dynamixel2", 1200, _X_TICK, 4095, True, _X330_BAUDS, 103 * _RPM,
        _x_series(voltage=(31, 70), current_limit=1750, velocity_limit=2047,
                  bauds=_X330_BAUDS, drive_mode_max=5, protocol_type=(2, 22),
                  indirect=20, second_indirect_bank=False, pwm_slope=True),
        _DXL2_UNITS, ma_per_unit=1.0),
    # e-Manual docs/en/dxl/ax/ax-12a.md: model 12, 0..1023 over 300°, no load 59 rpm
    # @ 12 V; no multi-turn mode (wheel mode only).
    "AX-12A": lambda: _model(
        "AX-12A", "dynamixel1", 12, 300.0 / 1024, 1023, False, _AX_BAUDS, 59 * _RPM,
        _ax12a_table(), _DXL1_UNITS),
    # Feetech STS3215 (servo-protocols.md §3.6; LeRobot MODEL_NUMBER_TABLE 777,
    # MODEL_RESOLUTION 4096): about 50 rpm @ 7 V (gimbal-controllers.md [STS]).
    # Step mode counts relative steps, so no absolute multi-turn range.
    "STS3215": lambda: _model(
        "STS3215", "feetech-sts", 777, _X_TICK, 4095, False, _FEETECH_BAUDS, 50 * _RPM,
        _sts3215_table(), _feetech_units(_X_TICK)),
    # Feetech SCS0009 (LeRobot MODEL_NUMBER_TABLE 1284, MODEL_RESOLUTION 1024;
    # big-endian words, servo-protocols.md §3.5): 0..1023 over 300°, 0.1 s/60° @ 6 V
    # per the vendor's product sheet (600 °/s; not confirmed against a datasheet).
    "SCS0009": lambda: _model(
        "SCS0009", "feetech-scs", 1284, 300.0 / 1024, 1023, False, _FEETECH_BAUDS, 600.0,
        _scs0009_table(), _feetech_units(300.0 / 1024), byteorder="big"),
})

if TYPE_CHECKING:
    MAX_SERVO_ID: int
    """The highest servo ID of any built-in family (each family's own: ``ServoModel.ids``)."""


def __getattr__(name: str) -> int:
    """``MAX_SERVO_ID``, worked out from every model's table when first asked for."""
    if name != "MAX_SERVO_ID":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    top = globals()["MAX_SERVO_ID"] = max(model.ids.stop - 1 for model in SERVO_MODELS.values())
    return top


def servo_model(name: str) -> ServoModel:
    """The model called ``name``, built in or of a family another package adds; ValueError
    naming it and listing the known models."""
    model = SERVO_MODELS.get(name) or _added_models().get(name)
    if model is None:
        known = ", ".join([*SERVO_MODELS, *_added_models()])
        raise ValueError(f"unknown servo model {name!r}; known models: {known}")
    return model


def wire_protocols(wanted: str = "") -> tuple[WireProtocol, ...]:
    """The protocols gimbalctl can speak: the built-in ones, and, when ``wanted`` is not one
    of them, those other packages add (looked up only then, to keep start-up fast)."""
    if wanted in PROTOCOLS:
        return PROTOCOLS
    return PROTOCOLS + tuple(name for name in plugins.backend_targets() if name not in PROTOCOLS)


def _added_models() -> dict[str, ServoModel]:
    """The models of the servo families other packages add (their backends' ``MODELS``)."""
    return {model.name: model for target in plugins.backend_targets().values()
            for model in getattr(plugins.load(target), "MODELS", ())}
