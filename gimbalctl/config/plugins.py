"""Servo families other packages add: the ``gimbalctl.backends`` entry-point group.

As python-can's ``can.interface`` group, a package declares its backend by protocol name::

    [project.entry-points."gimbalctl.backends"]
    toy = "toy_servos:ToyBus"

and ``protocol = "toy"`` in a config then opens a ``ToyBus``, a ``gimbalctl.bus.ServoBus``
whose ``MODELS`` are the family's servo models.  The group is read only when a protocol or
model is not one gimbalctl has itself, so importlib.metadata stays off the start-up path.
"""

from __future__ import annotations

import importlib
from typing import Any

GROUP = "gimbalctl.backends"


def backend_targets() -> dict[str, str]:
    """{protocol: ``"module:Class"``} of every backend installed packages declare."""
    from importlib.metadata import entry_points

    return {point.name: point.value for point in entry_points(group=GROUP)}


def load(target: str) -> Any:
    """The object a ``"module:attribute"`` target names, its module imported now."""
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module), name)
