"""The lock map as a PNG: pointing directions coloured by distance to lock or rate amplification.

Needs matplotlib (``pip install gimbalctl[plot]``); nothing else in gimbalctl
imports this module, so the core stays free of it.  Drawn with the Agg backend,
so no display is needed; it draws on its own Figure rather than through pyplot, so a
notebook's backend is left alone.
"""

from __future__ import annotations

import os

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap, LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from gimbalctl.analysis.lock import AMPLIFICATION_CAP, order_label, order_text, pointing_map
from gimbalctl.analysis.report import Analysis, reachable_map

QUANTITIES = ("distance", "amplification")


def plot_map(analysis: Analysis, path: str | os.PathLike[str], quantity: str = "distance",
             step_deg: float = 2.0, roll_deg: float = 0.0) -> None:
    """Write an equirectangular map of pointing directions at ``roll_deg`` to the PNG ``path``.

    Pan runs horizontally, tilt vertically with +90° (looking down) at the
    bottom.  Colour is the distance to lock in degrees or the rate
    amplification (``quantity``); the singular directions are marked (a two-axis
    head's keyhole, whose map needs no roll: it has none to give), the directions the
    joint limits leave out of reach greyed, and the working region's pan-tilt outline
    drawn when the analysis has one.
    """
    if quantity not in QUANTITIES:
        raise ValueError(f"quantity must be one of {', '.join(QUANTITIES)}, got {quantity!r}")
    head = analysis.two_axis
    roll_deg = 0.0 if head else roll_deg
    grid = pointing_map(analysis.sequence, step_deg, roll_deg)
    lock = "the keyhole" if head else "lock"
    if quantity == "distance":
        values, norm, cmap = grid.distance_deg, Normalize(0.0, 90.0), "viridis"
    else:
        values, norm, cmap = grid.amplification(), LogNorm(1.0, AMPLIFICATION_CAP), "magma_r"
    fig = Figure(figsize=(9.0, 4.8), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    mesh = ax.pcolormesh(grid.pans_deg, grid.tilts_deg, values, shading="nearest", norm=norm,
                         cmap=cmap)
    fig.colorbar(mesh, ax=ax, label=f"distance to {lock} (°)" if quantity == "distance"
                 else "joint-rate amplification (×)")
    handles: list[Patch] = []
    reach = reachable_map(analysis, grid.pans_deg, grid.tilts_deg, roll_deg)
    if not all(all(row) for row in reach):
        blocked = [[1.0 if not ok else float("nan") for ok in row] for row in reach]
        ax.pcolormesh(grid.pans_deg, grid.tilts_deg, blocked, shading="nearest",
                      cmap=ListedColormap(["lightgrey"]), alpha=0.85)
        handles.append(Patch(color="lightgrey", label="out of reach (joint limits)"))
    singular = [(p, t) for t, row in zip(grid.tilts_deg, grid.distance_deg, strict=True)
                for p, d in zip(grid.pans_deg, row, strict=True) if d < 0.5 * step_deg]
    if singular:
        ax.scatter([p for p, _ in singular], [t for _, t in singular], marker="x",
                   s=12, color="red", label="keyhole" if head else "gimbal lock")
    region = analysis.region
    if region is not None:
        (p0, p1), (t0, t1) = region.pan, region.tilt
        ax.plot([p0, p1, p1, p0, p0], [t0, t0, t1, t1, t0], color="deepskyblue", linewidth=2,
                label="working region" if head else
                f"working region (roll {region.roll[0]:g}..{region.roll[1]:g}°)")
    if singular or region is not None or handles:
        lines, labels = ax.get_legend_handles_labels()
        ax.legend(handles=[*lines, *handles], labels=[*labels, *(h.get_label() for h in handles)],
                  loc="upper right", fontsize=8)
    ax.set_xlim(-180.0, 180.0)
    ax.set_ylim(90.0, -90.0)  # +tilt looks down: put it at the bottom
    ax.set_xticks(range(-180, 181, 45))
    ax.set_yticks(range(-90, 91, 30))
    ax.set_xlabel("pan (°, + turns left)")
    ax.set_ylabel("tilt (°, + looks down)")
    ax.set_title(_title(analysis, grid.distance_deg, roll_deg, bool(singular)), fontsize=10)
    fig.tight_layout()
    fig.savefig(os.fspath(path), format="png")


def _title(analysis: Analysis, distances: tuple[tuple[float, ...], ...], roll_deg: float,
           marked: bool) -> str:
    """What the map shows: the mechanism, its lock (a head's keyhole) and the roll."""
    label = order_label(analysis.sequence, analysis.joints)
    order = order_text(analysis.sequence, analysis.two_axis)
    if analysis.two_axis:
        return (f"{label} ({order}), a two-axis head: keyhole at {analysis.lock.attitude}, "
                f"where {analysis.joints[0]} is undefined")
    lowest = min(min(row) for row in distances)
    note = "" if marked else f"; none at this roll (nearest {lowest:.0f}°)"
    return f"{label} ({order}) at roll {roll_deg:g}°: lock at {analysis.lock.attitude}{note}"
