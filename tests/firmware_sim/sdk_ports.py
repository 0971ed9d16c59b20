"""PortHandler subclasses for tests: a fixed packet timeout, and opening pyserial URLs.

The SDKs' packet timeout is wall-clock and tight (about 34 ms); a loaded 2-core machine can
miss it, so the tests give every transaction the same generous budget. The SDKs open ports
with ``serial.Serial``, which knows no URLs; ``Url*Port`` opens them with
``serial.serial_for_url`` instead, the rest of the SDK code is unchanged.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import TypeVar

import dynamixel_sdk as dxl
import scservo_sdk as scs
import serial

from firmware_sim import urlhandler

PACKET_TIMEOUT_MS = 300.0


def _fixed_timeout(port: dxl.PortHandler | scs.PortHandler, packet_length: int) -> None:
    port.setPacketTimeoutMillis(port.timeout_ms)


def _setup_with_url(port: dxl.PortHandler | scs.PortHandler, cflag_baud: int) -> bool:
    """The SDKs' ``setupPort`` with ``serial_for_url`` in place of ``serial.Serial``."""
    if port.is_open:
        port.closePort()
    urlhandler.register()
    port.ser = serial.serial_for_url(port.port_name, baudrate=port.baudrate,
                                     bytesize=serial.EIGHTBITS, timeout=0)
    port.is_open = True
    port.ser.reset_input_buffer()
    port.tx_time_per_byte = (1000.0 / port.baudrate) * 10.0
    return True


class DxlPort(dxl.PortHandler):  # type: ignore[misc]
    timeout_ms = PACKET_TIMEOUT_MS
    setPacketTimeout = _fixed_timeout  # noqa: N815 (the SDK's name)


class DxlUrlPort(DxlPort):
    setupPort = _setup_with_url  # noqa: N815 (the SDK's name)


class ScsPort(scs.PortHandler):  # type: ignore[misc]
    timeout_ms = PACKET_TIMEOUT_MS
    setPacketTimeout = _fixed_timeout  # noqa: N815 (the SDK's name)


class ScsUrlPort(ScsPort):
    setupPort = _setup_with_url  # noqa: N815 (the SDK's name)


P = TypeVar("P", DxlPort, ScsPort)


@contextmanager
def opened(kind: type[P], name: str, baudrate: int = 1_000_000) -> Iterator[P]:
    """An SDK port of ``kind`` on ``name`` (a path or URL), open at ``baudrate``, then closed."""
    port = kind(name)
    port.baudrate = baudrate  # openPort opens at the port's baudrate
    assert port.openPort()
    try:
        yield port
    finally:
        port.closePort()
