"""The control-table memory of a simulated servo: bytes, items, EEPROM image.

This is the servo's RAM and EEPROM as the firmware keeps them, with no rules: decoding and
encoding items in the model's byte order, factory defaults, and which items a write covers.
"""

from __future__ import annotations

from firmware_sim.models import Fault, Item, ModelSpec


class Memory:
    """The bytes of one servo's control table, addressed by item name or address."""

    def __init__(self, model: ModelSpec) -> None:
        self.model = model
        self.data = bytearray(model.table_size)
        self.eeprom_saved = b""  # what survives a power cycle
        self.load_defaults(keep=())

    def get(self, name: str) -> int:
        """The decoded value of item ``name``."""
        item = self.model.item(name)
        raw = int.from_bytes(self.data[item.address : item.address + item.size],
                             self.model.byte_order)
        return item.from_raw(raw)

    def set(self, name: str, value: int) -> None:
        """Store ``value`` (clamped to the item's range) in item ``name``."""
        item = self.model.item(name)
        value = max(item.minimum, min(item.maximum, value))
        raw = item.to_raw(value).to_bytes(item.size, self.model.byte_order)
        self.data[item.address : item.address + item.size] = raw

    def decode(self, item: Item, data: bytes) -> int:
        """The value ``data`` (starting at the item) would store in ``item``."""
        return item.from_raw(int.from_bytes(data[: item.size], self.model.byte_order))

    def first(self, *names: str) -> str:
        """The first of ``names`` this model has (item names differ between families)."""
        return next(n for n in names if self.model.has(n))

    def eeprom_image(self) -> bytes:
        """The EEPROM area as it stands now."""
        return bytes(self.data[: self.model.eeprom_end])

    def save_eeprom(self) -> None:
        """Make the EEPROM as it stands the one a power cycle restores."""
        self.eeprom_saved = self.eeprom_image()

    def restore_eeprom(self) -> None:
        """RAM to factory defaults, the EEPROM to what was saved (a power cycle)."""
        self.load_defaults(keep=())
        self.data[: len(self.eeprom_saved)] = self.eeprom_saved

    def load_defaults(self, keep: tuple[str, ...]) -> None:
        """Every item to its factory default but those in ``keep``."""
        kept = {name: self.get(name) for name in keep}
        self.data[:] = bytes(len(self.data))
        for item in self.model.items.values():
            self.set(item.name, item.default)
        self.set("Model_Number", self.model.model_number)
        self.set(self.first("Firmware_Version", "Firmware_Major_Version"),
                 self.model.firmware_version)
        for name, value in kept.items():
            self.set(name, value)

    def covered_items(self, address: int, data: bytes) -> tuple[list[Item], Fault]:
        """The items a write covers; Access fault for undefined bytes, Length for partial."""
        if not data or address + len(data) > len(self.data):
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
