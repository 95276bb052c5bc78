"""Every trajectory picture explains its marks in a legend (`--plot`, Figs. 4 and 6)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import pytest

from gcs import plot
from gcs.experiments.figures import trajectories_figure
from gcs.experiments.grid import GridSpec, expand_grid
from gcs.sim import simulate
from protocol.states import Planner
from scenarios import load_scenario

# the cloud server assigns from step 0, and 3 UAVs fail: every kind of mark appears
BUSY = load_scenario(
    "paper", steps=60, failures=[(3, 30)], overrides=["cs.activation_remaining_targets=20"]
)


def labels(fig: plt.Figure) -> list[str]:
    assert len(fig.legends) == 1
    return [t.get_text() for t in fig.legends[0].get_texts()]


def test_the_legend_names_every_mark_of_an_hl_apf_run() -> None:
    run = simulate(BUSY, Planner.HL_APF, 1)
    assert run.assignments and run.releases and run.detections  # all are drawn
    fig = plot.run_figure(run)
    assert labels(fig) == list(plot.LEGEND_ORDER)
    # below the axes, not over the tracks
    legend_top = fig.legends[0].get_window_extent().y1
    axes_bottom = fig.axes[0].get_tightbbox(fig.canvas.get_renderer()).y0
    assert legend_top <= axes_bottom + 1
    plt.close(fig)


def test_the_legend_lists_only_what_is_drawn() -> None:
    fig = plot.run_figure(simulate(load_scenario("paper", steps=20), Planner.IAPF, 1))
    got = labels(fig)
    assert plot.SUBAREAS not in got and plot.ASSIGNMENT not in got and plot.RELEASE not in got
    assert plot.UAV_DISABLED not in got
    assert {plot.TARGET_TRACK, plot.TARGET_PRIOR, plot.UAV_TRACK, plot.THREAT} <= set(got)
    plt.close(fig)


def test_fig4_and_fig6_have_one_legend_for_their_panels() -> None:
    grid = expand_grid(
        GridSpec(planners=(Planner.HL_APF, Planner.IAPF), uavs=(10,), runs=1, steps=40)
    )
    fig = trajectories_figure(grid.settings, 0, title="Fig. 4")
    got = labels(fig)
    assert plot.SUBAREAS in got and plot.UAV_TRACK in got and plot.TARGET_UNKNOWN in got
    assert len(fig.axes) == 2
    plt.close(fig)


def test_plot_run_writes_the_picture_whole(tmp_path: Path) -> None:
    out = plot.plot_run(simulate(BUSY, Planner.HL_APF, 1), tmp_path / "run.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["run.png"]  # no temporary file left


@pytest.mark.parametrize(
    ("name", "problem"),
    [
        ("x.png", None),
        ("x.svg", None),
        ("x.txt", "cannot write a .txt picture"),
        ("x", "no file type"),
        ("missing/x.png", "no such directory"),
    ],
)
def test_plot_problems_are_found_before_the_run(
    tmp_path: Path, name: str, problem: str | None
) -> None:
    got = plot.plot_problem(tmp_path / name)
    assert got == problem if problem is None else problem in (got or "")
