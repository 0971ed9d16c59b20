"""Rewriting a user's config file in place of the values that changed, comments kept.

``gimbalctl calibrate`` measures zeros and limits; the file it writes is the user's own
file with those numbers changed and every comment, blank line and key order as it was
(tomlkit edits the document rather than dumping a new one).
"""

from __future__ import annotations

import tomllib
from dataclasses import fields

import tomlkit

from gimbalctl.config.rig import (
    BUILTIN_SOURCE,
    AxisConfig,
    GimbalConfig,
    parse_config,
)
from gimbalctl.config.source import builtin_text, read_text

_AXIS_NUMBERS = tuple(f.name for f in fields(AxisConfig) if f.name not in ("name", "axis",
                                                                             "servo"))


def with_axes(text: str, config: GimbalConfig) -> str:
    """``text`` (the TOML ``config`` was read from, before its axes changed) with the
    [[axes]] numbers of ``config``; read back, its axes are ``config``'s."""
    document = tomlkit.parse(text)
    tables = document["axes"]
    assert isinstance(tables, tomlkit.items.AoT)
    for table, axis in zip(tables, config.axes, strict=True):
        for key in _AXIS_NUMBERS:
            value = getattr(axis, key)
            if table.get(key) != value:
                table[key] = value
    result = tomlkit.dumps(document)
    assert parse_config(tomllib.loads(result), config.source).axes == config.axes
    return result


def source_text(config: GimbalConfig) -> str:
    """The TOML text ``config`` was read from (the built-in one's too)."""
    if config.source == BUILTIN_SOURCE:
        return builtin_text()
    return read_text(config.source)
