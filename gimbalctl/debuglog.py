"""Debug logging that costs nothing at start-up.

Importing ``logging`` takes longer than a one-shot command spends on its own
work, and a debug record goes nowhere until logging has been set up, which
imports it (``gimbalctl -v`` does; so does an application that configures
logging).  A module's ``DebugLog`` hands each record to the module's logger once
logging is imported, and drops it before: the same output, without the import.
"""

from __future__ import annotations

import sys


class DebugLog:
    """``debug(msg, *args)`` on the logger ``name``, without importing logging."""

    __slots__ = ("name",)

    def __init__(self, name: str) -> None:
        self.name = name

    def debug(self, msg: str, *args: object) -> None:
        logging = sys.modules.get("logging")
        if logging is not None:
            logging.getLogger(self.name).debug(msg, *args, stacklevel=2)


def to_stderr(level: int) -> None:
    """Show gimbalctl's own log (every layer's module logger) on stderr from ``level`` up.

    logging is imported here, not at start-up: it costs as much as a small command.
    """
    import logging

    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("gimbalctl: %(name)s: %(message)s"))
    root = logging.getLogger("gimbalctl")
    root.addHandler(handler)
    root.setLevel(level)
