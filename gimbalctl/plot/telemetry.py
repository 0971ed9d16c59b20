"""A recorded move as a picture: what the gimbal was told, what it did, and how it fared.

Needs matplotlib (``pip install 'gimbalctl[plot]'``); only ``gimbalctl plot`` imports this
module, so the core stays free of it.  The PNG is drawn on a Figure of its own with the
Agg backend (no display needed); a window is opened through pyplot only when asked.
"""

from __future__ import annotations

import os

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gimbalctl.control.telemetry import Recording


def draw(recording: Recording, figure: Figure) -> None:
    """Per axis, goal against measured; then joint speed, orientation error with the
    distance to gimbal lock (a pan-tilt head's keyhole), servo load and temperature; all
    over time."""
    t = recording.columns["t_s"]
    names = recording.names
    rows = len(names) + 4
    panels = figure.subplots(rows, 1, sharex=True)
    for panel, name in zip(panels, names, strict=False):
        panel.plot(t, recording.axis("goal", name), label="goal", linewidth=1.2)
        panel.plot(t, recording.axis("measured", name), label="measured", linewidth=1.2,
                   linestyle="--")
        _label(panel, f"{name} (°)")
    speed, error, load, temperature = panels[len(names):]
    for name in names:
        speed.plot(t, recording.axis("velocity", name), label=name, linewidth=1.0)
        load.plot(t, recording.axis("load", name), label=name, linewidth=1.0, marker=".",
                  markersize=2)
        temperature.plot(t, recording.axis("temperature", name), label=name, linewidth=1.0,
                         marker=".", markersize=2)
    _label(speed, "joint speed (°/s)")
    _label(load, "load (%)")
    _label(temperature, "temperature (°C)")
    error.plot(t, recording.columns["orientation_error_deg"], label="orientation error",
               color="tab:red", linewidth=1.0)
    _label(error, "error (°)")
    lock = error.twinx()
    lock.plot(t, recording.columns["lock_distance_deg"], label=f"from {recording.lock}",
              color="tab:purple", linewidth=1.0, linestyle=":")
    lock.set_ylabel("from lock (°)", fontsize=8)
    lock.legend(loc="upper right", fontsize=7)
    error.legend(loc="upper left", fontsize=7)
    temperature.set_xlabel("time (s)")
    figure.suptitle("recorded move: goal and measured joints, speed, error, servo health",
                    fontsize=10)


def _label(panel: Axes, text: str) -> None:
    panel.set_ylabel(text, fontsize=8)
    panel.grid(True, alpha=0.3)
    panel.legend(loc="upper right", fontsize=7)


def plot_recording(recording: Recording, path: str | os.PathLike[str], *,
                   show: bool = False) -> None:
    """Write the picture of ``recording`` to the PNG ``path``; with ``show``, open it in a
    window too (pyplot's default backend, for a desktop session)."""
    size = (9.0, 2.0 * (len(recording.names) + 4))
    if show:
        import matplotlib.pyplot as plt

        figure = plt.figure(figsize=size, layout="constrained")
    else:
        figure = Figure(figsize=size, dpi=100, layout="constrained")
        FigureCanvasAgg(figure)
    draw(recording, figure)
    figure.savefig(path, dpi=100)
    if show:
        plt.show()
