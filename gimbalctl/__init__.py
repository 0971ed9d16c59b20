"""gimbalctl: a pan-tilt-roll gimbal controller for serial-bus servos.

The public names live here; see README.md for the tour.
"""

from gimbalctl.config import GimbalConfig, default_config, load_config, resolve_config
from gimbalctl.errors import (
    BusError,
    BusTimeoutError,
    ConfigError,
    GimbalError,
    MotionError,
    MoveTimeoutError,
    PortError,
    ServoFaultError,
    UnreachableError,
)
from gimbalctl.euler import EulerSequence
from gimbalctl.kinematics import GimbalModel, Joint
from gimbalctl.quaternion import Quaternion

__version__ = "0.1.0"

__all__ = [
    "BusError",
    "BusTimeoutError",
    "ConfigError",
    "EulerSequence",
    "GimbalConfig",
    "GimbalError",
    "GimbalModel",
    "Joint",
    "MotionError",
    "MoveTimeoutError",
    "PortError",
    "Quaternion",
    "ServoFaultError",
    "UnreachableError",
    "default_config",
    "load_config",
    "resolve_config",
]
