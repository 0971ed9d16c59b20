"""Rigs from a gimbalctl config file and from a ``servos=`` spec."""

from __future__ import annotations

from pathlib import Path

import pytest

from firmware_sim import rig

CONFIG = """
name = "two axes"
[bus]
protocol = "dynamixel2"
port = "sim://x"
baudrate = 57600
[[axes]]
name = "pan"
axis = "z"
servo = { id = 4, model = "XL430-W250" }
[[axes]]
name = "tilt"
axis = "y"
servo = { id = 9, model = "XM430-W350" }
"""


def test_rig_from_config(tmp_path: Path) -> None:
    path = tmp_path / "gimbal.toml"
    path.write_text(CONFIG)
    servos, baudrate = rig.rig_from_config(path)
    assert baudrate == 57600
    assert [(s.servo_id, s.model.name, s.baudrate, s.return_delay_s) for s in servos] == [
        (4, "XL430-W250", 57600, 0.0), (9, "XM430-W350", 57600, 0.0)]


@pytest.mark.parametrize(("change", "named"), [
    (('id = 9, model = "XM430-W350"', 'model = "XM430-W350"'), r"axes\[1\]\.servo"),
    (("baudrate = 57600", 'baudrate = "fast"'), "bus.baudrate"),
    (('"XM430-W350"', '"XM999"'), r"axes\[1\]\.servo: unknown servo model 'XM999'"),
    (("baudrate = 57600", "baudrate = 12345"), r"axes\[0\]\.servo: .*12345"),
])
def test_config_errors_are_named(tmp_path: Path, change: tuple[str, str], named: str) -> None:
    path = tmp_path / "gimbal.toml"
    path.write_text(CONFIG.replace(*change))
    with pytest.raises(ValueError, match=named):
        rig.rig_from_config(path)


def test_servos_spec() -> None:
    servos = rig.parse_servos("1:STS3215@500000, 2:STS3215", baudrate=1_000_000)
    assert [(s.servo_id, s.baudrate) for s in servos] == [(1, 500_000), (2, 1_000_000)]
    with pytest.raises(ValueError, match="ID:MODEL"):
        rig.parse_servos("1-STS3215")
