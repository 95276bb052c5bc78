"""Trajectory plot of one run, like the paper's Fig. 4 (and Fig. 6), with its legend."""

from __future__ import annotations

import io
import os
from collections.abc import Iterable, Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch

from gcs.cs.partition import make_partition
from gcs.experiments.files import atomic_write_bytes
from gcs.result import RunResult
from protocol.states import Planner
from scenarios.grid import cell_centres_km

LegendEntries = dict[str, Artist]
"""Legend entries of a picture: label -> an artist drawn like the thing it names."""

THREAT = "threat (no-fly zone)"
SUBAREAS = "CS sub-areas"
TARGET_TRACK = "target track"
TARGET_PRIOR = "target start, prior known"
TARGET_UNKNOWN = "target start, no prior"
UAV_TRACK = "UAV track (a colour per UAV)"
UAV_START = "UAV start"
UAV_DISABLED = "UAV disabled (its last position)"
FOUND = "target found (where it was seen)"
ASSIGNMENT = "CS assignment (UAV to a sub-area centre)"
RELEASE = "CS assignment released"
LEGEND_ORDER = (
    TARGET_TRACK,
    TARGET_PRIOR,
    TARGET_UNKNOWN,
    FOUND,
    UAV_TRACK,
    UAV_START,
    UAV_DISABLED,
    THREAT,
    SUBAREAS,
    ASSIGNMENT,
    RELEASE,
)
"""Every entry a trajectory picture can have, in legend order."""


def _marker(marker: str, colour: str, **style: object) -> Line2D:
    return Line2D([], [], marker=marker, color=colour, linestyle="None", **style)  # type: ignore[arg-type]


def draw_run(ax: Axes, run: RunResult, *, title: str | None = None) -> LegendEntries:
    """Draw `run` on `ax`; return the legend entries of what was drawn.

    Area, threats (red discs), CS sub-areas (grey lines, HL-APF), target tracks
    (solid) from their start (star: gold with a prior, grey without), UAV tracks
    (dotted, a colour each) from their start (triangle) to where a disabled UAV
    stopped (cross), '+' where a target was found, CS assignments (green arrows)
    and their releases (green circles).
    """
    s = run.scenario
    a = s.area
    seen: LegendEntries = {}
    ax.set_xlim(0, a.size_km_x)
    ax.set_ylim(0, a.size_km_y)
    ax.set_aspect("equal")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    if run.planner is Planner.HL_APF:
        part = make_partition(a, s.cs.partitions)
        for e in part.x_edges[1:-1]:
            ax.axvline(e * a.cell_km_x, color="0.85", lw=0.8, zorder=0)
        for e in part.y_edges[1:-1]:
            ax.axhline(e * a.cell_km_y, color="0.85", lw=0.8, zorder=0)
        seen[SUBAREAS] = Line2D([], [], color="0.85", lw=0.8)
    for h in s.threats:
        ax.add_patch(Circle(h.centre_km, h.radius_km, color="tab:red", alpha=0.35, lw=0))
        ax.text(*h.centre_km, f"T{h.id}", ha="center", va="center", fontsize=6)
        seen[THREAT] = Patch(color="tab:red", alpha=0.35, lw=0)
    for i, t in enumerate(s.targets):
        track = run.target_km[:, i]
        ax.plot(track[:, 0], track[:, 1], "-", color="k", lw=0.9)
        ax.plot(*track[0], "*", color="goldenrod" if t.has_prior else "0.5", ms=7)
        seen[TARGET_TRACK] = Line2D([], [], color="k", lw=0.9)
        if t.has_prior:
            seen[TARGET_PRIOR] = _marker("*", "goldenrod", ms=7)
        else:
            seen[TARGET_UNKNOWN] = _marker("*", "0.5", ms=7)
    pos = cell_centres_km(a, run.uav_cells)
    colors = plt.get_cmap("tab20")
    for u in range(pos.shape[1]):
        alive = run.uav_alive[:, u]
        ax.plot(pos[alive, u, 0], pos[alive, u, 1], ":", color=colors(u % 20), lw=1.0)
        ax.plot(*pos[0, u], "^", color=colors(u % 20), ms=4)
        seen[UAV_TRACK] = Line2D([], [], linestyle=":", color="0.3", lw=1.0)
        seen[UAV_START] = _marker("^", "0.3", ms=4)
        if not alive[-1]:
            last = np.flatnonzero(alive)[-1]
            ax.plot(*pos[last, u], "x", color=colors(u % 20), ms=6)
            seen[UAV_DISABLED] = _marker("x", "0.3", ms=6)
    for d in run.detections:
        ax.plot(*d.position_km, "+", color="tab:blue", ms=9, mew=2)
        seen[FOUND] = _marker("+", "tab:blue", ms=9, mew=2)
    for asg in run.assignments:
        start = pos[asg.step, asg.uav_id]
        ax.annotate(
            "",
            xy=asg.centre_km,
            xytext=start,
            arrowprops={"arrowstyle": "->", "color": "tab:green", "lw": 0.6, "alpha": 0.6},
        )
        seen[ASSIGNMENT] = _marker(r"$\rightarrow$", "tab:green", ms=10)
    for rel in run.releases:
        ax.plot(
            *cell_centres_km(a, np.array(rel.position_cell)),
            "o",
            mfc="none",
            color="tab:green",
            ms=4,
        )
        seen[RELEASE] = _marker("o", "tab:green", mfc="none", ms=4)
    c = run.curves
    ax.set_title(
        title
        or f"{run.planner_name}, seed {run.seed}: {c.targets_found[-1]}"
        f"/{len(s.targets)} targets, coverage {100 * c.coverage[-1]:.1f} %",
        fontsize=9,
    )
    return seen


def add_legend(fig: Figure, entries: Iterable[Mapping[str, Artist]], *, ncol: int = 3) -> Legend:
    """One legend below the axes for the union of `entries`, in LEGEND_ORDER.

    The caller leaves room for it (`fig.tight_layout(rect=(0, legend_room(...), 1, 1))`).
    """
    merged: dict[str, Artist] = {}
    for e in entries:
        merged.update(e)
    labels = [label for label in LEGEND_ORDER if label in merged]
    return fig.legend(
        [merged[label] for label in labels],
        labels,
        loc="lower center",
        ncol=ncol,
        fontsize=7,
        frameon=False,
    )


def legend_room(fig: Figure, legend: Legend) -> float:
    """Fraction of the figure's height the legend below the axes needs."""
    fig.canvas.draw()
    height_px = legend.get_window_extent().height
    return min(0.4, (height_px + 6) / (fig.get_figheight() * fig.dpi))


def run_figure(run: RunResult) -> Figure:
    """The Fig. 4-style picture of `run`, with its legend."""
    fig, ax = plt.subplots(figsize=(7, 7.8), dpi=120)
    legend = add_legend(fig, [draw_run(ax, run)])
    fig.tight_layout(rect=(0, legend_room(fig, legend), 1, 1))
    return fig


def plot_problem(path: str | Path) -> str | None:
    """Why a picture cannot be written to `path`, or None; checked before the run, not after."""
    out = Path(path)
    kind = out.suffix.lower().lstrip(".")
    if not kind:
        return "no file type: end it in .png, .pdf or .svg"
    if kind not in FigureCanvasBase.get_supported_filetypes():
        return f"cannot write a .{kind} picture: end it in .png, .pdf or .svg"
    if out.is_dir():
        return "is a directory"
    parent = out.parent
    if not parent.is_dir():
        return f"no such directory {str(parent)!r}"
    if not os.access(parent, os.W_OK):
        return f"cannot write in {str(parent)!r}"
    return None


def save_figure(fig: Figure, path: str | Path, *, dpi: float | None = None) -> Path:
    """Write `fig` to `path` (type by suffix, PNG without one) in one rename, and close it.

    A failure leaves no half-written picture behind.
    """
    out = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=out.suffix.lower().lstrip(".") or "png", dpi=dpi)
    plt.close(fig)
    return atomic_write_bytes(out, buf.getvalue())


def plot_run(run: RunResult, path: str | Path) -> Path:
    """Write the Fig. 4-style picture of `run` to `path` (PNG, or another type by suffix)."""
    return save_figure(run_figure(run), path)
