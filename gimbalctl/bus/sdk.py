"""The SDK objects the backends use, typed: the calls both SDKs share, by their own names.

``dynamixel_sdk`` and ``scservo_sdk`` ship no types; these Protocols (LeRobot's
``motors_bus.py`` does the same) list what gimbalctl calls, so the bus code type-checks
against one interface and a new backend sees what it has to supply.  A method one protocol
lacks (Fast Sync Read, broadcast ping, reboot, factory reset) is called only by the backend
whose SDK has it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol


class SdkResults(Protocol):
    """The result codes of an SDK module (``COMM_*``, the same numbers in both)."""

    COMM_SUCCESS: int
    COMM_RX_TIMEOUT: int
    COMM_RX_CORRUPT: int
    COMM_PORT_BUSY: int
    COMM_TX_FAIL: int


class PacketSink(Protocol):
    """What an SDK writes an instruction packet to: a port, or ``PacketRecorder``."""

    is_using: bool  # the SDK's mark of a transaction under way

    def clearPort(self) -> None: ...  # noqa: N802 (the SDK's names)
    def writePort(self, packet: Sequence[int]) -> int: ...  # noqa: N802


class PacketRecorder:
    """Keeps the packet an SDK writes instead of sending it, so a packet can be built
    ahead of the moment it is sent (the SDK's own bytes, CRC and stuffing included)."""

    is_using = False
    packet = b""

    def clearPort(self) -> None:  # noqa: N802
        """Nothing to clear: no byte is ever read here."""

    def writePort(self, packet: Sequence[int]) -> int:  # noqa: N802
        self.packet = bytes(packet)
        return len(packet)


class PortHandler(PacketSink, Protocol):
    """An SDK ``PortHandler`` with ``UrlPortMixin``'s timing and recovery."""

    baudrate: int
    timeout_ms: float

    @property
    def clock(self) -> Any: ...

    def setupPort(self, cflag_baud: int) -> bool: ...  # noqa: N802 (the SDK's names)
    def setBaudRate(self, baudrate: int) -> bool: ...  # noqa: N802
    def closePort(self) -> None: ...  # noqa: N802
    def recover(self) -> None: ...


class PacketHandler(Protocol):
    """An SDK packet handler: every call takes the port and returns the SDK's result code,
    and the status byte where a servo answers."""

    def ping(self, port: PortHandler, servo_id: int) -> tuple[int, int, int]: ...
    def readTx(self, port: PortHandler, servo_id: int, address: int,  # noqa: N802
               length: int) -> int: ...
    def writeTxRx(self, port: PortHandler, servo_id: int, address: int,  # noqa: N802
                  length: int, data: list[int]) -> tuple[int, int]: ...
    def readRx(self, port: PortHandler, servo_id: int,  # noqa: N802
               length: int) -> tuple[list[int], int, int]: ...
    def syncReadTx(self, port: PortHandler, start_address: int, data_length: int,  # noqa: N802
                   param: list[int], param_length: int, *fast_option: bool) -> int: ...
    def fastSyncReadRx(self, port: PortHandler, servo_id: int,  # noqa: N802
                       length: int) -> tuple[list[int], int, Any]: ...
    def syncWriteTxOnly(self, port: PacketSink, start_address: int,  # noqa: N802
                        data_length: int, param: list[int], param_length: int) -> int: ...
    def broadcastPing(self, port: PortHandler) -> tuple[dict[int, list[int]], int]: ...  # noqa: N802
    def reboot(self, port: PortHandler, servo_id: int) -> tuple[int, int]: ...
    def factoryReset(self, port: PortHandler, servo_id: int,  # noqa: N802
                     *option: int) -> tuple[int, int]: ...
    def getTxRxResult(self, result: int) -> str: ...  # noqa: N802
