"""The control-table memory of a simulated servo: bytes, items, EEPROM image.

This is the servo's RAM and EEPROM as the firmware keeps them, with no rules: decoding and
encoding items in the model's byte order, factory defaults, and which items a write covers.
"""

from __future__ import annotations

from collections.abc import Iterable

from firmware_sim.models import Fault, Item, ModelSpec

# Per item: (address, end, the item, whether its bytes are the value itself).
_Field = tuple[int, int, Item, bool]


def _layout(model: ModelSpec) -> dict[str, _Field]:
    """Where each item of ``model`` lies, worked out once: the firmware reads and writes
    items by name on every instruction."""
    return {item.name: (item.address, item.address + item.size, item,
                        item.encoding == "unsigned" and item.minimum >= 0
                        and item.maximum < 1 << (8 * item.size))
            for item in model.items.values()}


def _owners(model: ModelSpec) -> dict[int, str]:
    """The item over each byte of ``model``'s table.  Items never share a byte: decoded
    values are kept per item, so a model whose items overlapped is refused."""
    owners: dict[int, str] = {}
    for item in model.items.values():
        for address in range(item.address, item.address + item.size):
            if address in owners:
                raise ValueError(f"{model.name}: items {owners[address]} and {item.name} "
                                 f"overlap at address {address}")
            owners[address] = item.name
    return owners


class Memory:
    """The bytes of one servo's control table, addressed by item name or address.

    Decoded values are kept until their bytes change: the firmware reads its settings on
    every instruction, and changes them seldom; and a value ``set`` stores again is not
    encoded again (most present values stand still).  So every change goes through ``set``,
    ``write`` or ``load``, never into ``data`` directly.  ``watched_changes`` counts the
    changes to the ``watched`` items, so what depends on them alone can be kept until then.
    """

    def __init__(self, model: ModelSpec, watched: Iterable[str] = ()) -> None:
        self.model = model
        self._fields = _layout(model)
        self._owners = _owners(model)
        self._watched = frozenset(watched)
        # The span from the first watched byte to the last: a write over it counts as a
        # change (a write between two watched items may count too; never one too few).
        fields = [self._fields[name] for name in self._watched]
        self._watched_span = (min((f[0] for f in fields), default=0),
                              max((f[1] for f in fields), default=0))
        self.watched_changes = 0  # changes to the watched items so far (or more: never fewer)
        self._covers: dict[tuple[int, int], tuple[Item, ...]] = {}  # (address, size) -> items
        self._values: dict[str, int] = {}  # decoded items, until their bytes change
        self._stored: dict[str, int] = {}  # what ``set`` stored in items, until they change
        self._order = model.byte_order
        self.data = bytearray(model.table_size)
        self.eeprom_saved = b""  # what survives a power cycle
        self.load_defaults(keep=())

    def get(self, name: str) -> int:
        """The decoded value of item ``name``."""
        try:
            return self._values[name]
        except KeyError:
            pass
        try:
            address, end, item, plain = self._fields[name]
        except KeyError:
            raise self._unknown(name) from None
        raw = int.from_bytes(self.data[address:end], self._order)
        value = self._values[name] = raw if plain else item.from_raw(raw)
        return value

    def set(self, name: str, value: int) -> None:
        """Store ``value`` (clamped to the item's range) in item ``name``."""
        try:
            address, end, item, plain = self._fields[name]
        except KeyError:
            raise self._unknown(name) from None
        value = max(item.minimum, min(item.maximum, value))
        if self._stored.get(name) == value or (plain and self._values.get(name) == value):
            return  # the bytes hold it already (most present values stand still)
        raw = value if plain else item.to_raw(value)
        self.data[address:end] = raw.to_bytes(end - address, self._order)
        self._values[name] = value if plain else item.from_raw(raw)
        self._stored[name] = value
        if name in self._watched:
            self.watched_changes += 1

    def write(self, address: int, data: bytes) -> None:
        """Store ``data`` at ``address`` as it is (the caller has checked it)."""
        self.data[address : address + len(data)] = data
        end = address + len(data)
        for byte in range(address, end):
            if (name := self._owners.get(byte)) is not None:
                self._values.pop(name, None)
                self._stored.pop(name, None)
        low, high = self._watched_span
        if address < high and low < end:
            self.watched_changes += 1

    def load(self, image: bytes | bytearray) -> None:
        """Store ``image`` from address 0 as it is (a saved state)."""
        self.data[: len(image)] = image
        self._values.clear()
        self._stored.clear()
        self.watched_changes += 1

    def _unknown(self, name: str) -> KeyError:
        return KeyError(f"{self.model.name} has no control-table item {name!r}")

    def decode(self, item: Item, data: bytes) -> int:
        """The value ``data`` (starting at the item) would store in ``item``."""
        return item.from_raw(int.from_bytes(data[: item.size], self._order))

    def first(self, *names: str) -> str:
        """The first of ``names`` this model has (item names differ between families)."""
        return self.model.first(*names)

    def eeprom_image(self) -> bytes:
        """The EEPROM area as it stands now."""
        return bytes(self.data[: self.model.eeprom_end])

    def save_eeprom(self) -> None:
        """Make the EEPROM as it stands the one a power cycle restores."""
        self.eeprom_saved = self.eeprom_image()

    def restore_eeprom(self) -> None:
        """RAM to factory defaults, the EEPROM to what was saved (a power cycle)."""
        self.load_defaults(keep=())
        self.load(self.eeprom_saved)

    def load_defaults(self, keep: tuple[str, ...]) -> None:
        """Every item to its factory default but those in ``keep``."""
        kept = {name: self.get(name) for name in keep}
        self.load(bytes(len(self.data)))
        for item in self.model.items.values():
            self.set(item.name, item.default)
        self.set("Model_Number", self.model.model_number)
        self.set(self.first("Firmware_Version", "Firmware_Major_Version"),
                 self.model.firmware_version)
        for name, value in kept.items():
            self.set(name, value)

    def covered_items(self, address: int, data: bytes) -> tuple[tuple[Item, ...], Fault]:
        """The items a write covers; Access fault for undefined bytes, Length for partial.
        The items of a span are worked out once: a control loop writes the same few."""
        if not data or address + len(data) > len(self.data):
            return (), Fault.ACCESS
        items = self._covers.get((address, len(data)))
        if items is not None:
            return items, Fault.OK
        found: list[Item] = []
        cursor, end = address, address + len(data)
        while cursor < end:
            item = self.model.item_at(cursor)
            if item is None:
                return (), Fault.ACCESS
            if cursor + item.size > end:
                return (), Fault.DATA_LENGTH
            found.append(item)
            cursor += item.size
        items = self._covers[address, len(data)] = tuple(found)
        return items, Fault.OK
