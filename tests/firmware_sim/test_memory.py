"""The control-table memory keeps decoded values between changes: they must always be what
the bytes say, whichever way the bytes changed."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.memory import Memory
from firmware_sim.models import model_by_name

MODELS = ("XM430-W350", "AX-12A", "STS3215", "SCS0009")


def decoded(memory: Memory) -> dict[str, int]:
    """Every item's value, decoded afresh from the bytes of ``memory``."""
    fresh = Memory(memory.model)
    fresh.load(bytes(memory.data))
    return {name: fresh.get(name) for name in memory.model.items}


@pytest.mark.parametrize("name", MODELS)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_kept_values_are_always_what_the_bytes_say(name: str, data: st.DataObject) -> None:
    model = model_by_name(name)
    memory = Memory(model)
    size = len(memory.data)
    items = sorted(model.items)
    for _ in range(data.draw(st.integers(1, 12))):
        for item in data.draw(st.lists(st.sampled_from(items), max_size=6)):
            memory.get(item)  # read some, so their values are kept
        change = data.draw(st.sampled_from(("set", "write", "load")))
        if change == "set":
            memory.set(data.draw(st.sampled_from(items)), data.draw(st.integers(-2**33, 2**33)))
        elif change == "write":  # any span: across items, parts of items
            address = data.draw(st.integers(0, size - 1))
            memory.write(address, data.draw(st.binary(min_size=1,
                                                      max_size=min(8, size - address))))
        else:
            memory.load(data.draw(st.binary(min_size=size, max_size=size)))
        assert {item: memory.get(item) for item in items} == decoded(memory)


@pytest.mark.parametrize("name", MODELS)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_a_change_to_a_watched_item_is_always_counted(name: str, data: st.DataObject) -> None:
    """What a bus keeps (who hears which ID) lasts until this count moves, so no change of
    the watched bytes may go uncounted, whichever way the bytes changed."""
    model = model_by_name(name)
    memory = Memory(model, watched=("ID", "Baud_Rate"))
    size = len(memory.data)
    items = sorted(model.items)
    for _ in range(data.draw(st.integers(1, 12))):
        before, count = (memory.get("ID"), memory.get("Baud_Rate")), memory.watched_changes
        change = data.draw(st.sampled_from(("set", "write", "load")))
        if change == "set":
            memory.set(data.draw(st.sampled_from([*items, "ID", "Baud_Rate"])),
                       data.draw(st.integers(0, 255)))
        elif change == "write":
            address = data.draw(st.integers(0, size - 1))
            memory.write(address, data.draw(st.binary(min_size=1,
                                                      max_size=min(8, size - address))))
        else:
            memory.load(data.draw(st.binary(min_size=size, max_size=size)))
        if (memory.get("ID"), memory.get("Baud_Rate")) != before:
            assert memory.watched_changes > count


def test_changes_to_other_items_leave_the_watched_count() -> None:
    memory = Memory(model_by_name("STS3215"), watched=("ID", "Baud_Rate"))
    count = memory.watched_changes
    memory.set("Goal_Position", 1000)
    memory.write(42, bytes([0x10, 0x02]))
    memory.set("ID", memory.get("ID"))  # the same value: the bytes do not change
    assert memory.watched_changes == count
    memory.write(5, bytes([9]))
    assert memory.watched_changes == count + 1 and memory.get("ID") == 9


@pytest.mark.parametrize("name", MODELS)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_a_value_set_stores_the_same_bytes_whatever_came_before(name: str,
                                                                 data: st.DataObject) -> None:
    """``set`` skips a value the bytes hold already: the bytes must then be exactly what
    storing it afresh would make of them."""
    model = model_by_name(name)
    memory = Memory(model)
    items = sorted(model.items)
    values = st.integers(-2**17, 2**17)
    for _ in range(data.draw(st.integers(1, 12))):
        item = data.draw(st.sampled_from(items))
        if data.draw(st.booleans()):
            memory.set(item, data.draw(values))
        else:
            field = model.item(item)
            memory.write(field.address, data.draw(st.binary(min_size=field.size,
                                                            max_size=field.size)))
        item, value = data.draw(st.sampled_from(items)), data.draw(values)
        fresh = Memory(model)
        fresh.load(bytes(memory.data))
        memory.set(item, value)
        fresh.set(item, value)
        assert memory.data == fresh.data


def test_a_write_over_a_set_value_is_stored_again() -> None:
    """Homing Offset 100 and raw 0xF064 decode alike (bits above the sign bit are not
    read), but setting 100 again writes the bytes 100 is stored as."""
    memory = Memory(model_by_name("STS3215"))
    memory.set("Homing_Offset", 100)
    memory.write(31, bytes([0x64, 0xF0]))
    assert memory.get("Homing_Offset") == 100
    memory.set("Homing_Offset", 100)
    assert memory.data[31:33] == bytes([0x64, 0x00])
