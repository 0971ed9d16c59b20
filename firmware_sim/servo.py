"""SimServo: one simulated servo — control-table memory, firmware rules, motion, faults.

The servo has no clock of its own: ``advance(dt)`` steps its physics, so every run is
deterministic.  Protocol framing lives in ``firmware_sim.protocols`` and dispatch in
``firmware_sim.bus``; this module only knows addresses, bytes and the firmware's rules.
"""

from __future__ import annotations

import math
from typing import Literal

from firmware_sim.models import Fault, Item, ModelSpec, baud_matches, model_by_name

PHYSICS_STEP_S = 0.001  # integration step of advance() while anything moves
STEADY_STEP_S = 1.0  # step while the motion is steady (see SimServo._steady)
AMBIENT_C = 25.0
# Simulation parameters (not datasheet facts): time to reach no-load speed at stall torque
# (sets the rotor inertia), heating at 100 % load, cooling time constant, and how long
# a load at 100 % must persist before the firmware flags an overload.
ACCEL_TIME_S = 0.05
HEAT_C_PER_S = 0.5
COOL_TAU_S = 300.0
OVERLOAD_TIME_S = 1.0
BACKDRIVE_FRICTION = 0.05  # fraction of stall torque needed to turn a torque-off horn
CLEAR_MULTI_TURN = bytes([0x01, 0x44, 0x58, 0x4C, 0x22])  # e-Manual "Clear (0x10)"

Request = Literal["ping", "read", "other"]
Mode = Literal["position", "extended", "velocity", "none"]
# Operating Mode register values (e-Manual X series "Operating Mode (11)"; Feetech "Mode (33)").
_DXL2_MODES: dict[int, Mode] = {3: "position", 4: "extended", 5: "extended", 1: "velocity"}
_FEETECH_MODES: dict[int, Mode] = {0: "position", 1: "velocity"}
# Goals bounded by a configured limit: outside it, Data Limit (e-Manual X series).
_GOAL_LIMITS = {"Goal_Velocity": "Velocity_Limit", "Goal_Current": "Current_Limit",
                "Goal_PWM": "PWM_Limit"}


class SimServo:
    """A servo of ``model`` with factory defaults, configured to ``servo_id``/``baudrate``."""

    def __init__(self, model: str, servo_id: int = 1, baudrate: int | None = None) -> None:
        self.model: ModelSpec = model_by_name(model)
        self.powered = True
        self.external_torque = 0.0  # N·m on the horn
        self.input_voltage = self.model.rated_voltage
        self._mem = bytearray(self.model.table_size)
        self._actual = self.model.ticks_per_rev / 2  # horn position in ticks, multi-turn
        self._velocity = 0.0  # ticks/s
        self._temperature = AMBIENT_C
        self._load = 0.0  # signed fraction of stall torque the motor delivers
        self._overload_s = 0.0
        self._clock_s = 0.0
        self._hw_errors = 0  # latched hardware error bits of this family
        self._target: float | None = None  # actual-position target of the current move
        self._vmax = self._amax = 0.0
        self._registered: tuple[int, bytes] | None = None
        self._load_defaults(keep=())
        self._set("ID", servo_id)
        if baudrate is not None:
            self._set("Baud_Rate", self.model.baud_index(baudrate))
        self._eeprom_saved = self._eeprom_image()
        self._boot()

    # ---- identity and link -------------------------------------------------------------

    @property
    def servo_id(self) -> int:
        """The current ID from the control table."""
        return self._get("ID")

    @property
    def baudrate(self) -> int:
        """The current baud from the control table."""
        return self.model.baud_rates[self._get("Baud_Rate")]

    @property
    def return_delay_s(self) -> float:
        """Return Delay Time in seconds (2 µs per unit on every supported family)."""
        return self._get("Return_Delay_Time") * 2e-6

    def hears(self, baudrate: int) -> bool:
        """Whether the servo is powered and its UART runs at ``baudrate``."""
        return self.powered and baud_matches(self.baudrate, baudrate)

    def answers(self, request: Request) -> bool:
        """Whether Status Return Level lets a unicast ``request`` be answered."""
        rules = self.model.rules
        level = self._get(rules.status_return_level)
        return (request == "ping" or (request == "read" and level >= rules.srl_read_min)
                or level >= rules.srl_all_min)

    def status_error(self, fault: Fault) -> int:
        """The status packet's error byte for ``fault`` in this family's encoding."""
        rules = self.model.rules
        if self.model.protocol == "dxl2":
            return int(fault) | (rules.alert_bit if self._hw_errors else 0)
        return rules.fault_bits.get(fault, 0) | self._hw_errors

    # ---- instructions --------------------------------------------------------------------

    def read(self, address: int, length: int) -> tuple[Fault, bytes]:
        """Read ``length`` bytes; addresses past the table are an Access fault."""
        self._publish()
        if length < 1 or address + length > len(self._mem):
            return Fault.ACCESS, b""
        return Fault.OK, bytes(self._mem[address : address + length])

    def write(self, address: int, data: bytes) -> Fault:
        """Write ``data`` at ``address`` under the firmware's rules; all or nothing."""
        items, fault = self._covered_items(address, data)
        if fault is not Fault.OK:
            return fault
        values = {item.name: item.from_raw(self._decode_raw(item, data[item.address - address :]))
                  for item in items}
        for item in items:
            fault = self._check(item, values[item.name])
            if fault is not Fault.OK:
                return fault
        self._mem[address : address + len(data)] = data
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
        self._load_defaults(keep)
        self._eeprom_saved = self._eeprom_image()
        self.reboot()
        return Fault.OK

    def clear(self, params: bytes) -> Fault:
        """Clear (0x10): bring a multi-turn position back within one turn; not while moving."""
        if params != CLEAR_MULTI_TURN:
            return Fault.DATA_RANGE
        if self._moving():
            return Fault.RESULT_FAIL
        self._actual %= self.model.ticks_per_rev
        self._target = None if self._target is None else self._actual
        self._publish()
        return Fault.OK

    def reboot(self) -> None:
        """As after a power cycle: RAM to defaults, errors cleared, saved EEPROM kept."""
        self._load_defaults(keep=())
        self._mem[: len(self._eeprom_saved)] = self._eeprom_saved
        self._hw_errors = 0
        self._overload_s = 0.0
        self._registered = None
        self._actual %= self.model.ticks_per_rev
        self._boot()

    # ---- simulation hooks ----------------------------------------------------------------

    def raise_hardware_error(self, kind: str) -> None:
        """Latch a hardware error as the firmware would (torque drops if in the shutdown mask)."""
        bits = self.model.rules.hardware_bits
        if kind not in bits:
            raise ValueError(f"{self.model.name} has no {kind!r} hardware error; it has "
                             f"{', '.join(bits)}")
        self._hw_errors |= bits[kind]
        if self._get(self.model.rules.shutdown_item) & bits[kind]:
            self._set("Torque_Enable", 0)
            self._target = None
        self._publish()

    def read_item(self, name: str) -> int:
        """The decoded value of item ``name``."""
        self._publish()
        return self._get(name)

    def poke_item(self, name: str, value: int) -> None:
        """Set ``name`` bypassing access rules (simulation set-up); present values move the
        horn, the present temperature heats it, and EEPROM values are kept over reboot."""
        item = self.model.item(name)
        if name == "Present_Position":
            self._actual = self._actual_from_present(value)
            self._target = None if self._target is None else self._actual
        elif name == "Present_Temperature":
            self._temperature = float(value)
        else:
            self._set(name, value)
            self._after_write({name: value})
            if item.eeprom:
                self._eeprom_saved = self._eeprom_image()
        self._publish()

    def advance(self, dt: float) -> None:
        """Run the physics for ``dt`` seconds: fine steps while accelerating, long ones
        while the motion is steady (hours of idle time cost little)."""
        remaining = dt
        while remaining > 1e-12:
            h = min(STEADY_STEP_S if self._steady() else PHYSICS_STEP_S, remaining)
            self._step(h)
            remaining -= h
        self._publish()

    def to_state(self) -> dict[str, object]:
        """A JSON-able snapshot from which ``from_state`` rebuilds this servo."""
        return {
            "model": self.model.name, "memory": self._mem.hex(),
            "eeprom_saved": self._eeprom_saved.hex(), "powered": self.powered,
            "external_torque": self.external_torque, "input_voltage": self.input_voltage,
            "actual": self._actual, "velocity": self._velocity, "temperature": self._temperature,
            "load": self._load, "overload_s": self._overload_s, "clock_s": self._clock_s,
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
        if (len(memory), len(eeprom)) != (len(servo._mem), len(servo._eeprom_saved)):
            raise ValueError(f"{servo.model.name} state has a {len(memory)}-byte control table; "
                             f"the model's is {len(servo._mem)} bytes")
        servo._mem, servo._eeprom_saved = memory, eeprom
        servo.powered = bool(d["powered"])
        servo.external_torque = _num(d["external_torque"])
        servo.input_voltage = _num(d["input_voltage"])
        servo._actual, servo._velocity = _num(d["actual"]), _num(d["velocity"])
        servo._temperature, servo._load = _num(d["temperature"]), _num(d["load"])
        servo._overload_s, servo._clock_s = _num(d["overload_s"]), _num(d["clock_s"])
        servo._hw_errors = int(_num(d["hw_errors"]))
        servo._target = None if d["target"] is None else _num(d["target"])
        servo._vmax, servo._amax = _num(d["vmax"]), _num(d["amax"])
        registered = d["registered"]
        if isinstance(registered, list):
            servo._registered = (int(registered[0]), bytes.fromhex(str(registered[1])))
        servo._publish()
        return servo

    # ---- control-table memory ------------------------------------------------------------

    def _decode_raw(self, item: Item, data: bytes) -> int:
        return int.from_bytes(data[: item.size], self.model.byte_order)

    def _get(self, name: str) -> int:
        item = self.model.item(name)
        return item.from_raw(self._decode_raw(item, bytes(self._mem[item.address :])))

    def _set(self, name: str, value: int) -> None:
        item = self.model.item(name)
        value = max(item.minimum, min(item.maximum, value))
        raw = item.to_raw(value).to_bytes(item.size, self.model.byte_order)
        self._mem[item.address : item.address + item.size] = raw

    def _first(self, *names: str) -> str:
        """The first of ``names`` this model has (item names differ between families)."""
        return next(n for n in names if self.model.has(n))

    def _eeprom_end(self) -> int:
        return min(i.address for i in self.model.items.values() if not i.eeprom)

    def _eeprom_image(self) -> bytes:
        return bytes(self._mem[: self._eeprom_end()])

    def _load_defaults(self, keep: tuple[str, ...]) -> None:
        kept = {name: self._get(name) for name in keep}
        for item in self.model.items.values():
            self._set(item.name, item.default)
        self._set("Model_Number", self.model.model_number)
        self._set(self._first("Firmware_Version", "Firmware_Major_Version"),
                  self.model.firmware_version)
        for name, value in kept.items():
            self._set(name, value)

    def _boot(self) -> None:
        """Power-on state: still horn, Goal Position = Present Position, torque off."""
        self._velocity = 0.0
        self._target = None
        self._publish()
        self._set("Goal_Position", self._get("Present_Position"))

    # ---- firmware rules ------------------------------------------------------------------

    def _covered_items(self, address: int, data: bytes) -> tuple[list[Item], Fault]:
        """The items a write covers; Access fault for undefined bytes, Length for partial."""
        if not data or address + len(data) > len(self._mem):
            return [], Fault.ACCESS
        items: list[Item] = []
        cursor, end = address, address + len(data)
        while cursor < end:
            item = self.model.item_at(cursor)
            if item is None:
                return [], Fault.ACCESS
            if cursor + item.size > end:
                return [], Fault.DATA_LENGTH
            items.append(item)
            cursor += item.size
        return items, Fault.OK

    def _check(self, item: Item, value: int) -> Fault:
        """The firmware's verdict on writing ``value`` to ``item``."""
        rules = self.model.rules
        if item.access == "R":
            return Fault.ACCESS
        if rules.eeprom_lock == "torque" and item.eeprom and self._get("Torque_Enable"):
            return Fault.ACCESS
        if (rules.eeprom_lock == "lock" and rules.lock_item and self._get(rules.lock_item)
                and (item.eeprom or item.name == rules.lock_item)):
            return Fault.ACCESS
        if not item.minimum <= value <= item.maximum:
            return Fault.DATA_RANGE
        if value not in self.model.choices.get(item.name, (value,)):
            return Fault.DATA_RANGE
        if item.name == "Torque_Enable" and value and self._shutdown_latched():
            return Fault.RESULT_FAIL
        if item.name == "Goal_Position":
            limits = self._position_limits()
            if limits is not None and not limits[0] <= value <= limits[1]:
                return Fault.DATA_LIMIT
        limit = _GOAL_LIMITS.get(item.name)
        if limit is not None and self.model.has(limit) and abs(value) > self._get(limit):
            return Fault.DATA_LIMIT
        return Fault.OK

    def _after_write(self, values: dict[str, int]) -> None:
        """Side effects of written items, in the firmware's order."""
        if "Operating_Mode" in values and self.model.has("Profile_Velocity"):
            self._set("Profile_Velocity", 0)
            self._set("Profile_Acceleration", 0)
        if any(self.model.item(n).eeprom for n in values):
            self._save_eeprom()
        positioning = self._get("Torque_Enable") and self._mode() in ("position", "extended")
        if "Torque_Enable" in values or "Operating_Mode" in values:
            self._target = None
            if positioning:
                self._start_move(self._get("Goal_Position"))
        elif "Goal_Position" in values and positioning:
            self._start_move(values["Goal_Position"])
        self._publish()

    def _save_eeprom(self) -> None:
        """Keep the EEPROM over power-off, unless a Feetech Lock register forbids it."""
        lock = self.model.rules.lock_item
        if self.model.rules.eeprom_lock != "unsaved" or lock is None or not self._get(lock):
            self._eeprom_saved = self._eeprom_image()

    def _shutdown_latched(self) -> bool:
        return bool(self._hw_errors & self._get(self.model.rules.shutdown_item))

    def _mode(self) -> Mode:
        """How the servo moves; modes it does not simulate (current, PWM, step) hold still."""
        if not self.model.has("Operating_Mode"):
            return "position"
        modes = _DXL2_MODES if self.model.protocol == "dxl2" else _FEETECH_MODES
        return modes.get(self._get("Operating_Mode"), "none")

    def _position_limits(self) -> tuple[int, int] | None:
        if self._mode() != "position":
            return None
        if self.model.has("CW_Angle_Limit"):
            return self._get("CW_Angle_Limit"), self._get("CCW_Angle_Limit")
        return self._get("Min_Position_Limit"), self._get("Max_Position_Limit")

    # ---- position transforms -------------------------------------------------------------

    def _offset(self) -> int:
        if not self.model.has("Homing_Offset"):
            return 0
        offset = self._get("Homing_Offset")
        if self.model.protocol == "dxl2" and self._mode() == "position" and abs(offset) > 1024:
            return 0  # e-Manual: ignored outside ±1024 in position mode
        return self.model.rules.offset_sign * offset

    def _mirror(self, ticks: float) -> float:
        """Drive Mode bit 0 (reverse): positions mirrored about the middle of one turn."""
        if self.model.has("Drive_Mode") and self._get("Drive_Mode") & 1:
            return self.model.ticks_per_rev - 1 - ticks
        return ticks

    def _present(self) -> float:
        return self._mirror(self._actual) + self._offset()

    def _actual_from_present(self, present: float) -> float:
        return self._mirror(present - self._offset())

    # ---- motion --------------------------------------------------------------------------

    def _speed_cap(self) -> float:
        """Ticks/s the servo can reach: datasheet no-load speed and Velocity Limit."""
        cap = self.model.no_load_speed
        if self.model.has("Velocity_Limit"):
            cap = min(cap, self._get("Velocity_Limit") * self.model.velocity_unit)
        return cap

    def _accel_cap(self) -> float:
        return self.model.no_load_speed / ACCEL_TIME_S

    def _start_move(self, goal: int) -> None:
        """Plan the profile limits of a move to ``goal`` (a present-position value)."""
        self._target = self._actual_from_present(goal)
        vmax, amax = self._speed_cap(), self._accel_cap()
        distance = abs(self._target - self._actual)
        unit = self.model.velocity_unit
        if self.model.has("Profile_Velocity"):
            pv, pa = self._get("Profile_Velocity"), self._get("Profile_Acceleration")
            if self._get("Drive_Mode") & 4:  # time-based: PV = total ms, PA = accel ms
                accel_s = min(pa, pv / 2) / 1000.0
                if pv:
                    vmax = min(vmax, distance / max(pv / 1000.0 - accel_s, 1e-9))
                    if accel_s:
                        amax = min(amax, vmax / accel_s)
            else:
                vmax = min(vmax, pv * unit) if pv else vmax
                amax = min(amax, pa * 214.577 / 3600.0 * self.model.ticks_per_rev) if pa else amax
        elif self.model.has("Moving_Speed"):
            speed = self._get("Moving_Speed")
            vmax = min(vmax, speed * unit) if speed else vmax
        else:  # Feetech: Goal_Speed (steps/s), Acceleration (100 steps/s²), Goal_Time (ms)
            speed, acc, time_ms = (self._get("Goal_Speed"), self._get("Acceleration"),
                                   self._get("Goal_Time"))
            if speed:
                vmax = min(vmax, abs(speed) * unit)
            elif time_ms:
                vmax = min(vmax, distance / (time_ms / 1000.0))
            amax = min(amax, acc * 100.0) if acc else amax
        self._vmax, self._amax = vmax, amax

    def _goal_velocity(self) -> float:
        """Velocity-mode goal in ticks/s, bounded by the speed the servo can reach."""
        goal = self._get(self._first("Goal_Velocity", "Goal_Speed")) * self.model.velocity_unit
        return max(-self._speed_cap(), min(self._speed_cap(), goal))

    def _motor_acceleration(self, h: float) -> float:
        """Acceleration (ticks/s²) the controller asks for over the next step ``h``."""
        mode = self._mode()
        v = self._velocity
        if mode == "velocity":
            goal_v = self._goal_velocity()
            amax = self._accel_cap()
            if self.model.has("Profile_Acceleration") and self._get("Profile_Acceleration"):
                amax = min(amax, self._get("Profile_Acceleration") * 214.577 / 3600.0
                           * self.model.ticks_per_rev)
            return max(-amax, min(amax, (goal_v - v) / h))
        if self._target is None or mode == "none":
            return max(-self._accel_cap(), min(self._accel_cap(), -v / h))
        d = self._target - self._actual
        v_des = math.copysign(min(self._vmax, math.sqrt(2.0 * self._amax * abs(d))), d)
        return max(-self._amax, min(self._amax, (v_des - v) / h))

    def _step(self, h: float) -> None:
        self._clock_s += h
        external = self.external_torque / self.model.stall_torque  # fraction of stall
        torque_on = bool(self._get("Torque_Enable"))
        v0 = self._velocity
        if torque_on and abs(external) <= 1.0:
            accel = self._motor_acceleration(h)
            v1 = v0 + accel * h
            x1 = self._actual + (v0 + v1) / 2.0 * h
            if self._target is not None and self._mode() != "velocity":
                d = self._target - self._actual
                if (self._target - x1) * d <= 0.0 or abs(self._target - x1) < 1e-6:
                    x1, v1 = self._target, 0.0
            self._load = (v1 - v0) / h / self._accel_cap() - external
        else:
            # Back-driven horn: torque beyond what holds it turns it along the speed line.
            hold = 1.0 if torque_on else BACKDRIVE_FRICTION
            excess = max(0.0, abs(external) - hold)
            v1 = math.copysign(excess * self.model.no_load_speed, external) if excess else 0.0
            x1 = self._actual + v1 * h
            self._load = -math.copysign(1.0, external) if torque_on else 0.0
        self._actual, self._velocity = x1, v1
        self._thermal_and_faults(h, torque_on)

    def _steady(self) -> bool:
        """Whether the motion is steady, so a long step integrates it exactly: the horn
        rests at its goal or turns at its goal velocity, or torque is off (the horn then
        turns at the speed the external torque sets).  Not while overloaded."""
        if not self._get("Torque_Enable"):
            return True
        if abs(self.external_torque) > self.model.stall_torque:  # back-driven, once latched
            return bool(self._hw_errors & self.model.rules.hardware_bits["overload"])
        mode = self._mode()
        if mode == "velocity":
            return abs(self._velocity - self._goal_velocity()) < 1e-9
        return not self._velocity and (mode == "none" or self._target in (None, self._actual))

    def _thermal_and_faults(self, h: float, torque_on: bool) -> None:
        load = max(-1.0, min(1.0, self._load))
        # First-order heating, solved exactly over the step so long steps stay accurate.
        steady = AMBIENT_C + HEAT_C_PER_S * load * load * COOL_TAU_S
        self._temperature = steady + (self._temperature - steady) * math.exp(-h / COOL_TAU_S)
        self._overload_s = self._overload_s + h if torque_on and abs(self._load) >= 1.0 else 0.0
        bits = self.model.rules.hardware_bits
        conditions = {
            "overload": self._overload_s > OVERLOAD_TIME_S,
            "overheating": self._temperature > self._get(
                self._first("Temperature_Limit", "Max_Temperature_Limit")),
            "voltage": not (self._get("Min_Voltage_Limit") / 10.0 <= self.input_voltage
                            <= self._get("Max_Voltage_Limit") / 10.0),
        }
        for kind, active in conditions.items():
            if active and not self._hw_errors & bits[kind]:
                self.raise_hardware_error(kind)

    def _moving(self) -> bool:
        threshold = (self._get("Moving_Threshold") if self.model.has("Moving_Threshold") else 1)
        return (abs(self._velocity) > threshold * self.model.velocity_unit
                or (self._target is not None and abs(self._target - self._actual) >= 0.5))

    def _publish(self) -> None:
        """Refresh the read-only registers from the physical state."""
        self._set("Present_Position", round(self._present()))
        sign = -1.0 if self.model.has("Drive_Mode") and self._get("Drive_Mode") & 1 else 1.0
        self._set(self._first("Present_Velocity", "Present_Speed"),
                  round(sign * self._velocity / self.model.velocity_unit))
        load = max(-1.0, min(1.0, self._load)) * sign
        if self.model.has("Present_Load"):
            self._set("Present_Load", round(load * 1000))
        if self.model.has("Present_Current") and self.model.current_unit_a:
            self._set("Present_Current",
                      round(load * self.model.stall_current / self.model.current_unit_a))
        self._set(self._first("Present_Input_Voltage", "Present_Voltage"),
                  round(self.input_voltage * 10))
        self._set("Present_Temperature", round(self._temperature))
        self._set("Moving", int(self._moving()))
        if self.model.has("Moving_Status"):  # bit 0 in position, bit 1 profile ongoing
            ongoing = self._target is not None and abs(self._target - self._actual) >= 0.5
            self._set("Moving_Status", 2 if ongoing else int(self._target is not None))
            # The motion follows its profile exactly, so the profile is the present motion.
            self._set("Position_Trajectory", self._get("Present_Position"))
            self._set("Velocity_Trajectory", self._get("Present_Velocity"))
        self._set(self._first("Registered_Instruction", "Registered"),
                  int(self._registered is not None))
        if self.model.rules.hardware_error_item:
            self._set(self.model.rules.hardware_error_item, self._hw_errors)
        if self.model.has("Realtime_Tick"):
            self._set("Realtime_Tick", int(self._clock_s * 1000) % 32768)


def _num(value: object) -> float:
    if not isinstance(value, int | float):
        raise ValueError(f"expected a number in servo state, got {value!r}")
    return float(value)
