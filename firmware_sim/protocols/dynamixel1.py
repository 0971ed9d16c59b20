"""Dynamixel Protocol 1.0 codec; Feetech SCS/STS use the same framing.

``FF FF ID LEN INST params CHK`` with ``CHK = ~(ID + LEN + INST + sum(params)) & 0xFF``
and LEN = params + 2; the status packet carries ERR where the instruction has INST.
Source: ROBOTIS e-Manual "Protocol 1.0" (https://emanual.robotis.com/docs/en/dxl/protocol1/).
"""

from __future__ import annotations

from firmware_sim.protocols import Packet

HEADER = b"\xff\xff"

PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
RESET = 0x06
SYNC_WRITE = 0x83
BULK_READ = 0x92

# Error byte bits (e-Manual "Protocol 1.0", Status Packet).
ERR_VOLTAGE = 0x01
ERR_ANGLE_LIMIT = 0x02
ERR_OVERHEATING = 0x04
ERR_RANGE = 0x08
ERR_CHECKSUM = 0x10
ERR_OVERLOAD = 0x20
ERR_INSTRUCTION = 0x40


def checksum(body: bytes) -> int:
    """Inverted low byte of the sum of ID, LEN, INST/ERR and params."""
    return ~sum(body) & 0xFF


def packet(servo_id: int, code: int, params: bytes = b"") -> bytes:
    """An instruction (code = INST) or status (code = ERR) packet."""
    body = bytes([servo_id, len(params) + 2, code]) + params
    return HEADER + body + bytes([checksum(body)])


def parse(buf: bytes) -> tuple[int, Packet | None]:
    """Cut one frame from the front of ``buf`` (see ``protocols.Parse``)."""
    start = buf.find(HEADER)
    if start < 0:
        return len(buf) - (1 if buf.endswith(b"\xff") else 0), None
    if start > 0:
        return start, None
    if len(buf) < 4:
        return 0, None
    servo_id, length = buf[2], buf[3]
    if servo_id == 0xFF or length < 2:
        return 1, None
    end = 4 + length
    if len(buf) < end:
        return 0, None
    intact = checksum(buf[2 : end - 1]) == buf[end - 1]
    return end, Packet(servo_id, buf[4], bytes(buf[5 : end - 1]), intact)
