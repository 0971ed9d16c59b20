"""Feetech STS (little-endian) and SCS (big-endian) backends over ``scservo_sdk`` 1.0.0.

Facts from servo-protocols.md §3 and the SDK sources: the status byte is a bitfield of
hardware faults; there is no broadcast ping, reboot, reset or fast read, and a Lock
register guards the EEPROM.  The SDK's
``PacketHandler(end)`` sets the byte order in a module global, so STS and SCS buses cannot
both be open in one process: opening one family while the other is open is refused.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import scservo_sdk as scs

from gimbalctl.config.models import WireProtocol
from gimbalctl.errors import BusError

from .base import Outcome, ServoBus
from .port import UrlPortMixin
from .sdk import PacketHandler, PortHandler, SdkResults

_open_buses: dict[str, int] = {}  # open buses per family in this process


class FeetechPort(UrlPortMixin, scs.PortHandler):  # type: ignore[misc]
    """The SDK's PortHandler on any port string, with explicit timing and a real clear."""


class _FeetechBus(ServoBus):
    """What STS and SCS share; ``END`` is the SDK's byte-order switch."""

    SDK: ClassVar[SdkResults] = scs
    END: ClassVar[int]
    FIRMWARE_ADDRESS = 0
    # Baud Rate (6) = 0, 1 Mbps as shipped (servo-protocols.md §3.1).
    FACTORY_BAUD = 1_000_000
    # EEPROM writes need Lock (55 on STS, 48 on SCS) cleared first.
    LOCK_REGISTER = "Lock"
    # Goal Speed in steps/s; Acceleration in 100 steps/s² (FTServo_Python sms_sts.py),
    # where the model has it (not the SCS0009).
    PROFILE_REGISTERS = ("Goal_Speed", "Acceleration")
    RESET_REFUSAL = ("{protocol} servos have no factory reset instruction: write the "
                     "registers back with gimbalctl servo write")
    # Status byte bits (scservo_sdk protocol_packet_handler.py ERRBIT_*).
    HARDWARE_BITS: ClassVar[Mapping[int, str]] = {
        0: "input voltage", 1: "encoder", 2: "overheating", 3: "overcurrent", 5: "overload"}

    def open(self) -> ServoBus:
        if not self.is_open:
            others = [family for family, n in _open_buses.items()
                      if n and family != self.protocol]
            if others:
                raise BusError(f"cannot open a {self.protocol} bus on {self.config.port} while "
                               f"a {others[0]} bus is open: scservo_sdk keeps one byte order "
                               f"per process")
            super().open()
            _open_buses[self.protocol] = _open_buses.get(self.protocol, 0) + 1
        return self

    def close(self) -> None:
        if self.is_open:
            _open_buses[self.protocol] -= 1
        super().close()

    def _new_port(self) -> PortHandler:
        return FeetechPort(self.config.port)

    def _new_handler(self) -> PacketHandler:
        return scs.PacketHandler(self.END)  # type: ignore[no-any-return]

    def _status_errors(self, error: int) -> tuple[str, ...]:
        return ()  # every bit is a hardware fault

    def _group_read(self, address: int, size: int,
                    ids: tuple[int, ...]) -> Outcome[dict[int, bytes]]:
        port, handler = self._sdk()
        result = handler.syncReadTx(port, address, size, list(ids), len(ids))
        if result != scs.COMM_SUCCESS:
            return {}, result, {}
        return self._read_replies(size, ids)


class StsBus(_FeetechBus):
    """Feetech STS/SMS (STS3215): little-endian words."""

    protocol: ClassVar[WireProtocol] = "feetech-sts"
    END = 0


class ScsBus(_FeetechBus):
    """Feetech SCS (SCS0009): big-endian words."""

    protocol: ClassVar[WireProtocol] = "feetech-scs"
    END = 1
