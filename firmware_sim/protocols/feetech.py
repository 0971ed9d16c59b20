"""Feetech SCS/STS codec: Protocol 1.0 framing, per-series word order, status bits.

STS (magnetic encoder) words are little-endian, SCS (potentiometer) words big-endian;
negative values are sign-magnitude.  Sources: scservo_sdk 1.0.0 ``scservo_def.py`` and
``protocol_packet_handler.py``; Feetech SCS protocol translation
(https://wiki.juxitech.com/en/tutorials/accessories/feetech/Feetech-SCS_Communication_Protocol.html).
"""

from __future__ import annotations

from firmware_sim.protocols.dynamixel1 import (
    ACTION,
    PING,
    READ,
    REG_WRITE,
    SYNC_WRITE,
    WRITE,
    packet,
    parse,
)

SYNC_READ = 0x82

# Status error bits (scservo_sdk ERRBIT_*), the same bits as the Status register.
ERR_VOLTAGE = 0x01
ERR_ANGLE_SENSOR = 0x02
ERR_OVERHEAT = 0x04
ERR_OVERCURRENT = 0x08
ERR_OVERLOAD = 0x20

__all__ = [
    "ACTION",
    "ERR_ANGLE_SENSOR",
    "ERR_OVERCURRENT",
    "ERR_OVERHEAT",
    "ERR_OVERLOAD",
    "ERR_VOLTAGE",
    "PING",
    "READ",
    "REG_WRITE",
    "SYNC_READ",
    "SYNC_WRITE",
    "WRITE",
    "packet",
    "parse",
]
