"""The servo bus layer: one ServoBus over both SDKs, any port string, units at the edge.

``JointBus`` is the joint-level view (radians) the motion layer uses; ``ServoBus`` (made by
``open_bus``) is the register-level one.  The SDKs and pyserial are imported only when a
bus of their protocol is opened.
"""

from __future__ import annotations

from .base import BACKENDS, Found, ServoBus, Telemetry, backend_class, open_bus
from .joints import JointBus, ServoStatus
from .stats import BusStats, Counts

__all__ = ["BACKENDS", "BusStats", "Counts", "Found", "JointBus", "ServoBus", "ServoStatus",
           "Telemetry", "backend_class", "open_bus"]
