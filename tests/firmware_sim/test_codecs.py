"""Codecs against e-Manual golden packets and the SDKs' own packet code."""

from __future__ import annotations

import dynamixel_sdk as dxl_sdk
import pytest
import scservo_sdk as scs_sdk
from hypothesis import given
from hypothesis import strategies as st

from firmware_sim.protocols import (
    Framer,
    Packet,
    dynamixel1,
    dynamixel2,
    from_sign_magnitude,
    to_sign_magnitude,
)

H = bytes.fromhex


class CapturePort:
    """The part of an SDK PortHandler that packet code uses to send: records what is sent."""

    def __init__(self) -> None:
        self.is_using = False
        self.sent: list[bytes] = []

    def clearPort(self) -> None:
        pass

    def writePort(self, packet: list[int]) -> int:
        self.sent.append(bytes(packet))
        return len(packet)

    def setPacketTimeout(self, packet_length: int) -> None:
        pass

    def setPacketTimeoutMillis(self, msec: float) -> None:
        pass


def sent_by(send: object, *args: object) -> bytes:
    """The bytes an SDK ``...Tx``/``...TxOnly`` call puts on the wire."""
    port = CapturePort()
    assert callable(send)
    send(port, *args)
    return port.sent[-1]


# ---- Protocol 2.0 ---------------------------------------------------------------------

def test_crc16_check_value_is_crc16_buypass() -> None:
    assert dynamixel2.crc16(b"123456789") == 0xFEE8


def test_generated_crc_table_matches_the_sdk_crc() -> None:
    sdk = dxl_sdk.Protocol2PacketHandler()
    for byte in range(256):
        for seed in (0x0000, 0x1234, 0xFFFF):
            assert dynamixel2.crc16(bytes([byte]), seed) == sdk.updateCRC(seed, [byte], 1)


# e-Manual "Protocol 2.0" instruction examples (instruction, id, params, wire bytes).
EMANUAL_INSTRUCTIONS = [
    (dynamixel2.PING, 0x01, "", "FF FF FD 00 01 03 00 01 19 4E"),
    (dynamixel2.PING, 0xFE, "", "FF FF FD 00 FE 03 00 01 31 42"),
    (dynamixel2.READ, 0x01, "84 00 04 00", "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"),
    (dynamixel2.WRITE, 0x01, "74 00 00 02 00 00",
     "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89"),
    (dynamixel2.REG_WRITE, 0x01, "68 00 C8 00 00 00",
     "FF FF FD 00 01 09 00 04 68 00 C8 00 00 00 AE 8E"),
    (dynamixel2.ACTION, 0x01, "", "FF FF FD 00 01 03 00 05 02 CE"),
    (dynamixel2.FACTORY_RESET, 0x01, "01", "FF FF FD 00 01 04 00 06 01 A1 E6"),
    (dynamixel2.REBOOT, 0x01, "", "FF FF FD 00 01 03 00 08 2F 4E"),
    (dynamixel2.CLEAR, 0x01, "01 44 58 4C 22", "FF FF FD 00 01 08 00 10 01 44 58 4C 22 B1 DC"),
    (dynamixel2.SYNC_READ, 0xFE, "84 00 04 00 01 02",
     "FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA"),
    (dynamixel2.SYNC_WRITE, 0xFE, "74 00 04 00 01 96 00 00 00 02 AA 00 00 00",
     "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87"),
    (dynamixel2.BULK_READ, 0xFE, "01 90 00 02 00 02 92 00 01 00",
     "FF FF FD 00 FE 0D 00 92 01 90 00 02 00 02 92 00 01 00 1A 05"),
    (dynamixel2.BULK_WRITE, 0xFE, "01 20 00 02 00 A0 00 02 1F 00 01 00 50",
     "FF FF FD 00 FE 10 00 93 01 20 00 02 00 A0 00 02 1F 00 01 00 50 B7 68"),
    (dynamixel2.FAST_SYNC_READ, 0xFE, "84 00 04 00 03 07 04",
     "FF FF FD 00 FE 0A 00 8A 84 00 04 00 03 07 04 20 F2"),
]


@pytest.mark.parametrize(("inst", "servo_id", "params", "wire"), EMANUAL_INSTRUCTIONS)
def test_instruction_packets_match_the_emanual(inst: int, servo_id: int, params: str,
                                               wire: str) -> None:
    assert dynamixel2.instruction_packet(servo_id, inst, H(params)) == H(wire)
    assert dynamixel2.parse(H(wire)) == (len(H(wire)), Packet(servo_id, inst, H(params), True))


@pytest.mark.parametrize(("servo_id", "error", "params", "wire"), [
    (1, 0, "06 04 26", "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D"),
    (2, 0, "06 04 26", "FF FF FD 00 02 07 00 55 00 06 04 26 6F 6D"),
    (1, 0, "A6 00 00 00", "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0"),
    (2, 0, "1F 08 00 00", "FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE"),
    (1, 0, "", "FF FF FD 00 01 04 00 55 00 A1 0C"),
    (1, 0, "77 00", "FF FF FD 00 01 06 00 55 00 77 00 C3 69"),
    (2, 0, "24", "FF FF FD 00 02 05 00 55 00 24 8B A9"),
])
def test_status_packets_match_the_emanual(servo_id: int, error: int, params: str,
                                          wire: str) -> None:
    assert dynamixel2.status_packet(servo_id, error, H(params)) == H(wire)


def test_fast_sync_read_status_matches_the_emanual() -> None:
    parts = [(0, 3, H("A6 00 00 00")), (0, 7, H("1F 08 00 00")), (0, 4, H("FF 03 00 00"))]
    assert dynamixel2.fast_status_packet(parts) == H(
        "FF FF FD 00 FE 19 00 55 00 03 A6 00 00 00 84 08 00 07 1F 08 00 00 16 CA"
        " 00 04 FF 03 00 00 D1 9E")


def test_fast_bulk_read_status_matches_the_emanual() -> None:
    parts = [(0, 3, H("A6 00 00 00")), (0, 7, H("A5 01")), (0, 4, H("1F"))]
    assert dynamixel2.fast_status_packet(parts) == H(
        "FF FF FD 00 FE 14 00 55 00 03 A6 00 00 00 67 A4 00 07 A5 01 24 74 00 04 1F D9 C1")


def test_sdk_sends_unstuffed_packets_and_parse_accepts_them() -> None:
    # servo-protocols.md §1.3: dynamixel_sdk 4.1.0 drops the stuffed copy in txPacket.
    wire = sent_by(dxl_sdk.Protocol2PacketHandler().writeTxOnly, 2, 0xA8, 4,
                   [0xFF, 0xFF, 0xFD, 0x07])
    assert wire == H("FF FF FD 00 02 09 00 03 A8 00 FF FF FD 07 35 07")
    assert dynamixel2.parse(wire) == (len(wire),
                                      Packet(2, dynamixel2.WRITE, H("A8 00 FF FF FD 07"), True))


def test_stuffed_packet_parses_to_the_same_params() -> None:
    wire = dynamixel2.instruction_packet(2, dynamixel2.WRITE, H("A8 00 FF FF FD 07"))
    assert H("FF FF FD FD 07") in wire
    assert dynamixel2.parse(wire)[1] == Packet(2, dynamixel2.WRITE, H("A8 00 FF FF FD 07"), True)


@given(st.binary(max_size=40).map(lambda b: bytes(x if x in (0xFF, 0xFD, 0x00) else 0xFF
                                                    for x in b)))
def test_unstuff_inverts_stuff(body: bytes) -> None:
    stuffed = dynamixel2.stuff(body)
    assert dynamixel2.unstuff(stuffed) == body
    headers = [i for i in range(len(stuffed) - 2) if stuffed[i : i + 3] == dynamixel2.HEADER]
    assert all(stuffed[i + 3 : i + 4] == b"\xfd" for i in headers)


@pytest.mark.parametrize("params", [
    H("FF FF FD"), H("FF FF FD 07 FF FF FD"), H("FF FF FF FD 00"), H("FF FF FD FF FF FD"),
    H("A6 00 FF FF FD FD"),
])
def test_sdk_reads_our_stuffed_status(params: bytes) -> None:
    packet = list(dynamixel2.status_packet(1, 0, params))
    restored = dxl_sdk.Protocol2PacketHandler().removeStuffing(packet)
    length = restored[5] + (restored[6] << 8)
    assert bytes(restored[9 : 9 + length - 4]) == params


def test_unstuff_is_exact_where_the_sdk_reader_is_lossy() -> None:
    # servo-protocols.md §1.3: the SDK's in-place removeStuffing loses a byte here.
    params = H("FF FF FD FF FD FD")
    wire = dynamixel2.status_packet(1, 0, params)
    restored = dxl_sdk.Protocol2PacketHandler().removeStuffing(list(wire))
    assert bytes(restored[9 : 9 + restored[5] - 4]) != params
    assert dynamixel2.unstuff(wire[7:-2]) == bytes([dynamixel2.STATUS, 0]) + params


def test_corrupt_crc_is_framed_but_not_intact() -> None:
    wire = bytearray(H("FF FF FD 00 01 03 00 01 19 4E"))
    wire[-1] ^= 0x01
    assert dynamixel2.parse(bytes(wire)) == (10, Packet(1, dynamixel2.PING, b"", False))


def test_parse_waits_for_the_whole_frame_and_skips_garbage() -> None:
    wire = H("FF FF FD 00 01 03 00 01 19 4E")
    for cut in range(len(wire)):
        assert dynamixel2.parse(wire[:cut]) == (0, None)
    assert dynamixel2.parse(H("00 12") + wire) == (2, None)
    assert dynamixel2.parse(H("FF FF FD 00 FD 03 00 01 19 4E"))[1] is None  # ID 0xFD is unused


# ---- Protocol 1.0 and Feetech ---------------------------------------------------------

@pytest.mark.parametrize(("servo_id", "code", "params", "wire"), [
    (0x01, dynamixel1.WRITE, "0C 64 AA", "FF FF 01 05 03 0C 64 AA DC"),  # e-Manual checksum example
    (0x01, dynamixel1.PING, "", "FF FF 01 02 01 FB"),
    (0x01, 0x00, "", "FF FF 01 02 00 FC"),
    (0x01, dynamixel1.READ, "2B 01", "FF FF 01 04 02 2B 01 CC"),
    (0x01, 0x00, "20", "FF FF 01 03 00 20 DB"),
    (0xFE, dynamixel1.WRITE, "03 01", "FF FF FE 04 03 03 01 F6"),
    (0x01, dynamixel1.REG_WRITE, "1E F4 01", "FF FF 01 05 04 1E F4 01 E2"),
    (0xFE, dynamixel1.ACTION, "", "FF FF FE 02 05 FA"),
    (0x00, dynamixel1.RESET, "", "FF FF 00 02 06 F7"),
    (0xFE, dynamixel1.SYNC_WRITE, "1E 04 00 10 00 50 01 01 20 02 60 03",
     "FF FF FE 0E 83 1E 04 00 10 00 50 01 01 20 02 60 03 67"),
    (0xFE, dynamixel1.BULK_READ, "00 02 01 1E 02 02 24", "FF FF FE 09 92 00 02 01 1E 02 02 24 1D"),
])
def test_protocol1_packets_match_the_emanual(servo_id: int, code: int, params: str,
                                             wire: str) -> None:
    assert dynamixel1.packet(servo_id, code, H(params)) == H(wire)
    assert dynamixel1.parse(H(wire)) == (len(H(wire)), Packet(servo_id, code, H(params), True))


def test_scservo_sdk_packets_parse_intact() -> None:
    handler = scs_sdk.PacketHandler(0)
    wire = sent_by(handler.writeTxOnly, 3, 42, 2, [0x00, 0x08])
    assert dynamixel1.parse(wire) == (len(wire), Packet(3, dynamixel1.WRITE, H("2A 00 08"), True))
    wire = sent_by(handler.syncReadTx, 56, 2, [1, 2, 3], 3)
    assert dynamixel1.parse(wire)[1] == Packet(0xFE, 0x82, H("38 02 01 02 03"), True)


@given(st.integers(-32767, 32767), st.sampled_from([10, 11, 15]))
def test_sign_magnitude_matches_scservo_sdk(value: int, bit: int) -> None:
    if abs(value) >= 1 << bit:
        with pytest.raises(ValueError):
            to_sign_magnitude(value, bit)
        return
    raw = to_sign_magnitude(value, bit)
    assert raw == scs_sdk.SCS_TOSCS(value, bit)
    assert from_sign_magnitude(raw, bit) == scs_sdk.SCS_TOHOST(raw, bit) == value


# ---- framing a stream -----------------------------------------------------------------

@given(st.lists(st.integers(1, 9), max_size=12))
def test_framer_finds_the_same_frames_under_any_chunking(cuts: list[int]) -> None:
    stream = (H("00 FF") + dynamixel2.instruction_packet(1, dynamixel2.PING) + H("FF")
              + dynamixel2.instruction_packet(2, dynamixel2.READ, H("84 00 04 00")))
    framer, frames, pos = Framer(dynamixel2.parse), [], 0
    for cut in [*cuts, len(stream)]:
        frames += framer.feed(stream[pos : pos + cut])
        pos += cut
    frames += framer.feed(stream[pos:])
    assert [(end, p.servo_id, p.instruction) for end, p in frames] == [
        (12, 1, dynamixel2.PING), (len(stream), 2, dynamixel2.READ)]


def test_drop_partial_forgets_an_unfinished_frame() -> None:
    framer = Framer(dynamixel1.parse)
    assert framer.feed(H("FF FF 01 09 03")) == []  # claims 9 more bytes
    framer.drop_partial()
    assert [p for _, p in framer.feed(H("FF FF 01 02 01 FB"))] == [Packet(1, 1, b"", True)]
