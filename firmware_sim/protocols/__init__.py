"""Wire codecs of the simulated servos: one module per protocol family.

Each family module offers a ``parse`` function with the contract of :data:`Parse`, so
one :class:`Framer` can cut any family's frames out of a host byte stream.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

BROADCAST_ID = 0xFE


class Packet(NamedTuple):
    """An instruction packet as a servo receives it (params already unstuffed)."""

    servo_id: int
    instruction: int
    params: bytes
    intact: bool  # CRC or checksum matched


Parse = Callable[[bytes], tuple[int, Packet | None]]
"""``parse(buf) -> (consumed, packet)``: consumed 0 means "need more bytes"; a packet of
None with consumed > 0 means those bytes are not the start of a frame and are skipped."""


class Framer:
    """Keeps the unframed tail of a host byte stream and cuts complete frames from it."""

    def __init__(self, parse: Parse) -> None:
        self._parse = parse
        self._buffer = bytearray()
        self._offset = 0  # stream offset of _buffer[0]

    def feed(self, data: bytes) -> list[tuple[int, Packet]]:
        """Append host bytes; return (stream offset of the frame's end, packet) per frame."""
        self._buffer += data
        frames: list[tuple[int, Packet]] = []
        while self._buffer:
            consumed, packet = self._parse(bytes(self._buffer))
            if consumed == 0:
                break
            del self._buffer[:consumed]
            self._offset += consumed
            if packet is not None:
                frames.append((self._offset, packet))
        return frames

    def drop_partial(self) -> None:
        """Forget an unfinished frame, as a servo does after the inter-byte timeout."""
        self._offset += len(self._buffer)
        self._buffer.clear()


def to_sign_magnitude(value: int, sign_bit: int) -> int:
    """Encode a signed value with its sign in bit ``sign_bit`` (Feetech and AX style)."""
    if abs(value) >= 1 << sign_bit:
        raise ValueError(f"{value} does not fit a sign-magnitude field with sign bit {sign_bit}")
    return (-value | (1 << sign_bit)) if value < 0 else value


def from_sign_magnitude(raw: int, sign_bit: int) -> int:
    """Decode a sign-magnitude field whose sign is bit ``sign_bit``."""
    magnitude = raw & ((1 << sign_bit) - 1)
    return -magnitude if raw & (1 << sign_bit) else magnitude
