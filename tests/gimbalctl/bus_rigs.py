"""Gimbal configs and sim:// ports for the bus tests: one rig per protocol."""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from pathlib import Path

from gimbalctl.config.models import WireProtocol, servo_model
from gimbalctl.config.rig import GimbalConfig, parse_config

RIGS: dict[WireProtocol, tuple[str, str, str]] = {
    "dynamixel2": ("XM430-W350", "XL430-W250", "XL330-M288"),
    "dynamixel1": ("AX-12A", "AX-12A", "AX-12A"),
    "feetech-sts": ("STS3215", "STS3215", "STS3215"),
    "feetech-scs": ("SCS0009", "SCS0009", "SCS0009"),
}
PROTOCOLS = tuple(RIGS)
AXES = (("pan", "z"), ("tilt", "y"), ("roll", "x"))
DIRECTIONS = (1, -1, 1)
_names = itertools.count()


def sim_url(protocol: WireProtocol, *options: str, models: Sequence[str] | None = None) -> str:
    """A fresh in-process bus (no state file, no wire timing) with the rig's servos 1-3."""
    servos = ",".join(f"{i}:{m}" for i, m in enumerate(models or RIGS[protocol], start=1))
    query = "&".join(("state=none", "timing=none", f"servos={servos}", *options))
    return f"sim://bus{next(_names)}?{query}"


def rig_config(protocol: WireProtocol, port: str, *, models: Sequence[str] | None = None,
               limits: tuple[float, float] = (-90.0, 90.0), zero_ticks: int | None = None,
               timeout_ms: int = 20, retries: int = 2) -> GimbalConfig:
    """A three-axis gimbal of the rig's models on ``port``, zero at mid-range."""
    axes: list[dict[str, object]] = []
    for (name, letter), model, direction in zip(AXES, models or RIGS[protocol], DIRECTIONS,
                                                strict=True):
        spec = servo_model(model)
        zero = (spec.tick_max + 1) // 2 if zero_ticks is None else zero_ticks
        axes.append({"name": name, "axis": letter, "servo": {"id": len(axes) + 1,
                                                             "model": model},
                     "min_deg": limits[0], "max_deg": limits[1], "zero_ticks": zero,
                     "direction": direction, "max_speed_dps": 180.0, "max_accel_dps2": 720.0})
    return parse_config({"name": f"{protocol} test rig",
                         "bus": {"protocol": protocol, "port": port, "baudrate": 1_000_000,
                                 "timeout_ms": timeout_ms, "retries": retries},
                         "axes": axes})


def logged_frames(path: Path, direction: str = "tx") -> list[bytes]:
    """The frames of a sim bus log going one way."""
    lines = path.read_text().splitlines() if path.exists() else []
    return [bytes.fromhex(rec["hex"]) for rec in map(json.loads, lines)
            if rec["dir"] == direction]
