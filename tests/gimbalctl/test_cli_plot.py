"""``gimbalctl plot`` and the recordings it reads: a real move recorded on the simulator,
drawn to a real PNG (the commands in this process, with no display to open a window on)."""

from __future__ import annotations

import csv
import json
import math
import textwrap
from pathlib import Path

import pytest
from matplotlib.image import imread

from . import cli_runner
from .cli_runner import Environment, Outcome, spawn

TAB_BLUE, TAB_RED = (31, 119, 180), (214, 39, 40)  # goal lines, the orientation error
NO_DISPLAY: Environment = {"DISPLAY": None, "WAYLAND_DISPLAY": None}


def gimbalctl(*args: str) -> Outcome:
    """``gimbalctl ARGS`` in this process, without a display (so no window opens)."""
    return cli_runner.cli(*args, env=NO_DISPLAY)


def ok(*args: str) -> str:
    return cli_runner.ok(*args, env=NO_DISPLAY)


def has_colour(image: object, rgb: tuple[int, int, int]) -> bool:
    pixels = (image * 255).round().astype(int)[:, :, :3]  # type: ignore[operator]
    return bool(((abs(pixels - rgb)).sum(axis=2) < 30).any())


@pytest.mark.parametrize("suffix", [".csv", ".jsonl"])
def test_a_recorded_move_is_drawn_to_a_png(tmp_path: Path, suffix: str) -> None:
    record = tmp_path / f"move{suffix}"
    ok("--port", "sim://plot?clock=manual", "goto", "--euler=-30,10,0", "--record", str(record))
    summary = json.loads(ok("plot", str(record), "--json"))
    png = Path(summary["png"])
    assert png == record.with_suffix(".png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = imread(png)
    assert image.shape[:2] == (1400, 900)  # three axes and four shared panels
    assert has_colour(image, TAB_BLUE) and has_colour(image, TAB_RED)
    assert summary["axes"] == ["pan", "tilt", "roll"]
    assert 10 < summary["peak_speed_dps"]["pan"] < 400  # pan turned -30°
    assert summary["min_lock_distance_deg"] == pytest.approx(80, abs=1)  # tilt reached 10°
    out = ok("plot", str(record), "--output", str(tmp_path / "other.png"))
    assert out.splitlines()[-1] == f"picture written to {tmp_path / 'other.png'}"
    assert (tmp_path / "other.png").stat().st_size > 10_000


def test_recordings_name_columns_by_axis_with_units_and_carry_health(tmp_path: Path) -> None:
    record = tmp_path / "move.csv"
    ok("--port", "sim://plot-health?clock=manual", "goto", "--joints=20,0,0", "--record",
       str(record))
    rows = list(csv.DictReader(record.read_text().splitlines()))
    assert list(rows[0])[:7] == ["t_s", "target_w", "target_x", "target_y", "target_z",
                                 "goal_pan_deg", "measured_pan_deg"]
    for name in ("pan", "tilt", "roll"):
        temperatures = [float(r[f"temperature_{name}_c"]) for r in rows
                        if r[f"temperature_{name}_c"]]
        assert temperatures and all(0 < t < 100 for t in temperatures)
        assert any(r[f"load_{name}_pct"] for r in rows)
    speeds = [float(r["velocity_pan_dps"]) for r in rows[1:]]
    measured = [float(r["measured_pan_deg"]) for r in rows]
    times = [float(r["t_s"]) for r in rows]
    travelled = sum(s * (b - a) for s, a, b in zip(speeds, times, times[1:], strict=False))
    assert travelled == pytest.approx(measured[-1] - measured[0], abs=0.01)
    assert max(speeds) > 20 and all(math.isfinite(float(r["lock_distance_deg"])) for r in rows)


def test_bad_recordings_are_refused_in_one_line(tmp_path: Path) -> None:
    notes = tmp_path / "notes.csv"
    notes.write_text("a,b\n1,2\n")
    for path, words in ((notes, "not a gimbalctl recording"),
                        (tmp_path / "missing.csv", "cannot read"),
                        (Path("/dev/zero"), "larger than 256 MB")):
        done = gimbalctl("plot", str(path))
        assert done.returncode == 2, done.stderr
        assert done.stderr.count("\n") == 1 and words in done.stderr, done.stderr


def test_without_matplotlib_plot_names_the_extra(tmp_path: Path) -> None:
    record = tmp_path / "move.jsonl"
    ok("--port", "sim://plot-bare", "jog", "pan", "5", "--record", str(record))
    (tmp_path / "sitecustomize.py").write_text(textwrap.dedent("""
        import sys

        class NoMatplotlib:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] == "matplotlib":
                    raise ImportError("No module named 'matplotlib'")
                return None

        sys.meta_path.insert(0, NoMatplotlib())
    """))
    # A start-up hook hides matplotlib from a process of its own.
    done = spawn("plot", str(record), script=True, timeout=120,
                 env={**NO_DISPLAY, "PYTHONPATH": str(tmp_path)})
    assert done.returncode == 2
    assert done.stderr.strip() == ("gimbalctl: error: plot needs matplotlib: pip install "
                                   "'gimbalctl[plot]'")
    assert not record.with_suffix(".png").exists()
