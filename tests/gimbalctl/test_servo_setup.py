"""Servo setup on the simulator: servos as they ship (ID 1, factory baud, 500 µs Return Delay
Time), unplugged but for the one the walk asks for, and the refusals that protect the bus."""

from __future__ import annotations

import math
import urllib.parse
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import pytest

from firmware_sim import state
from firmware_sim.bus import SimBus
from firmware_sim.servo import SimServo
from gimbalctl.bus import ServoBus, open_bus
from gimbalctl.config.models import WireProtocol, servo_model
from gimbalctl.config.rig import GimbalConfig, load_config
from gimbalctl.servo.identity import (
    factory_reset,
    find_servo,
    identify,
    reboot,
    set_baud,
    set_id,
    write_register,
)
from gimbalctl.servo.registers import Reading, Unlocked, dump, read_register, resolve_register
from gimbalctl.servo.setup import AxisSetup, position_limits, setup_axes

from .bus_rigs import RIGS, logged_frames, rig_config

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
LIMITS = (-60.0, 90.0)  # asymmetric, so the direction shows in the position limits
# Ticks per degree from the datasheets: X series and STS3215 4096 per turn, AX-12A and
# SCS0009 1024 over 300°.
TICKS_PER_DEG = {"dynamixel2": 4096 / 360, "dynamixel1": 1024 / 300, "feetech-sts": 4096 / 360,
                 "feetech-scs": 1024 / 300}
# Where a new servo answers (e-Manual X series and AX-12A; Feetech STS/SCS: 1 Mbps).
FACTORY_BAUD = {"dynamixel2": 57600, "dynamixel1": 1_000_000, "feetech-sts": 1_000_000,
                "feetech-scs": 1_000_000}


def factory(model: str, *, powered: bool = False, servo_id: int = 1,
            baudrate: int | None = None) -> SimServo:
    """A servo as it ships (unless told otherwise), unplugged unless ``powered``."""
    servo = SimServo(model, servo_id, baudrate)
    servo.powered = powered
    return servo


def save_rig(port: str, servos: Sequence[SimServo]) -> None:
    """Make ``servos`` the saved state of the sim:// bus behind ``port``."""
    state.save(sim_name(port), SimBus(servos))


def sim_name(port: str) -> str:
    return urllib.parse.urlsplit(port).netloc


def port(name: str = "rig", log: Path | None = None) -> str:
    return f"sim://{name}?timing=none" + (f"&log={log}" if log else "")


def config_for(protocol: WireProtocol, sim_port: str, models: Sequence[str] | None = None,
               ) -> GimbalConfig:
    return rig_config(protocol, sim_port, models=models, limits=LIMITS, timeout_ms=10,
                      retries=0)


@contextmanager
def opened(config: GimbalConfig) -> Iterator[tuple[ServoBus, list[SimServo]]]:
    """The bus of ``config`` and the simulated servos behind it."""
    with open_bus(config.bus) as bus:
        yield bus, state.open_link(sim_name(config.bus.port)).bus.servos


def only(servos: Sequence[SimServo], powered: SimServo | None) -> None:
    """Plug in ``powered`` alone."""
    for servo in servos:
        servo.powered = servo is powered


def expected_limits(config: GimbalConfig, index: int) -> tuple[int, int]:
    axis = config.axes[index]
    ends = [axis.zero_ticks + axis.direction * d * TICKS_PER_DEG[config.bus.protocol]
            for d in LIMITS]
    return math.ceil(min(ends) - 1e-9), math.floor(max(ends) + 1e-9)


def limits_of(servo: SimServo) -> tuple[int, int]:
    """The simulated servo's position limits (AX-12A: CW/CCW Angle Limit)."""
    names = (("CW_Angle_Limit", "CCW_Angle_Limit") if servo.model.has("CW_Angle_Limit")
             else ("Min_Position_Limit", "Max_Position_Limit"))
    low, high = (servo.read_item(n) for n in names)
    return low, high


def eeprom(servo: SimServo) -> object:
    """What survives a power cycle, and the torque: "nothing written" leaves both alone."""
    snapshot = servo.to_state()
    saved = str(snapshot["eeprom_saved"])
    return saved, str(snapshot["memory"])[:len(saved)], servo.read_item("Torque_Enable")


def walk(bus: ServoBus, config: GimbalConfig, sims: Sequence[SimServo],
         plug: Sequence[SimServo | None], said: list[str] | None = None,
         ) -> tuple[list[str], list[AxisSetup]]:
    """Run the walk, plugging in ``plug[n]`` alone before the n-th answer (Enter), then q."""
    queue = list(plug)
    prompts: list[str] = []

    def ask(prompt: str) -> str:
        prompts.append(prompt)
        if not queue:
            return "q"
        only(sims, queue.pop(0))
        return "\n"

    done = setup_axes(bus, config, ask, (said if said is not None else []).append)
    return prompts, done


@pytest.mark.parametrize("protocol", ["dynamixel2", "dynamixel1", "feetech-sts",
                                      "feetech-scs"])
def test_the_walk_sets_up_factory_servos_as_the_config_describes(protocol: WireProtocol) -> None:
    sims = [factory(model) for model in RIGS[protocol]]
    save_rig(port(), sims)
    config = config_for(protocol, port())
    with opened(config) as (bus, sims):
        prompts, done = walk(bus, config, sims, sims)
        assert [p.split()[3] for p in prompts] == ["pan", "tilt", "roll"]
        assert all("connect only the" in p for p in prompts)
        for servo in sims:
            servo.powered = True
        assert [(f.servo_id, f.model) for f in bus.scan(range(6))] == [
            (a.servo.id, a.servo.model) for a in config.axes]
    for n, (servo, axis) in enumerate(zip(sims, config.axes, strict=True)):
        assert servo.servo_id == axis.servo.id
        assert servo.baudrate == 1_000_000
        assert servo.read_item("Return_Delay_Time") == 0
        assert limits_of(servo) == expected_limits(config, n)
    assert [r.found.baudrate for r in done] == [FACTORY_BAUD[protocol]] * 3


def test_position_limits_stay_within_the_servos_turn() -> None:
    """A joint of exactly one turn (±180° about mid-range) ends a tick past the servo's
    last: its position limits are the whole turn, not a tick beyond, which the servo
    refuses."""
    for path in sorted(CONFIGS.glob("*.toml")):
        for axis in load_config(path).axes:
            model = axis.servo.servo_model
            if (ends := position_limits(axis)) is not None:
                assert model.tick_min <= ends[0] < ends[1] <= model.tick_max, path.name
    pan = load_config(CONFIGS / "pan-tilt-xl430.toml").axes[0]
    assert (pan.min_deg, pan.max_deg, pan.zero_ticks) == (-180.0, 180.0, 2048)
    assert position_limits(pan) == (0, 4095)


def test_a_second_walk_recognises_the_servos_and_writes_nothing(tmp_path: Path) -> None:
    sims = [factory(model) for model in RIGS["dynamixel2"]]
    save_rig(port(), sims)
    log = tmp_path / "bus.jsonl"
    first = config_for("dynamixel2", port())
    with opened(first) as (bus, sims):
        walk(bus, first, sims, sims)
    config = config_for("dynamixel2", port(log=log))
    with opened(config) as (bus, sims):
        said: list[str] = []
        _, done = walk(bus, config, sims, sims, said)
    assert [r.left_alone for r in done] == [True, True, True]
    assert [m for m in said if "left alone" in m] == [
        f"{name}: already set up, left alone" for name in ("pan", "tilt", "roll")]
    sent = logged_frames(log)
    assert sent and not [f for f in sent if f[7] == 0x03]  # P2 instruction byte: no Write


def test_the_walk_refuses_a_servo_already_set_up_as_another_axis() -> None:
    models = ["XM430-W350"] * 3
    save_rig(port(), [factory(model) for model in models])
    config = config_for("dynamixel2", port(), models)
    with opened(config) as (bus, sims):
        said: list[str] = []
        # pan set up; then pan is left plugged in instead of tilt; then tilt alone.
        prompts, done = walk(bus, config, sims, [sims[0], sims[0], sims[1]], said)
    assert "tilt: the servo connected is already set up as pan (ID 1): connect only the " \
           "tilt servo" in said
    assert "look again" in prompts[2]
    assert [r.axis for r in done] == ["pan", "tilt"]
    assert (sims[0].servo_id, sims[1].servo_id, sims[2].servo_id) == (1, 2, 1)


def test_the_walk_reports_a_missing_or_wrong_servo_and_asks_again() -> None:
    sims = [factory("XL430-W250", baudrate=1_000_000)]  # pan is an XM430-W350
    save_rig(port(), sims)
    config = config_for("dynamixel2", port())
    answers = iter(["", "", "s", "q"])
    prompts: list[str] = []
    said: list[str] = []

    def ask(prompt: str) -> str:
        prompts.append(prompt)
        answer = next(answers)
        only(servos, servos[0] if len(prompts) == 2 else None)
        return answer

    with opened(config) as (bus, servos):
        done = setup_axes(bus, config, ask, said.append, bauds=[1_000_000])
    assert done == []
    assert said[0] == "searching every ID at 1000000 baud"
    assert "pan: no servo answers at 1000000 baud: check its power and cable" in said
    assert "pan: the servo found is model XL430-W250, but pan's is XM430-W350" in said
    assert [p.split()[0] for p in prompts] == ["connect", "fix", "fix", "connect"]
    assert sims[0].read_item("Return_Delay_Time") == 250  # nothing written


def test_feetech_eeprom_is_unlocked_for_the_writes_and_locked_again() -> None:
    sims = [factory("STS3215") for _ in range(3)]
    for servo in sims:
        servo.poke_item("Lock", 1)  # locked: EEPROM writes would not survive power-off
    save_rig(port(), sims)
    config = config_for("feetech-sts", port())
    with opened(config) as (bus, sims):
        walk(bus, config, sims, sims)
    for servo, axis in zip(sims, config.axes, strict=True):
        assert servo.read_item("Lock") == 1
        servo.reboot()  # a power cycle keeps only what was written unlocked
        assert (servo.servo_id, servo.read_item("Return_Delay_Time")) == (axis.servo.id, 0)


def test_find_servo_searches_every_id_and_wants_the_servo_alone() -> None:
    model = servo_model("XM430-W350")
    save_rig(port(), [factory("XM430-W350", powered=True, servo_id=17, baudrate=1_000_000),
                      factory("XM430-W350", servo_id=30, baudrate=1_000_000)])
    config = config_for("dynamixel2", port())
    with opened(config) as (bus, sims):
        found = find_servo(bus, model, [1], [1_000_000])
        assert found is not None and (found.servo_id, found.model) == (17, "XM430-W350")
        sims[1].powered = True
        with pytest.raises(ValueError, match=r"several servos answer at 1000000 baud "
                                             r"\(IDs 17, 30\)"):
            find_servo(bus, model, [1], [1_000_000])


def test_find_servo_searches_the_whole_id_range_of_the_family() -> None:
    # Feetech IDs run to 253 (254 is the broadcast ID), one more than Protocol 2.0's.
    save_rig(port(), [factory("STS3215", powered=True, servo_id=253, baudrate=1_000_000)])
    with opened(config_for("feetech-sts", port())) as (bus, _):
        found = find_servo(bus, servo_model("STS3215"), [1], [1_000_000])
        assert found is not None and found.servo_id == 253
        assert [f.servo_id for f in bus.scan()] == [253]


@pytest.fixture
def two_servos() -> Iterator[tuple[ServoBus, list[SimServo]]]:
    """XM430-W350s at IDs 1 and 2, 1 Mbps, as set up."""
    save_rig(port(), [factory("XM430-W350", powered=True, servo_id=i, baudrate=1_000_000)
                      for i in (1, 2)])
    with opened(config_for("dynamixel2", port())) as (bus, sims):
        identify(bus, 1)
        yield bus, sims


def test_set_id_moves_the_servo_and_refuses_a_taken_or_invalid_id(
        two_servos: tuple[ServoBus, list[SimServo]]) -> None:
    bus, sims = two_servos
    before = eeprom(sims[0])
    with pytest.raises(ValueError, match="ID 2 is taken at 1000000 baud"):
        set_id(bus, 1, 2)
    with pytest.raises(ValueError, match=r"XM430-W350 ID: 253 is outside 0\.\.252"):
        set_id(bus, 1, 253)
    assert eeprom(sims[0]) == before
    found = set_id(bus, 1, 9)
    assert (found.servo_id, sims[0].servo_id) == (9, 9)


def test_set_baud_follows_the_servo_and_refuses_an_unsupported_or_clashing_baud(
        two_servos: tuple[ServoBus, list[SimServo]]) -> None:
    bus, sims = two_servos
    sims[1].poke_item("ID", 1)
    sims[1].poke_item("Baud_Rate", 1)  # another ID 1, at 57600
    before = eeprom(sims[0])
    with pytest.raises(ValueError, match="XM430-W350 does not support 500000 baud"):
        set_baud(bus, 1, 500_000)
    with pytest.raises(ValueError, match="ID 1 is taken at 57600 baud"):
        set_baud(bus, 1, 57600)
    assert eeprom(sims[0]) == before
    found = set_baud(bus, 1, 2_000_000)
    assert (found.baudrate, bus.baudrate, sims[0].baudrate) == (2_000_000,) * 3


def test_eeprom_writes_switch_torque_off_and_on_again(
        two_servos: tuple[ServoBus, list[SimServo]]) -> None:
    bus, sims = two_servos
    sims[0].poke_item("Torque_Enable", 1)  # the servo refuses EEPROM writes now
    change = write_register(bus, 1, "return_delay_time", 5)
    assert (change.before.value, change.after.value) == (250, 5)
    assert sims[0].read_item("Return_Delay_Time") == 5
    assert sims[0].read_item("Torque_Enable") == 1


def test_refused_writes_send_nothing(tmp_path: Path) -> None:
    log = tmp_path / "bus.jsonl"
    save_rig(port(), [factory("XM430-W350", powered=True, baudrate=1_000_000)])
    with opened(config_for("dynamixel2", port(log=log))) as (bus, sims):
        identify(bus, 1)
        sims[0].poke_item("Torque_Enable", 1)
        before = eeprom(sims[0])
        for spec, value, words in [("Present_Position", 0, "read-only"),
                                   ("Return_Delay_Time", 255, "outside 0..254"),
                                   ("@8:1", 9, "outside 0..7"),
                                   ("Goal_Velocity", 2000, "outside"),
                                   ("Moving_Speed", 1, "no register")]:
            with pytest.raises(ValueError, match=words):
                write_register(bus, 1, spec, value)
        assert eeprom(sims[0]) == before
    assert not [f for f in logged_frames(log) if f[7] == 0x03]


def test_registers_by_name_or_address() -> None:
    model = servo_model("XM430-W350")
    assert resolve_register(model, "Goal_Position") == "Goal_Position"
    assert resolve_register(model, "goal-position") == "Goal_Position"
    assert resolve_register(model, "@116:4") == "Goal_Position"
    assert resolve_register(model, "@0x74") == "Goal_Position"
    with pytest.raises(ValueError, match=r"no register at @116:2 \(Goal_Position is @116:4\)"):
        resolve_register(model, "@116:2")
    with pytest.raises(ValueError, match="expected @ADDRESS or @ADDRESS:SIZE"):
        resolve_register(model, "@goal")
    sts = servo_model("STS3215")
    assert resolve_register(sts, "@42:2") == "Goal_Position"  # Feetech's own layout


@pytest.mark.parametrize(("model", "name", "raw", "physical", "unit"), [
    # 4096 ticks per turn; 0.229 rpm; 0.1 V; 2 µs per unit; Baud Rate 3 = 1 Mbps;
    # 2.69 mA (e-Manual XM430-W350).
    ("XM430-W350", "Present_Position", 1024, 90.0, "°"),
    ("XM430-W350", "Present_Velocity", -10, -2.29, "rpm"),
    ("XM430-W350", "Present_Input_Voltage", 121, 12.1, "V"),
    ("XM430-W350", "Return_Delay_Time", 250, 500.0, "µs"),
    ("XM430-W350", "Baud_Rate", 3, 1_000_000.0, "baud"),
    ("XM430-W350", "Present_Current", 100, 269.0, "mA"),
    ("XM430-W350", "Present_Temperature", 40, 40.0, "°C"),
    # AX-12A: 1024 ticks over 300°, 0.111 rpm; Baud Rate 34 = 57600.
    ("AX-12A", "Goal_Position", 512, 150.0, "°"),
    ("AX-12A", "Moving_Speed", 100, 11.1, "rpm"),
    ("AX-12A", "Baud_Rate", 34, 57600.0, "baud"),
    # STS3215: speeds in steps/s of 4096 per turn; Baud Rate 4 = 115200 (FTServo sms_sts.py).
    ("STS3215", "Goal_Speed", 1024, 90.0, "°/s"),
    ("STS3215", "Baud_Rate", 4, 115200.0, "baud"),
])
def test_values_in_physical_units(model: str, name: str, raw: int, physical: float,
                                  unit: str) -> None:
    reading = Reading.of(servo_model(model), name, raw)
    assert reading.physical == pytest.approx(physical)
    assert reading.unit == unit


def test_a_register_without_a_unit_is_shown_raw() -> None:
    reading = Reading.of(servo_model("XM430-W350"), "Operating_Mode", 3)
    assert (reading.physical, reading.text()) == (None, "Operating_Mode = 3")
    assert Reading.of(servo_model("XM430-W350"), "Return_Delay_Time", 250).text() == \
        "Return_Delay_Time = 250 (500 µs)"


@pytest.mark.parametrize("model", ["XL330-M288", "STS3215", "AX-12A"])
def test_dump_reads_what_the_servo_holds(model: str) -> None:
    protocol = servo_model(model).protocol
    save_rig(port(), [factory(model, powered=True, servo_id=4, baudrate=1_000_000)])
    with opened(config_for(protocol, port())) as (bus, sims):
        identify(bus, 4)
        sims[0].poke_item("Return_Delay_Time", 7)
        readings, refused = dump(bus, 4)
        one = read_register(bus, 4, "Return_Delay_Time")
    by_name = {r.name: r for r in readings}
    assert set(by_name) | set(refused) == set(servo_model(model).registers)
    assert by_name["ID"].value == 4 and by_name["Return_Delay_Time"] == one
    assert one.value == 7 and one.physical == 14.0
    table = sims[0].model
    for name in refused:  # only items the simulated firmware does not have
        assert not table.has(name)
    for reading in readings:
        if table.has(reading.name) and reading.access == "RW":
            assert reading.value == sims[0].read_item(reading.name), reading.name


@pytest.mark.parametrize(("keep_id", "keep_baud", "where"), [
    (False, False, (1, 57600)), (True, False, (5, 57600)), (True, True, (5, 1_000_000))])
def test_protocol2_factory_reset_modes(keep_id: bool, keep_baud: bool,
                                       where: tuple[int, int]) -> None:
    servo = factory("XM430-W350", powered=True, servo_id=5, baudrate=1_000_000)
    servo.poke_item("Return_Delay_Time", 0)
    save_rig(port(), [servo])
    with opened(config_for("dynamixel2", port())) as (bus, sims):
        identify(bus, 5)
        found = factory_reset(bus, 5, keep_id=keep_id, keep_baud=keep_baud)
    assert (found.servo_id, found.baudrate) == where
    assert (sims[0].servo_id, sims[0].baudrate) == where
    assert sims[0].read_item("Return_Delay_Time") == 250


def test_factory_reset_refusals_leave_the_servo_alone() -> None:
    save_rig(port(), [factory("XM430-W350", powered=True, servo_id=5, baudrate=1_000_000),
                      factory("XM430-W350", powered=True)])  # a new servo at ID 1, 57600
    with opened(config_for("dynamixel2", port())) as (bus, sims):
        identify(bus, 5)
        before = eeprom(sims[0])
        with pytest.raises(ValueError, match="cannot keep the baud without the ID"):
            factory_reset(bus, 5, keep_baud=True)
        with pytest.raises(ValueError, match="cannot reset servo 5: ID 1 is taken at 57600"):
            factory_reset(bus, 5)
        assert eeprom(sims[0]) == before


def test_protocol1_resets_everything_and_feetech_cannot_reset() -> None:
    save_rig(port(), [factory("AX-12A", powered=True, servo_id=5, baudrate=57600)])
    with opened(config_for("dynamixel1", port())) as (bus, sims):
        bus.baudrate = 57600
        identify(bus, 5)
        with pytest.raises(ValueError, match=r"Protocol 1\.0 has one factory reset"):
            factory_reset(bus, 5, keep_id=True)
        assert sims[0].servo_id == 5
        found = factory_reset(bus, 5)
    assert (found.servo_id, found.baudrate, sims[0].baudrate) == (1, 1_000_000, 1_000_000)
    save_rig(port(), [factory("STS3215", powered=True, servo_id=5)])
    with opened(config_for("feetech-sts", port())) as (bus, sims):
        identify(bus, 5)
        with pytest.raises(ValueError, match="feetech-sts servos have no factory reset"):
            factory_reset(bus, 5)


def test_reboot_clears_a_latched_fault_where_the_protocol_has_it() -> None:
    save_rig(port(), [factory("XM430-W350", powered=True, baudrate=1_000_000)])
    with opened(config_for("dynamixel2", port())) as (bus, sims):
        identify(bus, 1)
        sims[0].raise_hardware_error("overheating")
        assert read_register(bus, 1, "Hardware_Error_Status").value == 0x04
        found = reboot(bus, 1)
        assert found.servo_id == 1
        assert read_register(bus, 1, "Hardware_Error_Status").value == 0
    save_rig(port(), [factory("AX-12A", powered=True)])
    with opened(config_for("dynamixel1", port())) as (bus, sims):
        identify(bus, 1)
        with pytest.raises(ValueError, match="dynamixel1 has no reboot instruction"):
            reboot(bus, 1)


def test_unlocked_restores_torque_when_a_write_fails() -> None:
    save_rig(port(), [factory("XM430-W350", powered=True, baudrate=1_000_000)])
    with opened(config_for("dynamixel2", port())) as (bus, sims):
        identify(bus, 1)
        sims[0].poke_item("Torque_Enable", 1)
        with pytest.raises(ValueError), Unlocked(bus, 1) as unlocked:
            unlocked.write("Return_Delay_Time", 300)  # the bus refuses it before sending
    assert sims[0].read_item("Torque_Enable") == 1


@pytest.mark.parametrize("model", ["XM430-W350", "STS3215"])
def test_torque_and_lock_come_back_where_the_servo_moved_to(model: str) -> None:
    protocol = servo_model(model).protocol
    servo = factory(model, powered=True, baudrate=1_000_000)
    servo.poke_item("Torque_Enable", 1)
    if servo.model.has("Lock"):
        servo.poke_item("Lock", 1)
    save_rig(port(), [servo])
    with opened(config_for(protocol, port())) as (bus, sims):
        identify(bus, 1)
        set_id(bus, 1, 6)
        found = set_baud(bus, 6, 115200)
        assert (found.servo_id, found.baudrate) == (6, 115200)
    moved = sims[0]
    assert moved.read_item("Torque_Enable") == 1
    if moved.model.has("Lock"):
        assert moved.read_item("Lock") == 1
    moved.reboot()  # what was written unlocked survives a power cycle
    assert (moved.servo_id, moved.baudrate) == (6, 115200)
