"""ROBOTIS Dynamixel backends over ``dynamixel_sdk``: Protocol 2.0 (X series) and 1.0 (AX).

Facts from the ROBOTIS e-Manual (protocol2.md, protocol1.md, the X-series and AX-12A pages)
and servo-protocols.md §1: the Protocol 2.0 status byte carries an error number in bits 0-6
and the Alert bit 0x80, whose cause is in Hardware_Error_Status; Protocol 1.0's status byte
is a bitfield mixing instruction errors and hardware faults, and it has no Sync Read.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import dynamixel_sdk as dxl

from gimbalctl.config.models import WireProtocol

from .base import Outcome, ServoBus, bits_of
from .port import UrlPortMixin
from .sdk import PacketHandler, PortHandler, SdkResults


class DynamixelPort(UrlPortMixin, dxl.PortHandler):  # type: ignore[misc]
    """The SDK's PortHandler on any port string, with explicit timing."""


# Fast Sync Read (0x8A) needs X430/X540 firmware 45, X330 firmware 46 (e-Manual protocol2.md).
FAST_SYNC_READ_FIRMWARE: Mapping[str, int] = {"XL430-W250": 45, "XM430-W350": 45,
                                              "XL330-M288": 46}


# What dynamixel_sdk waits (protocol2_packet_handler.broadcastPing, port_handler): for a
# broadcast ping, the wire time of a 14-byte reply from every ID, plus 3 ms an ID, plus 16 ms;
# for a ping nobody answers, twice its 16 ms latency timer plus 2 ms, plus the bytes.
_PING_TIMEOUT_MS = 35.0


def _broadcast_wait_ms(baudrate: int) -> float:
    """How long the SDK waits for the replies to one broadcast ping, ms."""
    slots: int = dxl.MAX_ID
    return 14 * slots * 10_000.0 / baudrate + 3.0 * slots + 16.0


class _DynamixelBus(ServoBus):
    """What both Dynamixel protocols share: the SDK and its result codes."""

    SDK: ClassVar[SdkResults] = dxl
    PROTOCOL_VERSION: ClassVar[float]

    def _new_port(self) -> PortHandler:
        return DynamixelPort(self.config.port)

    def _new_handler(self) -> PacketHandler:
        return dxl.PacketHandler(self.PROTOCOL_VERSION)  # type: ignore[no-any-return]


class Protocol2Bus(_DynamixelBus):
    """Dynamixel Protocol 2.0: broadcast ping, (fast) sync read, reboot, factory reset."""

    protocol: ClassVar[WireProtocol] = "dynamixel2"
    PROTOCOL_VERSION = 2.0
    FIRMWARE_ADDRESS = 6
    # X series Baud Rate (8) = 1 as shipped (e-Manual control_table_baudrate_2.md).
    FACTORY_BAUD = 57600
    # Profile_Velocity 0.229 rpm, Profile_Acceleration 214.577 rev/min² (velocity-based).
    PROFILE_REGISTERS = ("Profile_Velocity", "Profile_Acceleration")
    HAS_REBOOT = True
    # Hardware Error Status (70), e-Manual control_table_shutdown.md.
    HARDWARE_ERROR_REGISTER = "Hardware_Error_Status"
    HARDWARE_BITS: ClassVar[Mapping[int, str]] = {
        0: "input voltage", 2: "overheating", 3: "encoder", 4: "electrical shock",
        5: "overload"}
    ALERT = 0x80
    ERROR_NUMBERS: ClassVar[Mapping[int, str]] = {
        1: "result fail", 2: "instruction error", 3: "CRC error", 4: "data range error",
        5: "data length error", 6: "data limit error", 7: "access error"}
    #: None: use Fast Sync Read when every attached servo's firmware has it.
    use_fast_sync_read: bool | None = None

    def _status_errors(self, error: int) -> tuple[str, ...]:
        number = error & ~self.ALERT
        return (self.ERROR_NUMBERS.get(number, f"error {number}"),) if number else ()

    def _has_alert(self, error: int) -> bool:
        return bool(error & self.ALERT)

    @property
    def fast_sync_read(self) -> bool:
        """Whether sync reads use Fast Sync Read."""
        if self.use_fast_sync_read is not None:
            return self.use_fast_sync_read
        return bool(self.models) and all(
            self.firmwares.get(i, 0) >= FAST_SYNC_READ_FIRMWARE.get(m.name, 256)
            for i, m in self.models.items())

    def _group_read(self, address: int, size: int,
                    ids: tuple[int, ...]) -> Outcome[dict[int, bytes]]:
        fast = self.fast_sync_read
        port, handler = self._sdk()
        result = handler.syncReadTx(port, address, size, list(ids), len(ids), fast)
        if result != dxl.COMM_SUCCESS:
            return {}, result, {}
        return self._fast_replies(size, ids) if fast else self._read_replies(size, ids)

    def _fast_replies(self, size: int, ids: tuple[int, ...]) -> Outcome[dict[int, bytes]]:
        """Split the one combined Fast Sync Read status: ERR ID DATA CRC per servo."""
        port, handler = self._sdk()
        self._replies_on_the_wire()
        raw, result, _ = handler.fastSyncReadRx(port, dxl.BROADCAST_ID, (size + 4) * len(ids))
        if result != dxl.COMM_SUCCESS:
            return {}, result, {}
        starts = range(0, (size + 4) * len(ids), size + 4)  # this runs right after a reply
        data = {raw[n + 1]: bytes(raw[n + 2:n + 2 + size]) for n in starts}
        if data.keys() != set(ids):
            return {}, dxl.COMM_RX_CORRUPT, {}
        return data, result, {raw[n + 1]: raw[n] for n in starts}

    def _find(self, ids: set[int]) -> dict[int, int]:
        """A ping each for a few IDs, else one broadcast ping, whichever is over sooner:
        every servo answers a broadcast in its own slot of a fixed window, which the SDK
        waits out whole (``_broadcast_wait_ms``), while an ID that does not answer a ping
        of its own costs one reply timeout (``_PING_TIMEOUT_MS``)."""
        if len(ids) * _PING_TIMEOUT_MS < _broadcast_wait_ms(self.baudrate):
            return super()._find(ids)

        def attempt() -> Outcome[dict[int, int]]:
            found, result = self._sdk()[1].broadcastPing(self._open_port())
            return {i: int(v[0]) for i, v in found.items() if i in ids}, result, {}
        try:
            return self._run((), attempt, "a broadcast ping", retries=0)
        except TimeoutError:
            return {}

    def reboot(self, servo_id: int) -> None:
        self._command(servo_id, "reboot",
                      lambda: self._sdk()[1].reboot(self._open_port(), servo_id))

    # e-Manual protocol2.md "Factory Reset": 0xFF all, 0x01 all but ID, 0x02 all but ID and baud.
    RESET_OPTIONS: ClassVar[Mapping[tuple[bool, bool], int]] = {
        (False, False): 0xFF, (True, False): 0x01, (True, True): 0x02}
    RESET_REFUSAL = "Protocol 2.0 cannot keep the baud without the ID: add --keep-id"

    def _reset_servo(self, servo_id: int, option: int) -> tuple[int, int]:
        return self._sdk()[1].factoryReset(self._open_port(), servo_id, option)


class Protocol1Bus(_DynamixelBus):
    """Dynamixel Protocol 1.0: no sync read (servos are read one by one), no reboot."""

    protocol: ClassVar[WireProtocol] = "dynamixel1"
    PROTOCOL_VERSION = 1.0
    FIRMWARE_ADDRESS = 2
    HAS_SYNC_READ = False
    # AX-12A Baud Rate (4) = 1, 1 Mbps as shipped (e-Manual ax-12a.md).
    FACTORY_BAUD = 1_000_000
    # Moving_Speed 0.111 rpm; the AX-12A has no acceleration register.
    PROFILE_REGISTERS = ("Moving_Speed", None)
    # Status byte bits (e-Manual protocol1.md "Status Packet").
    HARDWARE_BITS: ClassVar[Mapping[int, str]] = {0: "input voltage", 2: "overheating",
                                                  5: "overload"}
    INSTRUCTION_BITS: ClassVar[Mapping[int, str]] = {
        1: "angle limit error", 3: "range error", 4: "checksum error", 6: "instruction error"}

    def _status_errors(self, error: int) -> tuple[str, ...]:
        return bits_of(error, self.INSTRUCTION_BITS)

    # Protocol 1.0's only reset restores every setting, ID (to 1) and baud (to 1 Mbps) too.
    RESET_OPTIONS: ClassVar[Mapping[tuple[bool, bool], int]] = {(False, False): 0}
    RESET_REFUSAL = ("Protocol 1.0 has one factory reset, which also sets the ID to 1 and "
                     "the baud to 1000000: run it without --keep-id/--keep-baud")

    def _reset_servo(self, servo_id: int, option: int) -> tuple[int, int]:
        return self._sdk()[1].factoryReset(self._open_port(), servo_id)
