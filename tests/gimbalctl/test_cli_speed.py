"""``--speed`` caps the camera's angular speed and ``--duration`` is the move's time, as
the recording shows: the command line (in this process) on the simulator, on measured time."""

from __future__ import annotations

import csv
import itertools
import json
import math
from pathlib import Path

import pytest

from gimbalctl import GimbalModel
from gimbalctl.config.rig import default_config
from gimbalctl.orientation.quaternion import Quaternion

from .cli_runner import ok

MODEL = GimbalModel.from_config(default_config())
NAMES = ("pan", "tilt", "roll")


def goto(*args: str) -> dict[str, object]:
    port = "sim://speed?clock=manual"  # simulated time: the moves take no wall time
    return json.loads(ok("--port", port, "goto", *args, "--json"))  # type: ignore[no-any-return]


def rows(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(path.read_text().splitlines()))


def camera(row: dict[str, str], kind: str) -> Quaternion:
    return MODEL.forward([math.radians(float(row[f"{kind}_{n}_deg"])) for n in NAMES])


def peak_speed(table: list[dict[str, str]], kind: str, window: int) -> float:
    """The camera's fastest turn, °/s, over ``window`` cycles of the recording."""
    best = 0.0
    for a, b in zip(table, table[window:], strict=False):
        dt = float(b["t_s"]) - float(a["t_s"])
        best = max(best, math.degrees(camera(a, kind).angle_to(camera(b, kind))) / dt)
    return best


@pytest.mark.parametrize(("target", "path"), [("-30,10,0", "auto"), ("25,-15,10", "joint"),
                                              ("-20,30,-10", "orientation")])
def test_speed_caps_the_cameras_peak_angular_speed(tmp_path: Path, target: str,
                                                   path: str) -> None:
    goto("--joints", "0,0,0")
    record = tmp_path / "move.csv"
    goto(f"--euler={target}", "--speed", "10", "--path", path, "--record", str(record))
    table = rows(record)
    commanded = peak_speed(table, "goal", 1)
    assert 8 < commanded <= 10 * 1.01  # the cap, and the move does go at about it
    # What the servos did, over half a second: a servo that lags its goals catches up a
    # little faster than they move (and position ticks are 0.088°).
    assert peak_speed(table, "measured", 50) <= 10 * 1.1


def test_duration_is_the_moves_time(tmp_path: Path) -> None:
    goto("--joints", "0,0,0")
    record = tmp_path / "move.csv"
    out = goto("--euler=20,-10,0", "--duration", "3", "--record", str(record))
    assert out["planned"]["duration_s"] == pytest.approx(3.0, abs=1e-9)  # type: ignore[index]
    table = rows(record)
    final = [float(table[-1][f"goal_{n}_deg"]) for n in NAMES]
    arrived = next(float(r["t_s"]) for r in table
                   if all(abs(float(r[f"goal_{n}_deg"]) - f) < 1e-9
                          for n, f in zip(NAMES, final, strict=True)))
    cycle = max(float(b["t_s"]) - float(a["t_s"]) for a, b in itertools.pairwise(table))
    assert 3.0 - cycle <= arrived - float(table[0]["t_s"]) <= 3.0 + cycle
