"""gimbalctl: a pan-tilt-roll gimbal controller for serial-bus servos.

The public names live here (see README.md for the tour).  They are loaded on
first use, so ``import gimbalctl`` and ``gimbalctl --help`` stay fast.

The folders are layers, lowest first; each imports only from those below it (a test,
tests/gimbalctl/test_layers.py, holds every import to that):

- ``errors``, ``debuglog``, ``bounds``, ``plain``: the error tree, logging, input
  bounds, plain JSON records;
- ``orientation/``: quaternions, Euler sequences, targets, frames, regions of attitudes;
- ``config/``: the config a rig is made of, the servo models, the servo families;
- ``mechanism/``: kinematics and the joint solver, the joint-limit rule, calibration;
- ``analysis/``: where a mechanism locks, and how the axis orders rank;
- ``motion/``: trajectories, planned moves, keyframes, braking, tracking, inputs;
- ``bus/``: the servo bus over both SDKs, and the gimbal's three joints on it;
- ``control/``: the loop's cycle, its clock, timing and telemetry, the execution mode,
  the background loop, and the driver that carries the Gimbal's verbs out;
- ``gimbal``, ``records``: the Gimbal (the Python API) and its JSON records;
- ``servo/``: one servo at a time (registers, identity, setup);
- ``plot/``: pictures (the ``plot`` extra);
- ``serve/`` and ``cli/``: the long-running controller and the command line, on top.
"""

from __future__ import annotations

import importlib

TYPE_CHECKING = False  # (typing's own costs an import on every start; mypy reads this one)

_HOMES = {
    "gimbalctl.config.rig": ("GimbalConfig", "default_config", "load_config", "resolve_config"),
    "gimbalctl.errors": ("BusError", "BusTimeoutError", "ConfigError", "GimbalError",
                         "MotionError", "MoveTimeoutError", "PortError", "ServoFaultError",
                         "UnreachableError"),
    "gimbalctl.orientation.euler": ("EulerSequence",),
    "gimbalctl.gimbal": ("Gimbal", "GimbalLike", "GimbalStatus"),
    "gimbalctl.motion.keyframes": ("Keyframe",),
    "gimbalctl.motion.keyframe_file": ("load_keyframes",),
    "gimbalctl.motion.trajectory": ("Plan",),
    "gimbalctl.mechanism.kinematics": ("GimbalModel", "Joint"),
    "gimbalctl.orientation.quaternion": ("Quaternion",),
    "gimbalctl.orientation.targets": ("HOME", "Euler", "JointAngles", "LookAt", "Rate", "Turn"),
}
_WHERE = {name: module for module, names in _HOMES.items() for name in names}
__all__ = [
    "HOME",
    "BusError",
    "BusTimeoutError",
    "ConfigError",
    "Euler",
    "EulerSequence",
    "Gimbal",
    "GimbalConfig",
    "GimbalError",
    "GimbalLike",
    "GimbalModel",
    "GimbalStatus",
    "Joint",
    "JointAngles",
    "Keyframe",
    "LookAt",
    "MotionError",
    "MoveTimeoutError",
    "Plan",
    "PortError",
    "Quaternion",
    "Rate",
    "ServoFaultError",
    "Turn",
    "UnreachableError",
    "default_config",
    "load_config",
    "load_keyframes",
    "resolve_config",
]


def __getattr__(name: str) -> Any:
    """Import a public name's module the first time the name is used; ``__version__`` is the
    installed package's (read only when asked: importlib.metadata is slow to import)."""
    if name == "__version__":
        from importlib.metadata import version

        return version("gimbalctl")
    try:
        module = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module 'gimbalctl' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


if TYPE_CHECKING:
    from typing import Any

    from gimbalctl.config.rig import GimbalConfig, default_config, load_config, resolve_config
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
    from gimbalctl.gimbal import Gimbal, GimbalLike, GimbalStatus
    from gimbalctl.mechanism.kinematics import GimbalModel, Joint
    from gimbalctl.motion.keyframe_file import load_keyframes
    from gimbalctl.motion.keyframes import Keyframe
    from gimbalctl.motion.trajectory import Plan
    from gimbalctl.orientation.euler import EulerSequence
    from gimbalctl.orientation.quaternion import Quaternion
    from gimbalctl.orientation.targets import HOME, Euler, JointAngles, LookAt, Rate, Turn
