"""Control tables against the machine-readable tables shipped with dynamixel-sdk 4.1.0."""

from __future__ import annotations

from importlib.util import find_spec
from pathlib import Path

import pytest

from firmware_sim.models import MODELS, ModelSpec, model_by_name

_SPEC = find_spec("dynamixel_easy_sdk")  # shipped in the dynamixel-sdk 4.1.0 wheel
assert _SPEC is not None and _SPEC.origin is not None
TABLES = Path(_SPEC.origin).parent / "control_table"
INDIRECT_START = 168  # the SDK files list only each indirect bank's first items
NOT_IN_SDK_FILES = {"Startup_Configuration", "Backup_Ready"}  # e-Manual, firmware 46 and later


def sdk_items(file_name: str) -> dict[str, tuple[int, int]]:
    """name -> (address, size) from an SDK ``.model`` file, names written as ours."""
    lines = (TABLES / file_name).read_text().split("[control table]")[1].splitlines()[2:]
    items = {}
    for line in lines:
        address, size, name = line.split("\t")
        if int(address) < INDIRECT_START:
            items[name.replace("(Shadow)", "").replace(" ", "_")] = (int(address), int(size))
    return items


def sdk_model_files() -> dict[int, str]:
    rows = (TABLES / "dynamixel.model").read_text().splitlines()[1:]
    return {int(number): name for number, name in (row.split("\t") for row in rows if row)}


@pytest.mark.parametrize("name", ["XL430-W250", "XM430-W350", "XL330-M288"])
def test_x_series_table_matches_the_sdk_model_file(name: str) -> None:
    spec = model_by_name(name)
    expected = sdk_items(sdk_model_files()[spec.model_number])
    ours = {i.name: (i.address, i.size) for i in spec.items.values()
            if i.address < INDIRECT_START}
    assert {n: ours.get(n) for n in expected} == expected
    assert set(ours) - set(expected) <= NOT_IN_SDK_FILES


@pytest.mark.parametrize("spec", list(MODELS.values()), ids=list(MODELS))
def test_items_do_not_overlap_and_defaults_are_in_range(spec: ModelSpec) -> None:
    taken: dict[int, str] = {}
    for item in spec.items.values():
        for address in range(item.address, item.address + item.size):
            assert address not in taken, f"{item.name} overlaps {taken[address]}"
            taken[address] = item.name
        assert item.minimum <= item.default <= item.maximum, item.name
    assert spec.item("Baud_Rate").default in spec.baud_rates


@pytest.mark.parametrize(("name", "baud", "index"), [
    ("AX-12A", 1_000_000, 1), ("AX-12A", 57_600, 34), ("AX-12A", 9_600, 207),  # 2 Mbps/(n+1)
    ("XM430-W350", 57_600, 1), ("XL330-M288", 4_000_000, 6), ("STS3215", 1_000_000, 0),
    ("STS3215", 57_600, 6), ("SCS0009", 38_400, 7),
])
def test_baud_index_is_the_nearest_register_value(name: str, baud: int, index: int) -> None:
    assert model_by_name(name).baud_index(baud) == index
