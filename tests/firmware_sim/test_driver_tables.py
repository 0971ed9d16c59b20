"""gimbalctl's driver tables beside firmware_sim's: two transcriptions of the same datasheets.

The two sides are written independently (a typo shared by both would hide in both), so
every difference between them must be one of the reviewed, intended ones below: an address
only one side knows, an item of another size, access or memory area, or another writable
range. Item names may differ (the driver unifies them across families). A new difference
fails the test until one side is fixed or the difference is listed here with its reason; a
listed difference that has gone fails it too, so the list stays true.
"""

from __future__ import annotations

import pytest

from firmware_sim.models import MODELS
from gimbalctl.config.models import SERVO_MODELS

_UNBOUNDED = "the driver bounds only the byte (0..255); the memory table gives the firmware's range"
_FEETECH_BYTES = (14, 15, 21, 22, 23, 38)  # voltage limits, PID, protection time: 0..254
_SIM_ONLY_FEETECH = "read by vendor or third-party libraries; the driver never uses it"
_FACTORY_RAM = ("the factory block is RAM in the simulator (its EEPROM image is the "
                "contiguous 0..39); the driver writes none of it")

INTENDED: dict[tuple[str, int, str], str] = {
    ("XL330-M288", 10, "range"): "sim: bits 0, 2 and 3 (Torque On by Goal Update) as on "
                                 "X430; the driver allows bits 0 and 2 only",
    ("AX-12A", 11, "range"): "e-Manual gives no range; the sim takes a byte of °C up to "
                             "150, the driver caps at 99",
    ("AX-12A", 12, "range"): "sim 50..160 (5-16 V, e-Manual); the driver 50..250",
    ("AX-12A", 13, "range"): "sim 50..160 (5-16 V, e-Manual); the driver 50..250",
    **{(m, a, "range"): _UNBOUNDED for m in ("STS3215", "SCS0009") for a in _FEETECH_BYTES},
    **{("STS3215", a, "range"): _UNBOUNDED for a in (26, 27, 28, 30, 35, 37, 39)},
    **{("SCS0009", a, "range"): _UNBOUNDED for a in (26, 27)},
    ("STS3215", 40, "range"): "128 calibrates the midpoint, 2 damps; the driver writes 0 or 1",
    ("SCS0009", 40, "range"): "2 damps; the driver writes 0 or 1",
    **{(m, 2, "only sim"): "END (word order), read-only; the driver knows each model's order"
       for m in ("STS3215", "SCS0009")},
    ("STS3215", 67, "only sim"): _SIM_ONLY_FEETECH,
    ("STS3215", 71, "only sim"): _SIM_ONLY_FEETECH,
    ("SCS0009", 39, "only sim"): "Overload torque (memory-scscl.md); " + _SIM_ONLY_FEETECH,
    ("SCS0009", 41, "only sim"): "LeRobot's Acceleration (the wiki: undefined); "
                                 + _SIM_ONLY_FEETECH,
    **{("SCS0009", a, "only sim"): "factory block (memory-scscl.md); " + _SIM_ONLY_FEETECH
       for a in range(78, 84)},
    **{("STS3215", a, "shape"): _FACTORY_RAM for a in range(80, 87)},
    **{(m, a, "range"): "e-Manual: any address 64..661 for both banks; the driver bounds "
                        "bank 1 by its own data bytes (..251)"
       for m in ("XL430-W250", "XM430-W350") for a in range(168, 224, 2)},
}


def differences(name: str) -> dict[tuple[str, int, str], str]:
    """Every way the two tables of model ``name`` differ, keyed like INTENDED."""
    sim = {item.address: item for item in MODELS[name].items.values()}
    driver = {r.address: (n, r) for n, r in SERVO_MODELS[name].registers.items()}
    found: dict[tuple[str, int, str], str] = {}
    for address in sorted(set(sim) | set(driver)):
        item, entry = sim.get(address), driver.get(address)
        if item is None:
            assert entry is not None
            found[(name, address, "only driver")] = entry[0]
            continue
        if entry is None:
            found[(name, address, "only sim")] = item.name
            continue
        register = entry[1]
        ours = (item.size, item.access, item.eeprom)
        theirs = (register.size, register.access, register.eeprom)
        if ours != theirs:
            found[(name, address, "shape")] = f"{item.name}: sim {ours}, driver {theirs}"
        elif item.access == "RW" and (item.minimum, item.maximum) != (register.min, register.max):
            found[(name, address, "range")] = (f"{item.name}: sim {item.minimum}..{item.maximum}"
                                               f", driver {register.min}..{register.max}")
    return found


@pytest.mark.parametrize("name", list(MODELS))
def test_the_two_tables_differ_only_as_reviewed(name: str) -> None:
    found = differences(name)
    intended = {key for key in INTENDED if key[0] == name}
    assert {k: v for k, v in found.items() if k not in intended} == {}, "unreviewed difference"
    assert intended - set(found) == set(), "a listed difference is gone: drop it from INTENDED"


def test_both_sides_list_the_same_models() -> None:
    assert set(MODELS) == set(SERVO_MODELS)
