"""Jog in the camera operator's frame, on the command line and from the keyboard alike."""

from __future__ import annotations

import json

import pytest

from tests.gimbalctl.cli_runner import spawn
from tests.gimbalctl.test_cli import Terminal


def attitude(*args: str) -> list[float]:
    """Run the console script (which must succeed), then the camera's (pan, tilt, roll)."""
    for command in (args, ("status",)):
        done = spawn(*command, "--json", script=True)
        assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)["euler_deg"]  # type: ignore[no-any-return]


def test_jog_keeps_the_horizon_level_by_default() -> None:
    assert attitude("goto", "--euler=30,-20,0") == pytest.approx([30, -20, 0], abs=0.3)
    assert attitude("jog", "pan", "15") == pytest.approx([45, -20, 0], abs=0.3)
    assert attitude("jog", "tilt", "10") == pytest.approx([45, -10, 0], abs=0.3)
    _, _, roll = attitude("jog", "pan", "15", "--frame", "camera")
    assert roll == pytest.approx(-2.7, abs=0.3)  # the camera's own up axis: horizon tips


def test_tilt_of_a_rolled_camera_still_looks_up_and_down() -> None:
    attitude("goto", "--euler=0,0,60")
    pan, tilt, roll = attitude("jog", "tilt", "10")
    assert (pan, tilt, roll) == pytest.approx((0, 10, 60), abs=0.3)


def test_interactive_arrows_turn_in_the_operators_frame_when_rolled() -> None:
    attitude("goto", "--euler=20,0,60")
    term = Terminal("jog")
    try:
        term.read_until(b"q quit")
        term.type(b"3\x1b[B\x1b[B")  # step 5°, Down twice: look 10° further down
        term.read_until(b"tilt   10.0", timeout=30)
        term.type(b"q")
    finally:
        code = term.exit_code()
    assert code == 0, term.output.decode(errors="replace")
    pan, tilt, roll = attitude("status")
    assert (pan, tilt, roll) == pytest.approx((20, 10, 60), abs=0.6)
