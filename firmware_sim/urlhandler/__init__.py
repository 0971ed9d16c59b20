"""pyserial URL handlers of the simulator: ``sim://NAME?options`` (see ``protocol_sim``).

pyserial finds a handler for scheme ``X`` as module ``protocol_X`` in the packages listed in
``serial.protocol_handler_packages``; ``register()`` adds this one.
"""

from __future__ import annotations

import serial

PACKAGE = __name__


def register() -> None:
    """Make ``serial.serial_for_url`` understand ``sim://`` (idempotent)."""
    if PACKAGE not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(PACKAGE)
