"""Plain JSON types from the project's values: records as dicts, numbers rounded.

Every record a command prints with ``--json`` or the serve answers is made of these:
a frozen dataclass becomes a dict of its fields with ``as_dict`` (the one way a record
becomes data), angles are degrees, and numbers are rounded for people and scripts alike.
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


def as_dict(record: DataclassInstance) -> dict[str, object]:
    """A dataclass record as a dict of plain JSON types; a record whose keys are not its
    fields' names says so in ``JSON_NAMES`` ({field: key})."""
    names: dict[str, str] = getattr(record, "JSON_NAMES", {})
    return {names.get(f.name, f.name): _plain(getattr(record, f.name)) for f in fields(record)}


def _plain(value: object) -> object:
    """Dataclasses to dicts and tuples to lists, recursively: what json.dumps makes of them."""
    if is_dataclass(value) and not isinstance(value, type):
        return as_dict(value)
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def rounded(value: float, digits: int = 4) -> float:
    """``value`` rounded for a record, a negative that rounds to zero as 0.0 (not -0.0)."""
    return round(value, digits) + 0.0


def degrees_by_name(names: tuple[str, ...], radians: tuple[float, ...]) -> dict[str, float]:
    """{axis name: degrees}, rounded.  Past the names, a two-axis head's free roll (the
    third of its joint values) is left out."""
    return {n: rounded(math.degrees(r))
            for n, r in zip(names, radians[:len(names)], strict=True)}
