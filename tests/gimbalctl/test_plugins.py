"""A servo family added by another package through the ``gimbalctl.backends`` entry points.

The toy package is installed for real: a module and a ``.dist-info`` with its
``entry_points.txt`` in a directory on the path, found by importlib.metadata as pip would
leave them.  Its family speaks Dynamixel Protocol 2.0 under its own protocol name, with one
model, TOY-1 (an XM430-W350's table), so the simulator's XM430-W350 servos answer for it.
"""

from __future__ import annotations

import json
import math
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from gimbalctl.bus import JointBus, backend_class, open_bus
from gimbalctl.config import plugins
from gimbalctl.config.models import PROTOCOLS, servo_model, wire_protocols
from gimbalctl.config.rig import BusConfig, config_to_toml, parse_config
from gimbalctl.errors import ConfigError

from .bus_rigs import rig_config, sim_url
from .cli_runner import cli

TOY_MODULE = '''
"""A toy servo family: Dynamixel Protocol 2.0 under another name."""

from dataclasses import replace

from gimbalctl.bus.dynamixel import Protocol2Bus
from gimbalctl.bus.sdk import PacketHandler
from gimbalctl.config.models import servo_model


class ToyBus(Protocol2Bus):
    protocol = "toy"
    FACTORY_BAUD = 1_000_000
    MODELS = (replace(servo_model("XM430-W350"), name="TOY-1", protocol="toy"),)


class HalfBus(Protocol2Bus.__mro__[1]):  # the shared Dynamixel base, without its hooks
    protocol = "half"

    def _new_handler(self) -> PacketHandler:
        raise AssertionError("never reached: the class cannot be made")


class NotABus:
    protocol = "stray"
'''
ENTRY_POINTS = """
[gimbalctl.backends]
toy = toy_servos:ToyBus
half = toy_servos:HalfBus
stray = toy_servos:NotABus
"""


def install_toy(site: Path) -> None:
    """Write the toy package and its distribution metadata into ``site``."""
    (site / "toy_servos.py").write_text(textwrap.dedent(TOY_MODULE))
    info = site / "toy_servos-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-servos\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)


@pytest.fixture
def toy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """The toy package installed in a site directory on sys.path, for this test only."""
    site = tmp_path / "site"
    site.mkdir()
    install_toy(site)
    monkeypatch.syspath_prepend(str(site))
    yield site
    sys.modules.pop("toy_servos", None)


def toy_config(port: str) -> dict[str, object]:
    """The test rig's config, on the toy family."""
    config = rig_config("dynamixel2", port, models=("XM430-W350",) * 3)
    return {"name": "toy rig",
            "bus": {"protocol": "toy", "port": port, "baudrate": 1_000_000,
                    "timeout_ms": 20, "retries": 2},
            "axes": [{"name": a.name, "axis": a.axis, "servo": {"id": a.servo.id,
                                                                 "model": "TOY-1"},
                      "min_deg": a.min_deg, "max_deg": a.max_deg, "zero_ticks": a.zero_ticks,
                      "direction": a.direction, "max_speed_dps": a.max_speed_dps,
                      "max_accel_dps2": a.max_accel_dps2} for a in config.axes]}


def test_the_entry_point_group_names_the_toy_backend(toy: Path) -> None:
    assert plugins.backend_targets()["toy"] == "toy_servos:ToyBus"
    assert "toy" in wire_protocols("toy")
    assert wire_protocols("dynamixel2") == PROTOCOLS  # the group is read only on a miss
    model = servo_model("TOY-1")
    assert (model.protocol, model.model_number) == ("toy", 1020)


def test_a_config_of_the_toy_family_drives_its_servos(toy: Path) -> None:
    port = sim_url("dynamixel2", models=("XM430-W350",) * 3)
    config = parse_config(toy_config(port))
    with JointBus.open(config) as joints:
        assert type(joints.bus).__name__ == "ToyBus"
        assert joints.bus.model_name(1020) == "TOY-1"
        assert joints.bus.ids() == range(253)
        goal = (0.2, -0.1, 0.3)
        joints.write_joints(goal)
        ticks = joints.bus.read(2, "Goal_Position")
    assert ticks == round(config.axes[1].ticks(math.degrees(goal[1])))


def test_backends_that_are_no_servo_bus_are_refused(toy: Path) -> None:
    port = sim_url("dynamixel2")
    with pytest.raises(ConfigError, match="toy_servos:NotABus of 'stray' is not a ServoBus"):
        backend_class("stray")
    with pytest.raises(TypeError, match="abstract"):
        open_bus(BusConfig("half", port, 1_000_000))
    with pytest.raises(ConfigError, match=r"no backend speaks 'nope'; known protocols: "
                                          r"dynamixel2, .*, toy"):
        backend_class("nope")


def test_without_the_package_the_protocol_is_unknown(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"bus\.protocol: 'toy' is not one of dynamixel2"):
        parse_config(toy_config(sim_url("dynamixel2")))


def test_the_command_line_finds_the_toy_family(toy: Path, tmp_path: Path) -> None:
    path = tmp_path / "toy.toml"
    port = sim_url("dynamixel2", models=("XM430-W350",) * 3)
    path.write_text(config_to_toml(parse_config(toy_config(port))))
    done = cli("--config", str(path), "scan", "--ids", "1-3", "--json")  # toy is on sys.path
    assert done.returncode == 0, done.stderr
    assert [(f["servo_id"], f["model"]) for f in json.loads(done.stdout)] == [
        (1, "TOY-1"), (2, "TOY-1"), (3, "TOY-1")]
