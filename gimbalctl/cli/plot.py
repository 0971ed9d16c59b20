"""``gimbalctl plot``: a picture of a move recorded with ``--record``."""

from __future__ import annotations

import math
import os
import sys

import click

from gimbalctl.cli.exit_codes import BAD_INPUT
from gimbalctl.cli.params import json_option
from gimbalctl.cli.session import emit_json, fail

PLOT_EXTRA = "pip install 'gimbalctl[plot]'"


def _has_display() -> bool:
    """A desktop session to open a window in (X11, Wayland, or a macOS or Windows one)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or \
        sys.platform in ("darwin", "win32")


def _peak(values: list[float]) -> float:
    finite = [abs(v) for v in values if not math.isnan(v)]
    return round(max(finite), 3) if finite else 0.0


@click.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--output", "-o", type=click.Path(dir_okay=False), metavar="FILE.png",
              help="Where to write the picture. Default: FILE with the suffix .png.")
@click.option("--show/--no-show", default=None,
              help="Open a window too. Default: when a display exists.")
@json_option
def plot(file: str, output: str | None, show: bool | None, as_json: bool) -> None:
    """Draw a recording (goto, jog or run --record FILE, CSV or JSON lines) as a PNG.

    Per axis, the goal against the measured angle; then each joint's speed, the
    orientation error and the distance to gimbal lock (a pan-tilt head's keyhole),
    and the servos' load and temperature, all over time.  Needs matplotlib: pip
    install 'gimbalctl[plot]'.
    """
    from pathlib import Path

    from gimbalctl.control.telemetry import read_recording

    try:
        recording = read_recording(file)  # checked before matplotlib is even looked for
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="FILE") from None
    png = output or str(Path(file).with_suffix(".png"))
    if Path(png).resolve() == Path(file).resolve():
        raise click.BadParameter("would overwrite the recording", param_hint="--output")
    try:
        from gimbalctl.plot.telemetry import plot_recording
    except ImportError:
        fail(f"plot needs matplotlib: {PLOT_EXTRA}", code=BAD_INPUT)
    window = _has_display() if show is None else show
    plot_recording(recording, png, show=window)
    t = recording.columns["t_s"]
    peaks = {n: _peak(recording.axis("velocity", n)) for n in recording.names}
    error = _peak(recording.columns["orientation_error_deg"])
    lock = round(min(recording.columns["lock_distance_deg"]), 3)
    duration = round(t[-1] - t[0], 4)
    if as_json:
        emit_json({"png": png, "rows": len(t), "duration_s": duration,
                   "axes": list(recording.names), "peak_speed_dps": peaks,
                   "max_orientation_error_deg": error, "min_lock_distance_deg": lock})
        return
    speeds = ", ".join(f"{n} {v:.1f}" for n, v in peaks.items())
    click.echo(f"{file}: {len(t)} cycles over {duration:.2f} s; peak joint speed °/s: "
               f"{speeds}; orientation error up to {error:.3f}°; at least {lock:.1f}° from "
               f"{recording.lock}")
    click.echo(f"picture written to {png}")


COMMANDS = (plot,)
