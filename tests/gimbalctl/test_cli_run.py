"""``gimbalctl run``: the keyframes named as the camera heads for each, and the first one
reached by a planned move at the keyframes' pace."""

from __future__ import annotations

import csv
import itertools
from pathlib import Path

from .cli_runner import cli, ok

ROOT = Path(__file__).resolve().parents[2]
PORT = "sim://run?clock=manual"  # simulated time: the keyframes take no wall time


def gimbalctl(*args: str) -> str:
    return ok("--port", PORT, *args)


def test_run_names_each_keyframe_and_approaches_the_first_at_the_keyframe_pace(
        tmp_path: Path) -> None:
    gimbalctl("goto", "--joints", "90,20,0")
    record = tmp_path / "run.csv"
    out = gimbalctl("run", str(ROOT / "configs" / "moves" / "orbit.toml"), "--loops", "2",
                    "--record", str(record)).splitlines()
    assert out[0] == "to the start: heading for ahead (1/4)"
    for n in (1, 2):
        for line in ("heading for left, slightly down (2/4)",
                     "heading for the ground, right (3/4)", "heading for ahead again (4/4)"):
            assert f"pass {n}/2: {line}" in out
    assert out.index("pass 1/2: heading for ahead again (4/4)") < \
        out.index("pass 2/2: heading for the ground, right (3/4)")
    assert out[-1].startswith("played 4 keyframes")
    rows = list(csv.DictReader(record.read_text().splitlines()))
    # The approach from pan 90°: a planned move at the keyframes' default pace (half the
    # slowest joint's 180°/s), not a dash at full speed; it ends on the first keyframe.
    peak = 0.0
    for a, b in itertools.pairwise(rows):
        dt = float(b["t_s"]) - float(a["t_s"])
        peak = max(peak, abs(float(b["goal_pan_deg"]) - float(a["goal_pan_deg"])) / dt)
        if all(abs(float(b[f"goal_{n}_deg"])) < 1e-6 for n in ("pan", "tilt", "roll")):
            break
    else:
        raise AssertionError("the approach never reached the first keyframe")
    assert 30 < peak <= 90 * 1.2


def test_a_keyframe_name_must_be_text(tmp_path: Path) -> None:
    script = tmp_path / "move.toml"
    script.write_text('[[keyframe]]\nname = 3\neuler = [0, 0, 0]\n')
    done = cli("--port", PORT, "run", str(script))
    assert done.returncode == 2
    assert "keyframe[0].name: must be a line of text" in done.stderr
