"""The servos on a simulated bus: from a ``servos=`` spec or a gimbalctl config file.

A rig built here is one already set up, as a user's gimbal is: each servo at its ID and at the
line's baud, with Return Delay Time 0.
"""

from __future__ import annotations

from pathlib import Path

from firmware_sim.servo import SimServo

DEFAULT_BAUDRATE = 1_000_000
DEFAULT_SERVOS = "1:XM430-W350,2:XM430-W350,3:XM430-W350"
RETURN_DELAY_ITEM = "Return_Delay_Time"  # every model has it, under this name


def make_servo(model: str, servo_id: int, baudrate: int) -> SimServo:
    """A servo set up for the rig: at ``servo_id`` and ``baudrate``, replying without delay."""
    servo = SimServo(model, servo_id, baudrate)
    servo.poke_item(RETURN_DELAY_ITEM, 0)
    return servo


def parse_servos(spec: str, baudrate: int = DEFAULT_BAUDRATE) -> list[SimServo]:
    """Servos from ``ID:MODEL[@BAUD],...``; BAUD defaults to ``baudrate``."""
    servos = []
    for item in (part.strip() for part in spec.split(",")):
        ident, colon, rest = item.partition(":")
        model, at, baud = rest.partition("@")
        try:
            if not (colon and model):
                raise ValueError("expected ID:MODEL[@BAUD]")
            servos.append(make_servo(model, int(ident), int(baud) if at else baudrate))
        except ValueError as e:
            raise ValueError(f"option servos={item}: {e}") from None
    ids = [s.servo_id for s in servos]
    if len(set(ids)) != len(ids):
        raise ValueError(f"option servos={spec}: duplicate servo id")
    return servos


def default_rig() -> list[SimServo]:
    """Three XM430-W350 at IDs 1-3, 1 Mbps: the built-in gimbal's servos."""
    return parse_servos(DEFAULT_SERVOS)


def rig_from_config(path: str | Path) -> tuple[list[SimServo], int]:
    """The servos of a gimbalctl config's ``[[axes]]`` at its ``bus.baudrate``, and that baud."""
    import tomllib  # here: a rig from a spec (the usual one) needs no TOML parser

    with Path(path).open("rb") as f:
        config = tomllib.load(f)
    baudrate = config.get("bus", {}).get("baudrate", DEFAULT_BAUDRATE)
    if not isinstance(baudrate, int):
        raise ValueError(f"{path}: bus.baudrate must be an integer")
    servos = []
    for n, axis in enumerate(config.get("axes", [])):
        servo = axis.get("servo")
        if not (isinstance(servo, dict) and isinstance(servo.get("id"), int)
                and isinstance(servo.get("model"), str)):
            raise ValueError(f"{path}: axes[{n}].servo must be {{id = INT, model = STR}}")
        try:
            servos.append(make_servo(servo["model"], servo["id"], baudrate))
        except ValueError as e:
            raise ValueError(f"{path}: axes[{n}].servo: {e}") from None
    if not servos:
        raise ValueError(f"{path}: no [[axes]] with a servo")
    return servos, baudrate
