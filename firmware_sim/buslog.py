"""The bus log: one JSON line per frame on the wire, appended to a file.

Each line is ``{"t": wall-clock seconds, "dir": "tx" | "rx", "hex": "ff ff fd 00 ...",
"id": servo id, ...}``; tx frames (host to servo) carry the instruction's name, rx frames
(servo to host) the error byte. A reply altered by fault injection carries ``"fault"``:
``"corrupt"`` (logged as sent to the host), or ``"drop"`` (logged, but it never arrives).
Lines are flushed as written, so a log can be followed live and a crash loses nothing.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TextIO

from firmware_sim.protocols import dynamixel2

# Protocol 2.0's codes; Protocol 1.0 and Feetech use the same codes for what they share.
INSTRUCTION_NAMES = {
    dynamixel2.PING: "ping", dynamixel2.READ: "read", dynamixel2.WRITE: "write",
    dynamixel2.REG_WRITE: "reg_write", dynamixel2.ACTION: "action",
    dynamixel2.FACTORY_RESET: "factory_reset", dynamixel2.REBOOT: "reboot",
    dynamixel2.CLEAR: "clear", dynamixel2.SYNC_READ: "sync_read",
    dynamixel2.SYNC_WRITE: "sync_write", dynamixel2.FAST_SYNC_READ: "fast_sync_read",
    dynamixel2.BULK_READ: "bulk_read", dynamixel2.BULK_WRITE: "bulk_write",
    dynamixel2.FAST_BULK_READ: "fast_bulk_read",
}
_DYNAMIXEL2_HEADER = dynamixel2.HEADER + b"\x00"


def describe(frame: bytes, direction: str) -> dict[str, object]:
    """Decoded fields of a frame: servo id, and instruction name (tx) or error byte (rx)."""
    if frame.startswith(_DYNAMIXEL2_HEADER) and len(frame) >= 9:
        ident, code, error = frame[4], frame[7], frame[8]
    elif frame.startswith(b"\xff\xff") and len(frame) >= 5:
        ident, code, error = frame[2], frame[4], frame[4]
    else:
        return {}
    if direction == "tx":
        return {"id": ident, "inst": INSTRUCTION_NAMES.get(code, f"0x{code:02x}")}
    return {"id": ident, "error": error}


class BusLog:
    """Appends frames to a JSON-lines file."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file: TextIO = self.path.open("a", encoding="utf-8")

    def frame(
        self, direction: str, frame: bytes, fault: str | None = None, at: float | None = None
    ) -> None:
        """Log one frame; ``at`` is the wall-clock time it is on the wire (default: now)."""
        record: dict[str, object] = {
            "t": time.time() if at is None else at, "dir": direction, "hex": frame.hex(" ")
        }
        record.update(describe(frame, direction))
        if fault:
            record["fault"] = fault
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()
