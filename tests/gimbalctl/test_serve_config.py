"""The optional [mavlink] table of the config: defaults, errors naming the key, round trip."""

from __future__ import annotations

import tomllib

import pytest

from gimbalctl import ConfigError, default_config
from gimbalctl.config.rig import MavlinkConfig, config_to_toml, parse_config

BUILTIN = tomllib.loads(config_to_toml(default_config()))


def with_mavlink(**table: object) -> dict[str, object]:
    return {**BUILTIN, "mavlink": table}


def test_defaults_when_absent_or_empty() -> None:
    assert default_config().mavlink == MavlinkConfig()
    config = parse_config(with_mavlink(connection="udpout:127.0.0.1:14550"))
    assert config.mavlink == MavlinkConfig("udpout:127.0.0.1:14550", 1, 154, 10.0, None)


def test_every_key_and_the_round_trip() -> None:
    config = parse_config(with_mavlink(connection="tcp:127.0.0.1:5760", system_id=3,
                                       component_id=171, status_hz=25, home=[47.5, 8, 410.5]))
    assert config.mavlink == MavlinkConfig("tcp:127.0.0.1:5760", 3, 171, 25.0,
                                           (47.5, 8.0, 410.5))
    assert parse_config(tomllib.loads(config_to_toml(config))) == config


@pytest.mark.parametrize(("table", "words"), [
    ({"component_id": 0}, "mavlink.component_id: must be 1 to 255, not 0"),
    ({"system_id": 300}, "mavlink.system_id: must be 1 to 255, not 300"),
    ({"status_hz": 0}, "mavlink.status_hz: must be greater than 0"),
    ({"home": [47, 8]}, "mavlink.home: must be [latitude_deg, longitude_deg, altitude_m]"),
    ({"home": [47, 8, "high"]}, "mavlink.home: must be"),
    ({"home": [95, 0, 10]}, "mavlink.home: latitude 95 is outside ±90°"),
    ({"home": [47, -181, 10]}, "mavlink.home: longitude -181 is outside ±180°"),
    ({"home": [47, 8, 1e9]}, "mavlink.home: altitude 1e\\+09 is outside ±100000 m"),
    ({"connection": ""}, "mavlink.connection: must not be empty"),
    ({"conection": "udpin:0.0.0.0:14550"}, "did you mean 'connection'?"),
])
def test_errors_name_the_key(table: dict[str, object], words: str) -> None:
    with pytest.raises(ConfigError, match=words.replace("[", r"\[").replace("]", r"\]")):
        parse_config(with_mavlink(**table))
