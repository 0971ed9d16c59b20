"""Dynamixel Protocol 2.0 codec: CRC-16, byte stuffing, instruction and status packets.

Source: ROBOTIS e-Manual "Protocol 2.0" (https://emanual.robotis.com/docs/en/dxl/protocol2/)
and "CRC Calculation" (https://emanual.robotis.com/docs/en/dxl/crc/).
"""

from __future__ import annotations

from collections.abc import Sequence

from firmware_sim.protocols import Packet

HEADER = b"\xff\xff\xfd"
STATUS = 0x55
ALERT = 0x80
MAX_LENGTH = 1024  # largest Length field a servo accepts (instruction buffer size)

PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
FACTORY_RESET = 0x06
REBOOT = 0x08
CLEAR = 0x10
SYNC_READ = 0x82
SYNC_WRITE = 0x83
FAST_SYNC_READ = 0x8A
BULK_READ = 0x92
BULK_WRITE = 0x93
FAST_BULK_READ = 0x9A


def _crc_table() -> tuple[int, ...]:
    """The table of CRC-16 polynomial 0x8005 (MSB first), generated rather than pasted."""
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else c << 1
        table.append(c & 0xFFFF)
    return tuple(table)


CRC_TABLE = _crc_table()


def crc16(data: bytes, crc: int = 0) -> int:
    """CRC-16/BUYPASS of ``data``, continuing from ``crc`` (for running CRCs)."""
    for byte in data:
        crc = ((crc << 8) ^ CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert an extra FD after every FF FF FD in Instruction..params (the e-Manual rule)."""
    out = bytearray()
    for byte in body:
        out.append(byte)
        if out[-3:] == HEADER:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Drop the FD of every literal FF FF FD FD; a bare FF FF FD (unstuffed sender) stays."""
    out = bytearray()
    for byte in body:
        if byte == 0xFD and out[-3:] == HEADER:
            continue
        out.append(byte)
    return bytes(out)


def _frame(servo_id: int, body: bytes) -> bytes:
    head = HEADER + bytes([0x00, servo_id]) + (len(body) + 2).to_bytes(2, "little")
    crc = crc16(head + body)
    return head + body + crc.to_bytes(2, "little")


def instruction_packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A correctly stuffed instruction packet (what a conforming host sends)."""
    return _frame(servo_id, stuff(bytes([instruction]) + params))


def status_packet(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A stuffed status packet: ``FF FF FD 00 ID LEN 55 ERR params CRC``."""
    return _frame(servo_id, stuff(bytes([STATUS, error]) + params))


def fast_status_packet(parts: Sequence[tuple[int, int, bytes]]) -> bytes:
    """The one combined, unstuffed status of Fast Sync/Bulk Read from (error, id, data) parts.

    Each servo's part ends with the running CRC of the whole packet so far; the last
    part's CRC is the packet CRC (e-Manual "Fast Sync Read" example).
    """
    length = 1 + sum(len(data) + 4 for _, _, data in parts)
    out = bytearray(HEADER + bytes([0x00, 0xFE]) + length.to_bytes(2, "little") + bytes([STATUS]))
    for error, servo_id, data in parts:
        out += bytes([error, servo_id]) + data
        out += crc16(bytes(out)).to_bytes(2, "little")
    return bytes(out)


def parse(buf: bytes) -> tuple[int, Packet | None]:
    """Cut one instruction frame from the front of ``buf`` (see ``protocols.Parse``).

    Frames by the Length field, checks the CRC over the bytes as received and only then
    unstuffs, so packets from a sender that skips stuffing are accepted too.
    """
    start = buf.find(HEADER)
    if start < 0:
        keep = 2 if buf.endswith(b"\xff\xff") else 1 if buf.endswith(b"\xff") else 0
        return len(buf) - keep, None
    if start > 0:
        return start, None
    if len(buf) < 7:
        return 0, None
    length = int.from_bytes(buf[5:7], "little")
    if buf[3] != 0x00 or buf[4] in (0xFD, 0xFF) or not 3 <= length <= MAX_LENGTH:
        return 1, None
    end = 7 + length
    if len(buf) < end:
        return 0, None
    crc_ok = crc16(buf[: end - 2]) == int.from_bytes(buf[end - 2 : end], "little")
    return end, Packet(buf[4], buf[7], unstuff(buf[8 : end - 2]), crc_ok)
