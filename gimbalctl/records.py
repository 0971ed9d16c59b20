"""Frozen dataclass records as plain JSON types, for ``--json`` and the local API."""

from __future__ import annotations

from dataclasses import fields, is_dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


def as_dict(record: DataclassInstance) -> dict[str, object]:
    """A dataclass record as a dict of plain JSON types."""
    return {f.name: _plain(getattr(record, f.name)) for f in fields(record)}


def _plain(value: object) -> object:
    """Dataclasses to dicts and tuples to lists, recursively: what json.dumps makes of them."""
    if is_dataclass(value) and not isinstance(value, type):
        return as_dict(value)
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value
