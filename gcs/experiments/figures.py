"""Figures of Section 3 from stored results: Figs. 4-9 as PNG (matplotlib, Agg).

Curve figures show the mean over runs with the t-based 95 % band of the mean
at every iteration, the statistic behind the paper's averaged curves. Fig. 4
re-simulates its one seed per planner (a run is deterministic and takes a
fraction of a second), so the store never has to keep trajectories.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from gcs.experiments.grid import Setting
from gcs.experiments.record import PAPER_COVERAGE
from gcs.experiments.results import SettingResults
from gcs.experiments.stats import mean_band
from gcs.plot import add_legend, draw_run, legend_room, save_figure
from gcs.sim import simulate
from protocol.states import Planner

DPI = 120
PLANNER_LABELS = {
    Planner.HL_APF: "HL-APF",
    Planner.IAPF: "IAPF",
    Planner.HAPF_ACO: "HAPF-ACO",
    Planner.HORIZON: "Horizon",
}
PLANNER_COLOURS = {
    Planner.HL_APF: "tab:red",
    Planner.IAPF: "tab:blue",
    Planner.HAPF_ACO: "tab:green",
    Planner.HORIZON: "tab:purple",
}
COVERAGE_LABEL = "area coverage (%), known threats counted"
"""The coverage drawn: the reading compared with the paper's (`PAPER_COVERAGE`)."""


def planner_label(planner: Planner) -> str:
    """`HL-APF` for `Planner.HL_APF`."""
    return PLANNER_LABELS[planner]


def _save(fig: Figure, path: str | Path) -> Path:
    return save_figure(fig, path, dpi=DPI)


def draw_curve(
    ax: Axes, res: SettingResults, metric: str, *, label: str, colour: str | None
) -> None:
    """Mean of `metric` over runs vs iteration, with its 95 % band."""
    if res.n == 0:
        return
    scale = 100.0 if metric.startswith("coverage") else 1.0
    mean, low, high = mean_band(res.curve(metric))
    k = np.arange(mean.size)
    (line,) = ax.plot(k, scale * mean, lw=1.4, color=colour, label=f"{label} (n={res.n})")
    ax.fill_between(k, scale * low, scale * high, color=line.get_color(), alpha=0.2, lw=0)


def figure_curves(
    series: Sequence[tuple[str, SettingResults]],
    path: str | Path,
    *,
    title: str,
    colours: Sequence[str | None] | None = None,
) -> Path:
    """Targets found and coverage vs iteration for several settings (Figs. 5, 7, 9)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    cols = list(colours) if colours is not None else [None] * len(series)
    for (label, res), colour in zip(series, cols, strict=True):
        draw_curve(axes[0], res, "targets_found", label=label, colour=colour)
        draw_curve(axes[1], res, PAPER_COVERAGE, label=label, colour=colour)
    axes[0].set_ylabel("targets found")
    axes[1].set_ylabel(COVERAGE_LABEL)
    for ax in axes:
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.suptitle(f"{title} (mean, 95 % interval of the mean)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def figure_planner_curves(
    results: Sequence[SettingResults], path: str | Path, *, title: str
) -> Path:
    """Fig. 5: one curve per planner."""
    return figure_curves(
        [(planner_label(r.setting.planner), r) for r in results],
        path,
        title=title,
        colours=[PLANNER_COLOURS.get(r.setting.planner) for r in results],
    )


def figure_final_bars(
    groups: Mapping[int, Sequence[SettingResults]], path: str | Path, *, title: str
) -> Path:
    """Fig. 8: final targets found and coverage, bars per planner at each UAV count, 95 % CI."""
    counts = sorted(groups)
    planners: list[Planner] = []
    for c in counts:
        for r in groups[c]:
            if r.setting.planner not in planners:
                planners.append(r.setting.planner)
    width = 0.8 / max(1, len(planners))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, metric, ylabel, scale in (
        (axes[0], "targets_found", "targets found", 1.0),
        (axes[1], PAPER_COVERAGE, COVERAGE_LABEL, 100.0),
    ):
        for j, planner in enumerate(planners):
            xs, means, errs = [], [], []
            for i, c in enumerate(counts):
                res = next((r for r in groups[c] if r.setting.planner == planner), None)
                if res is None or res.n == 0:
                    continue
                d = res.describe(metric)
                xs.append(i + (j - (len(planners) - 1) / 2) * width)
                means.append(scale * (d.mean or 0.0))
                errs.append(scale * (d.half_width or 0.0))
            ax.bar(
                xs,
                means,
                width,
                yerr=errs,
                capsize=3,
                label=planner_label(planner),
                color=PLANNER_COLOURS.get(planner),
            )
        ax.set_xticks(range(len(counts)), [f"{c} UAVs" for c in counts])
        ax.set_ylabel(ylabel)
        ax.grid(axis="y", alpha=0.3)
        lo = min((p.get_height() for p in ax.patches), default=0.0)
        ax.set_ylim(max(0.0, 0.9 * lo), None)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(planners), fontsize=8, frameon=False)
    fig.suptitle(f"{title} (final iteration, mean and 95 % interval)", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 1))  # room for the legend below the bars
    return _save(fig, path)


def trajectories_figure(settings: Sequence[Setting], seed: int, *, title: str) -> Figure:
    """Fig. 4 / Fig. 6: one re-simulated run per setting, side by side, one legend below."""
    n = len(settings)
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 6.4), squeeze=False)
    entries = []
    for ax, s in zip(axes[0], settings, strict=True):
        run = simulate(s.scenario, s.planner, seed)
        c = run.curves
        drawn = draw_run(
            ax,
            run,
            title=f"{planner_label(s.planner)}, {s.uavs} UAVs, seed {seed}: "
            f"{c.targets_found[-1]}/{len(s.scenario.targets)} targets, "
            f"{100 * c.coverage_with_threats[-1]:.1f} %",
        )
        entries.append(drawn)
    fig.suptitle(title, fontsize=10)
    legend = add_legend(fig, entries, ncol=min(6, 2 * n + 1))
    fig.tight_layout(rect=(0, legend_room(fig, legend), 1, 1))
    return fig


def figure_trajectories(
    settings: Sequence[Setting], seed: int, path: str | Path, *, title: str
) -> Path:
    """Fig. 4 / Fig. 6 (`trajectories_figure`) written to `path`."""
    return _save(trajectories_figure(settings, seed, title=title), path)
