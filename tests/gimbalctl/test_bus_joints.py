"""JointBus start-up: model checks, extended position mode, and multi-turn unwrapping."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from firmware_sim import rig, state
from firmware_sim.bus import SimBus
from gimbalctl import ConfigError
from gimbalctl.bus import JointBus
from gimbalctl.bus.joints import _turn_offset

from .bus_rigs import logged_frames, rig_config

MINUS_30_DEG = 4096 - round(30 / (360 / 4096))  # -30° read within one turn: 3755


def saved_rig(name: str, *, torque_on: bool = False) -> str:
    """A persisted sim bus whose pan servo rests at -30° (read as 3755 within one turn)."""
    servos = rig.parse_servos("1:XM430-W350,2:XM430-W350,3:XM430-W350")
    servos[0].poke_item("Present_Position", MINUS_30_DEG)
    if torque_on:
        servos[0].poke_item("Goal_Position", MINUS_30_DEG)
        servos[0].poke_item("Torque_Enable", 1)
    state.save(name, SimBus(servos))
    return f"sim://{name}?timing=none"


def test_multi_turn_axis_unwraps_into_its_range(tmp_path: Path) -> None:
    log = tmp_path / "bus.jsonl"
    port = saved_rig("unwrap") + f"&log={log}"
    config = rig_config("dynamixel2", port, models=("XM430-W350",) * 3, zero_ticks=0)
    assert [a.needs_multi_turn for a in config.axes] == [True, True, True]
    with JointBus.open(config) as joints:
        pan = joints.read_joints()[0]
        assert math.degrees(pan) == pytest.approx(-30.0, abs=0.05)
        assert joints.telemetry()[0].position_rad == pan
        link = state.open_link("unwrap")
        servo = link.bus.servo(1)
        assert servo is not None
        assert servo.read_item("Operating_Mode") == 4
        assert servo.read_item("Torque_Enable") == 0
        joints.write_joints((pan, 0.0, 0.0))
        assert servo.read_item("Goal_Position") == MINUS_30_DEG  # stays where it rests
    writes = [f for f in logged_frames(log) if f[7] == 0x03]
    addresses = {int.from_bytes(f[8:10], "little") for f in writes}
    assert addresses == {11}  # Operating_Mode, nothing else


def test_mode_switch_with_torque_on_is_refused_not_done(tmp_path: Path) -> None:
    """Switching to extended mode would need the torque off: the joint would drop."""
    log = tmp_path / "bus.jsonl"
    port = saved_rig("holding", torque_on=True) + f"&log={log}"
    config = rig_config("dynamixel2", port, models=("XM430-W350",) * 3, zero_ticks=0)
    with pytest.raises(ConfigError, match="needs extended position mode"):
        JointBus.open(config)
    assert [f for f in logged_frames(log) if f[7] == 0x03] == []  # nothing written


def test_single_turn_axis_is_left_in_position_mode(tmp_path: Path) -> None:
    port = saved_rig("single")
    with JointBus.open(rig_config("dynamixel2", port, models=("XM430-W350",) * 3)) as joints:
        servo = state.open_link("single").bus.servo(1)
        assert servo is not None
        assert servo.read_item("Operating_Mode") == 3
        assert math.degrees(joints.read_joints()[0]) == pytest.approx(
            (MINUS_30_DEG - 2048) * 360 / 4096)


@pytest.mark.parametrize(("reading", "turns"), [(3755, -1), (100, 0), (-4000, 1),
                                                (2 * 4096 + 10, -2)])
def test_turn_offset_picks_the_copy_in_range(reading: int, turns: int) -> None:
    axis = rig_config("dynamixel2", "unused", models=("XM430-W350",) * 3, zero_ticks=0,
                      limits=(-90.0, 90.0)).axes[0]
    assert _turn_offset(axis, reading) == turns * 4096


def test_single_turn_axis_outside_its_limits_reads_where_it_is() -> None:
    """No turn is added on a single-turn axis: 171° outside -90..30 reads 171°, not -189°."""
    port = saved_rig("outside")
    config = rig_config("dynamixel2", port, models=("XM430-W350",) * 3, limits=(-90.0, 30.0))
    assert not config.axes[0].needs_multi_turn
    with JointBus.open(config) as joints:
        servo = state.open_link("outside").bus.servo(1)
        assert servo is not None
        servo.poke_item("Present_Position", 3994)
        servo.poke_item("Goal_Position", 3994)
        assert math.degrees(joints.read_joints()[0]) == pytest.approx(
            (3994 - 2048) * 360 / 4096)
