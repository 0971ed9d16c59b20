"""SimServo: one simulated servo — the firmware's rules between its memory and its motor.

The control-table bytes live in ``firmware_sim.memory`` and the physics in
``firmware_sim.motor``; this module holds the firmware: what a write may change, what it
sets in motion, which faults it latches. The servo has no clock of its own: ``advance(dt)``
runs its physics (in closed form, at a cost independent of ``dt``), so every run is
deterministic. Protocol framing lives in ``firmware_sim.protocols`` and dispatch in
``firmware_sim.bus``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Literal, NamedTuple

from firmware_sim.memory import Memory
from firmware_sim.models import (
    FamilyRules,
    Fault,
    Item,
    ModelSpec,
    baud_matches,
    model_by_name,
)
from firmware_sim.motor import (
    ACCEL_TIME_S,
    BACKDRIVE_FRICTION,
    COOL_TAU_S,
    HEAT_C_PER_S,
    OVERLOAD_TIME_S,
    Drive,
    Event,
    Motor,
)

__all__ = ["ACCEL_TIME_S", "BACKDRIVE_FRICTION", "COOL_TAU_S", "HEAT_C_PER_S",
           "OVERLOAD_TIME_S", "Request", "SimServo"]

CLEAR_MULTI_TURN = bytes([0x01, 0x44, 0x58, 0x4C, 0x22])  # e-Manual "Clear (0x10)"
CALIBRATE_MIDPOINT = 128  # Feetech STS Torque_Enable command (memory table, address 40)
_FEETECH = ("feetech-sts", "feetech-scs")

Request = Literal["ping", "read", "other"]
Mode = Literal["position", "extended", "velocity", "none"]
# Operating Mode register values (e-Manual X series "Operating Mode (11)"; Feetech "Mode (33)").
_DYNAMIXEL2_MODES: dict[int, Mode] = {3: "position", 4: "extended", 5: "extended", 1: "velocity"}
_FEETECH_MODES: dict[int, Mode] = {0: "position", 1: "velocity"}
_NONE_LATCHED: frozenset[Event] = frozenset()
# Goals bounded by a configured limit: outside it, Data Limit (e-Manual X series).
_GOAL_LIMITS = {"Goal_Velocity": "Velocity_Limit", "Goal_Current": "Current_Limit",
                "Goal_PWM": "PWM_Limit"}


class _Table(NamedTuple):
    """What the firmware consults of its model on every instruction, worked out once per
    model: which items the control table has (names differ between families), the family's
    rules and the units."""

    rules: FamilyRules
    dynamixel2: bool  # Protocol 2.0: its status error encoding and Homing Offset rule
    feetech: bool  # Feetech: a goal position turns torque on
    modes: Mapping[int, Mode] | None  # Operating Mode values; None: no such item (position)
    velocity: str  # Present_Velocity or Present_Speed
    voltage: str  # Present_Input_Voltage or Present_Voltage
    registered: str  # Registered_Instruction or Registered
    temperature_limit: str
    goal_velocity: str | None  # Goal_Velocity or Goal_Speed
    position_limits: tuple[str, str]  # the Goal Position bounds in position mode
    goal_limits: Mapping[str, str]  # goal item -> the configured limit that bounds it
    eeprom: frozenset[str]  # names of the EEPROM items
    load: bool  # Present_Load
    current: bool  # Present_Current, with a current unit
    moving_status: bool
    realtime_tick: bool
    drive_mode: bool
    homing_offset: bool
    single_turn: bool  # Homing_Offset and Phase (Feetech STS): Phase bit 4 clear wraps
    moving_threshold: bool
    velocity_limit: bool
    profile: bool  # Profile_Velocity and Profile_Acceleration (X series)
    moving_speed: bool  # Moving_Speed (AX)
    velocity_unit: float  # ticks/s per unit
    no_load_speed: float  # ticks/s
    accel_cap: float  # ticks/s² at stall torque
    accel_unit: float  # ticks/s² per unit of Profile Acceleration (214.577 rev/min², e-Manual)
    stall_torque: float  # N·m

    @classmethod
    def of(cls, model: ModelSpec) -> _Table:
        """The table of ``model``, made once per model."""
        table = _TABLES.get(model.name)
        if table is None:
            table = _TABLES[model.name] = cls._build(model)
        return table

    @classmethod
    def _build(cls, model: ModelSpec) -> _Table:
        first, has = model.first, model.has
        modes = None if not has("Operating_Mode") else (
            _DYNAMIXEL2_MODES if model.protocol == "dynamixel2" else _FEETECH_MODES)
        return cls(
            rules=model.rules, dynamixel2=model.protocol == "dynamixel2",
            feetech=model.protocol in _FEETECH, modes=modes,
            velocity=first("Present_Velocity", "Present_Speed"),
            voltage=first("Present_Input_Voltage", "Present_Voltage"),
            registered=first("Registered_Instruction", "Registered"),
            temperature_limit=first("Temperature_Limit", "Max_Temperature_Limit"),
            goal_velocity=next((n for n in ("Goal_Velocity", "Goal_Speed") if has(n)), None),
            position_limits=("CW_Angle_Limit", "CCW_Angle_Limit") if has("CW_Angle_Limit")
            else ("Min_Position_Limit", "Max_Position_Limit"),
            goal_limits={goal: limit for goal, limit in _GOAL_LIMITS.items() if has(limit)},
            eeprom=frozenset(name for name, item in model.items.items() if item.eeprom),
            load=has("Present_Load"),
            current=has("Present_Current") and bool(model.current_unit_a),
            moving_status=has("Moving_Status"), realtime_tick=has("Realtime_Tick"),
            drive_mode=has("Drive_Mode"), homing_offset=has("Homing_Offset"),
            single_turn=has("Homing_Offset") and has("Phase"),
            moving_threshold=has("Moving_Threshold"), velocity_limit=has("Velocity_Limit"),
            profile=has("Profile_Velocity"), moving_speed=has("Moving_Speed"),
            velocity_unit=model.velocity_unit, no_load_speed=model.no_load_speed,
            accel_cap=model.no_load_speed / ACCEL_TIME_S,
            accel_unit=214.577 / 3600.0 * model.ticks_per_rev,
            stall_torque=model.stall_torque)


_TABLES: dict[str, _Table] = {}


class SimServo:
    """A servo of ``model`` with factory defaults, configured to ``servo_id``/``baudrate``."""

    def __init__(self, model: str, servo_id: int = 1, baudrate: int | None = None) -> None:
        self.model: ModelSpec = model_by_name(model)
        self._table = _Table.of(self.model)
        self._powered = True
        self._power_changes = 0
        self.returns_at: float | None = None  # wall-clock time an unpowered servo powers up
        self.external_torque = 0.0  # N·m on the horn
        self.input_voltage = self.model.rated_voltage
        self.mem = Memory(self.model, watched=("ID", "Baud_Rate"))
        # A new servo rests at the middle of its factory position range (2048 of 0-4095;
        # 512 of an AX-12A's 0-1023, whose 300° are not a whole turn).
        low, high = (self.model.item(n).default for n in self._table.position_limits)
        self.motor = Motor((low + high + 1) / 2)
        self._hw_errors = 0  # latched hardware error bits of this family
        self._target: float | None = None  # actual-position target of the current move
        self._vmax = self._amax = 0.0
        self._registered: tuple[int, bytes] | None = None
        self.mem.set("ID", servo_id)
        if baudrate is not None:
            self.mem.set("Baud_Rate", self.model.baud_index(baudrate))
        self.mem.save_eeprom()
        self._boot()

    # ---- identity and link -------------------------------------------------------------

    @property
    def servo_id(self) -> int:
        """The current ID from the control table."""
        return self.mem.get("ID")

    @property
    def baudrate(self) -> int:
        """The current baud from the control table."""
        return self.model.baud_rates[self.mem.get("Baud_Rate")]

    @property
    def return_delay_s(self) -> float:
        """Return Delay Time in seconds (2 µs per unit on every supported family)."""
        return self.mem.get("Return_Delay_Time") * 2e-6

    @property
    def powered(self) -> bool:
        """Whether the servo has power (an unpowered one hears nothing)."""
        return self._powered

    @powered.setter
    def powered(self, on: bool) -> None:
        self._powered = on
        self._power_changes += 1

    @property
    def link_changes(self) -> int:
        """A count that moves whenever the servo's power, ID or baud may have changed: what
        it hears stays the same until then (a bus keeps its listeners that long)."""
        return self._power_changes + self.mem.watched_changes

    def hears(self, baudrate: int) -> bool:
        """Whether the servo is powered and its UART runs at ``baudrate``."""
        return self.powered and baud_matches(self.baudrate, baudrate)

    def answers(self, request: Request) -> bool:
        """Whether Status Return Level lets a unicast ``request`` be answered."""
        rules = self._table.rules
        level = self.mem.get(rules.status_return_level)
        return (request == "ping" or (request == "read" and level >= rules.srl_read_min)
                or level >= rules.srl_all_min)

    def status_error(self, fault: Fault) -> int:
        """The status packet's error byte for ``fault`` in this family's encoding."""
        rules = self._table.rules
        if self._table.dynamixel2:
            return int(fault) | (rules.alert_bit if self._hw_errors else 0)
        return rules.fault_bits.get(fault, 0) | self._hw_errors

    # ---- instructions --------------------------------------------------------------------

    def read(self, address: int, length: int) -> tuple[Fault, bytes]:
        """Read ``length`` bytes; addresses past the table are an Access fault. An
        Indirect Data byte reads the byte its Indirect Address names."""
        self._publish()
        if length < 1 or address + length > len(self.mem.data):
            return Fault.ACCESS, b""
        targets = self._targets(address, length)
        if targets is None:
            return Fault.OK, bytes(self.mem.data[address : address + length])
        return Fault.OK, bytes(self.mem.data[a] for a in targets)

    def _targets(self, address: int, length: int) -> list[int] | None:
        """The addresses ``length`` bytes from ``address`` stand for, if any of them is an
        Indirect Data byte; None if they all stand for themselves."""
        banks = self.model.indirect
        end = address + length
        if not banks or not any(address < data + count and data < end
                                for _, data, count in banks):
            return None
        targets = list(range(address, end))
        for n, a in enumerate(targets):
            name = self.model.indirect_address_item(a)
            targets[n] = a if name is None else self.mem.get(name)
        return targets

    def write(self, address: int, data: bytes) -> Fault:
        """Write ``data`` at ``address`` under the firmware's rules, all or nothing; bytes
        written to Indirect Data go to the addresses their Indirect Address items name."""
        targets = self._targets(address, len(data)) if self.model.indirect else None
        if targets is None:
            return self._write_direct(address, data)
        runs: list[tuple[int, bytearray]] = []
        for target, byte in zip(targets, data, strict=True):
            if runs and runs[-1][0] + len(runs[-1][1]) == target:
                runs[-1][1].append(byte)
            else:
                runs.append((target, bytearray([byte])))
        for start, run in runs:
            fault = self._write_direct(start, bytes(run))
            if fault is not Fault.OK:
                return fault
        return Fault.OK

    def _write_direct(self, address: int, data: bytes) -> Fault:
        """Write ``data`` at ``address`` itself under the firmware's rules."""
        mem = self.mem
        items, fault = mem.covered_items(address, data)
        if fault is not Fault.OK:
            return fault
        values: dict[str, int] = {}
        for item in items:
            value = values[item.name] = mem.decode(item, data[item.address - address :])
            fault = self._check(item, value)
            if fault is not Fault.OK:
                return fault
        calibrate = values.get("Torque_Enable") == CALIBRATE_MIDPOINT
        torque_before = mem.get("Torque_Enable") if calibrate else 0
        mem.write(address, data)
        if calibrate:
            mem.set("Torque_Enable", torque_before)  # a command, not a torque state
            del values["Torque_Enable"]
            values["Homing_Offset"] = self._calibrate_midpoint()
        self._after_write(values)
        return Fault.OK

    def reg_write(self, address: int, data: bytes) -> Fault:
        """Keep a write until Action (validated then, as the firmware executes it then)."""
        self._registered = (address, bytes(data))
        self._publish()
        return Fault.OK

    def action(self) -> Fault:
        """Execute the registered write; Instruction fault if there is none."""
        if self._registered is None:
            return Fault.INSTRUCTION
        address, data = self._registered
        self._registered = None
        fault = self.write(address, data)
        self._publish()
        return fault

    def factory_reset(self, option: int = 0xFF) -> Fault:
        """Restore factory defaults (0xFF all, 0x01 all but ID, 0x02 all but ID and baud)."""
        keep = {0xFF: (), 0x01: ("ID",), 0x02: ("ID", "Baud_Rate")}.get(option)
        if keep is None:
            return Fault.DATA_RANGE
        self.mem.load_defaults(keep)
        self.mem.save_eeprom()
        self.reboot()
        return Fault.OK

    def clear(self, params: bytes) -> Fault:
        """Clear (0x10): bring a multi-turn position back within one turn; not while moving."""
        if params != CLEAR_MULTI_TURN:
            return Fault.DATA_RANGE
        if self._moving():
            return Fault.RESULT_FAIL
        self.motor.position %= self.model.ticks_per_rev
        self._target = None if self._target is None else self.motor.position
        self._publish()
        return Fault.OK

    def reboot(self) -> None:
        """As after a power cycle: RAM to defaults, errors cleared, saved EEPROM kept."""
        self.mem.restore_eeprom()
        self._hw_errors = 0
        self.motor.overload_s = 0.0
        self._registered = None
        self.motor.position %= self.model.ticks_per_rev
        self._boot()

    # ---- simulation hooks ----------------------------------------------------------------

    def power_off(self, until: float | None = None) -> None:
        """Cut the servo's power (it falls silent), until the wall-clock time ``until``."""
        self.powered, self.returns_at = False, until

    def power_on(self) -> None:
        """Power returns: the firmware starts afresh."""
        self.powered, self.returns_at = True, None
        self.reboot()

    def raise_hardware_error(self, kind: str) -> None:
        """Latch a hardware error as the firmware would (torque drops if in the shutdown mask)."""
        rules = self._table.rules
        bits = rules.hardware_bits
        if kind not in bits:
            raise ValueError(f"{self.model.name} has no {kind!r} hardware error; it has "
                             f"{', '.join(bits)}")
        self._hw_errors |= bits[kind]
        if self.mem.get(rules.shutdown_item) & bits[kind]:
            self.mem.set("Torque_Enable", 0)
            self._target = None
        self._publish()

    def read_item(self, name: str) -> int:
        """The decoded value of item ``name``."""
        self._publish()
        return self.mem.get(name)

    def poke_item(self, name: str, value: int) -> None:
        """Set ``name`` bypassing access rules (simulation set-up); present values move the
        horn, the present temperature heats it, and EEPROM values are kept over reboot."""
        item = self.model.item(name)
        if name == "Present_Position":
            self.motor.position = self._actual_from_present(value)
            self._target = None if self._target is None else self.motor.position
        elif name == "Present_Temperature":
            self.motor.temperature = float(value)
        else:
            self.mem.set(name, value)
            self._after_write({name: value})
            if item.eeprom:
                self.mem.save_eeprom()
        self._publish()

    def advance(self, dt: float) -> None:
        """Run the physics for ``dt`` seconds, in closed form: the cost is a few phases of
        motion and the faults that fall in them, however long ``dt`` is. The present-value
        registers are brought up to date when they are read, not here."""
        remaining, motor = dt, self.motor
        limit = float(self.mem.get(self._table.temperature_limit))
        while remaining > 0.0:
            self._check_voltage()
            ran, event = motor.run(remaining, self._drive(), limit, self._latched())
            remaining -= ran
            if event is None:
                break
            self.raise_hardware_error(event)

    def to_state(self) -> dict[str, object]:
        """A JSON-able snapshot from which ``from_state`` rebuilds this servo."""
        self._publish()
        return {
            "model": self.model.name, "memory": self.mem.data.hex(),
            "eeprom_saved": self.mem.eeprom_saved.hex(), "powered": self.powered,
            "returns_at": self.returns_at,
            "external_torque": self.external_torque, "input_voltage": self.input_voltage,
            "actual": self.motor.position, "velocity": self.motor.velocity,
            "temperature": self.motor.temperature, "load": self.motor.load,
            "overload_s": self.motor.overload_s, "clock_s": self.motor.clock_s,
            "hw_errors": self._hw_errors, "target": self._target, "vmax": self._vmax,
            "amax": self._amax,
            "registered": None if self._registered is None
            else [self._registered[0], self._registered[1].hex()],
        }

    @classmethod
    def from_state(cls, d: dict[str, object]) -> SimServo:
        """Rebuild a servo from ``to_state`` output."""
        servo = cls(str(d["model"]))
        memory, eeprom = bytearray.fromhex(str(d["memory"])), bytes.fromhex(str(d["eeprom_saved"]))
        if len(memory) > len(servo.mem.data) or len(eeprom) > len(servo.mem.eeprom_saved):
            raise ValueError(f"{servo.model.name} state has a {len(memory)}-byte control table; "
                             f"the model's is {len(servo.mem.data)} bytes")
        # A state saved before the table grew: the new items start at their defaults.
        servo.mem.load(memory)
        servo.mem.eeprom_saved = eeprom + servo.mem.eeprom_saved[len(eeprom) :]
        servo.powered = bool(d["powered"])
        returns_at = d.get("returns_at")
        servo.returns_at = None if returns_at is None else _num(returns_at)
        servo.external_torque = _num(d["external_torque"])
        servo.input_voltage = _num(d["input_voltage"])
        motor = servo.motor
        motor.position, motor.velocity = _num(d["actual"]), _num(d["velocity"])
        motor.temperature, motor.load = _num(d["temperature"]), _num(d["load"])
        motor.overload_s, motor.clock_s = _num(d["overload_s"]), _num(d["clock_s"])
        servo._hw_errors = int(_num(d["hw_errors"]))
        servo._target = None if d["target"] is None else _num(d["target"])
        servo._vmax, servo._amax = _num(d["vmax"]), _num(d["amax"])
        registered = d["registered"]
        if isinstance(registered, list):
            servo._registered = (int(_num(registered[0])), bytes.fromhex(str(registered[1])))
        servo._publish()
        return servo

    def _boot(self) -> None:
        """Power-on state: still horn, Goal Position = Present Position, torque off."""
        self.motor.stop()
        self._target = None
        self._publish()
        self.mem.set("Goal_Position", self.mem.get("Present_Position"))

    # ---- firmware rules ------------------------------------------------------------------

    def _check(self, item: Item, value: int) -> Fault:
        """The firmware's verdict on writing ``value`` to ``item``."""
        table, mem, name = self._table, self.mem, item.name
        rules = table.rules
        if item.access == "R":
            return Fault.ACCESS
        if item.eeprom and rules.eeprom_lock == "torque" and mem.get("Torque_Enable"):
            return Fault.ACCESS
        if (rules.eeprom_lock == "lock" and rules.lock_item and mem.get(rules.lock_item)
                and (item.eeprom or name == rules.lock_item)):
            return Fault.ACCESS
        if not item.minimum <= value <= item.maximum:
            return Fault.DATA_RANGE
        choices = self.model.choices.get(name)
        if choices is not None and value not in choices:
            return Fault.DATA_RANGE
        if name == "Torque_Enable" and value in (1, 2) and self._shutdown_latched():
            return Fault.RESULT_FAIL
        if name == "Goal_Position":
            limits = self._position_limits()
            if limits is not None and not limits[0] <= value <= limits[1]:
                return Fault.DATA_LIMIT
        limit = table.goal_limits.get(name)
        if limit is not None and abs(value) > mem.get(limit):
            return Fault.DATA_LIMIT
        return Fault.OK

    def _after_write(self, values: dict[str, int]) -> None:
        """Side effects of written items, in the firmware's order."""
        table, mem = self._table, self.mem
        if "Operating_Mode" in values and table.profile:
            mem.set("Profile_Velocity", 0)
            mem.set("Profile_Acceleration", 0)
        if not table.eeprom.isdisjoint(values):
            self._save_eeprom()
        goal = values.get("Goal_Position")
        if (goal is not None and table.feetech and not mem.get("Torque_Enable")
                and not self._shutdown_latched()):
            mem.set("Torque_Enable", 1)  # Feetech: a goal turns torque on by itself
        if "Torque_Enable" in values or "Operating_Mode" in values:
            self._target = None
            if self._positioning():
                self._start_move(mem.get("Goal_Position"))
        elif goal is not None and self._positioning():
            self._start_move(goal)
        # The present values are published when they are read, not here.

    def _save_eeprom(self) -> None:
        """Keep the EEPROM over power-off, unless a Feetech Lock register forbids it."""
        rules = self._table.rules
        lock = rules.lock_item
        if rules.eeprom_lock != "unsaved" or lock is None or not self.mem.get(lock):
            self.mem.save_eeprom()

    def _torque_on(self) -> bool:
        """Whether the motor drives the horn (Feetech 2, damping, lets it turn)."""
        return self.mem.get("Torque_Enable") == 1

    def _positioning(self) -> bool:
        """Whether the motor drives the horn to the Goal Position."""
        return self._torque_on() and self._mode() in ("position", "extended")

    def _calibrate_midpoint(self) -> int:
        """Feetech Torque_Enable = 128: the Homing Offset that makes the present position
        2048, the middle of the turn (the SDK's CalibrationOfs); returns it."""
        turn = round(self.model.ticks_per_rev)
        offset = (round(self._mirror(self.motor.position)) - turn // 2) % turn
        offset = offset - turn if offset > turn // 2 else offset
        self.mem.set("Homing_Offset", offset)
        return self.mem.get("Homing_Offset")

    def _shutdown_latched(self) -> bool:
        return bool(self._hw_errors & self.mem.get(self._table.rules.shutdown_item))

    def _mode(self) -> Mode:
        """How the servo moves; modes it does not simulate (current, PWM, step) hold still."""
        modes = self._table.modes
        if modes is None:
            return "position"
        return modes.get(self.mem.get("Operating_Mode"), "none")

    def _position_limits(self) -> tuple[int, int] | None:
        if self._mode() != "position":
            return None
        low, high = self._table.position_limits
        return self.mem.get(low), self.mem.get(high)

    # ---- position transforms -------------------------------------------------------------

    def _offset(self) -> int:
        table = self._table
        if not table.homing_offset:
            return 0
        offset = self.mem.get("Homing_Offset")
        if table.dynamixel2 and abs(offset) > 1024 and self._mode() == "position":
            return 0  # e-Manual: ignored outside ±1024 in position mode
        return table.rules.offset_sign * offset

    def _mirror(self, ticks: float) -> float:
        """Drive Mode bit 0 (reverse): positions mirrored about the middle of one turn."""
        if self._table.drive_mode and self.mem.get("Drive_Mode") & 1:
            return self.model.ticks_per_rev - 1 - ticks
        return ticks

    def _single_turn_wrap(self) -> bool:
        """Feetech STS with Phase bit 4 clear reports positions within one turn, 0..4095."""
        return self._table.single_turn and not self.mem.get("Phase") & 0x10

    def _present(self) -> int:
        present = round(self._mirror(self.motor.position) + self._offset())
        return present % round(self.model.ticks_per_rev) if self._single_turn_wrap() else present

    def _actual_from_present(self, present: float) -> float:
        actual = self._mirror(present - self._offset())
        return actual % self.model.ticks_per_rev if self._single_turn_wrap() else actual

    # ---- motion --------------------------------------------------------------------------

    def _speed_cap(self) -> float:
        """Ticks/s the servo can reach: datasheet no-load speed and Velocity Limit."""
        table = self._table
        cap = table.no_load_speed
        if table.velocity_limit:
            cap = min(cap, self.mem.get("Velocity_Limit") * table.velocity_unit)
        return cap

    def _start_move(self, goal: int) -> None:
        """Plan the profile limits of a move to ``goal`` (a present-position value)."""
        table, mem = self._table, self.mem
        self._target = target = self._actual_from_present(goal)
        vmax, amax = self._speed_cap(), table.accel_cap
        distance = abs(target - self.motor.position)
        unit = table.velocity_unit
        if table.profile:
            pv, pa = mem.get("Profile_Velocity"), mem.get("Profile_Acceleration")
            if mem.get("Drive_Mode") & 4:  # time-based: PV = total ms, PA = accel ms
                accel_s = min(pa, pv / 2) / 1000.0
                if pv:
                    vmax = min(vmax, distance / max(pv / 1000.0 - accel_s, 1e-9))
                    if accel_s:
                        amax = min(amax, vmax / accel_s)
            else:
                vmax = min(vmax, pv * unit) if pv else vmax
                amax = min(amax, pa * table.accel_unit) if pa else amax
        elif table.moving_speed:
            speed = mem.get("Moving_Speed") & 0x3FF  # bit 10 is wheel-mode direction
            vmax = min(vmax, speed * unit) if speed else vmax
        else:  # Feetech: Goal_Speed (steps/s), Acceleration (100 steps/s²), Goal_Time (ms)
            speed, acc, time_ms = mem.get("Goal_Speed"), mem.get("Acceleration"), mem.get(
                "Goal_Time")
            if speed:
                vmax = min(vmax, abs(speed) * unit)
            elif time_ms:
                vmax = min(vmax, distance / (time_ms / 1000.0))
            amax = min(amax, acc * 100.0) if acc else amax
        self._vmax, self._amax = vmax, amax

    def _goal_velocity(self, cap: float) -> float:
        """Velocity-mode goal in ticks/s, bounded by the speed the servo can reach, ``cap``."""
        table = self._table
        if table.goal_velocity is None:
            raise KeyError(f"{self.model.name} has no goal velocity item")
        goal = self.mem.get(table.goal_velocity) * table.velocity_unit
        return max(-cap, min(cap, goal))

    def _drive(self) -> Drive:
        """What the firmware asks of the motor now."""
        table = self._table
        mode = self._mode()
        torque = self._torque_on()
        external = self.external_torque / table.stall_torque
        if mode == "velocity":
            amax = table.accel_cap
            if table.profile:
                pa = self.mem.get("Profile_Acceleration")
                if pa:
                    amax = min(amax, pa * table.accel_unit)
            cap = self._speed_cap()
            return Drive(torque, None, self._goal_velocity(cap), cap, amax, table.accel_cap,
                         table.no_load_speed, external)
        target = None if mode == "none" else self._target
        return Drive(torque, target, None, self._vmax, self._amax, table.accel_cap,
                     table.no_load_speed, external)

    def _latched(self) -> frozenset[Event]:
        if not self._hw_errors:
            return _NONE_LATCHED
        bits = self._table.rules.hardware_bits
        return frozenset(kind for kind in ("overload", "overheating")
                         if self._hw_errors & bits[kind])

    def _check_voltage(self) -> None:
        """Latch a voltage error while the supply is outside the configured limits."""
        bit = self._table.rules.hardware_bits["voltage"]
        low = self.mem.get("Min_Voltage_Limit") / 10.0
        high = self.mem.get("Max_Voltage_Limit") / 10.0
        if not low <= self.input_voltage <= high and not self._hw_errors & bit:
            self.raise_hardware_error("voltage")

    def _moving(self) -> bool:
        threshold = self.mem.get("Moving_Threshold") if self._table.moving_threshold else 1
        return (abs(self.motor.velocity) > threshold * self._table.velocity_unit
                or (self._target is not None and abs(self._target - self.motor.position) >= 0.5))

    def _publish(self) -> None:
        """Refresh the read-only registers from the physical state."""
        table, mem, motor = self._table, self.mem, self.motor
        present = self._present()
        mem.set("Present_Position", present)
        reverse = table.drive_mode and mem.get("Drive_Mode") & 1
        sign = -1.0 if reverse else 1.0
        velocity = round(sign * motor.velocity / table.velocity_unit)
        mem.set(table.velocity, velocity)
        load = max(-1.0, min(1.0, motor.load)) * sign
        if table.load:
            mem.set("Present_Load", round(load * 1000))
        if table.current:
            mem.set("Present_Current",
                    round(load * self.model.stall_current / self.model.current_unit_a))
        mem.set(table.voltage, round(self.input_voltage * 10))
        mem.set("Present_Temperature", round(motor.temperature))
        mem.set("Moving", int(self._moving()))
        if table.moving_status:  # bit 0 in position, bit 1 profile ongoing
            ongoing = self._target is not None and abs(self._target - motor.position) >= 0.5
            mem.set("Moving_Status", 2 if ongoing else int(self._target is not None))
            # The motion follows its profile exactly, so the profile is the present motion.
            mem.set("Position_Trajectory", mem.get("Present_Position"))
            mem.set("Velocity_Trajectory", mem.get(table.velocity))
        mem.set(table.registered, int(self._registered is not None))
        if table.rules.hardware_error_item:
            mem.set(table.rules.hardware_error_item, self._hw_errors)
        if table.realtime_tick:
            mem.set("Realtime_Tick", int(motor.clock_s * 1000) % 32768)


def _num(value: object) -> float:
    """A finite number from a saved state; ValueError naming what was there instead."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"expected a finite number in servo state, got {value!r}")
    return float(value)
