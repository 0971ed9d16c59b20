"""Feetech STS (little-endian) and SCS (big-endian) backends over ``scservo_sdk`` 1.0.0.

Facts from servo-protocols.md §3 and the SDK sources: the status byte is a bitfield of
hardware faults; there is no broadcast ping, reboot, reset or fast read.  The SDK's
``PacketHandler(end)`` sets the byte order in a module global, so STS and SCS buses cannot
both be open in one process: opening one family while the other is open is refused.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import scservo_sdk as scs

from gimbalctl.errors import BusError
from gimbalctl.models import Protocol, ServoModel

from .base import Outcome, ServoBus, Unit
from .port import UrlPortMixin

_open_buses: dict[str, int] = {}  # open buses per family in this process


class FeetechPort(UrlPortMixin, scs.PortHandler):  # type: ignore[misc]
    """The SDK's PortHandler on any port string, with explicit timing and a real clear."""


class _FeetechBus(ServoBus):
    """What STS and SCS share; ``END`` is the SDK's byte-order switch."""

    SDK: ClassVar[Any] = scs
    END: ClassVar[int]
    FIRMWARE_ADDRESS = 0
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

    def _new_port(self) -> Any:
        return FeetechPort(self.config.port)

    def _new_handler(self) -> Any:
        return scs.PacketHandler(self.END)


    def _status_errors(self, error: int) -> tuple[str, ...]:
        return ()  # every bit is a hardware fault

    def _group_read(self, address: int, size: int,
                    ids: tuple[int, ...]) -> Outcome[dict[int, bytes]]:
        result = self._handler.syncReadTx(self._port, address, size, list(ids), len(ids))
        if result != scs.COMM_SUCCESS:
            return {}, result, {}
        return self._read_replies(size, ids)

    def _velocity_unit_dps(self, model: ServoModel) -> float:
        return model.deg_per_tick  # Present Speed counts steps per second

    def _profile_units(self, model: ServoModel) -> tuple[Unit, Unit | None]:
        # Goal Speed in steps/s; Acceleration in 100 steps/s² (FTServo_Python sms_sts.py),
        # where the model has it (not the SCS0009).
        accel = (("Acceleration", 100.0 * model.deg_per_tick)
                 if "Acceleration" in model.registers else None)
        return ("Goal_Speed", model.deg_per_tick), accel


class StsBus(_FeetechBus):
    """Feetech STS/SMS (STS3215): little-endian words."""

    protocol: ClassVar[Protocol] = "feetech-sts"
    END = 0


class ScsBus(_FeetechBus):
    """Feetech SCS (SCS0009): big-endian words."""

    protocol: ClassVar[Protocol] = "feetech-scs"
    END = 1
