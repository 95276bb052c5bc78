"""Figures are produced and non-empty; `gcs reproduce paper` writes every figure and the report."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from gcs.cli.main import main
from gcs.experiments import GridSpec, RunStore, expand_grid, run_grid
from gcs.experiments.executors import SerialExecutor
from gcs.experiments.figures import (
    figure_curves,
    figure_final_bars,
    figure_planner_curves,
    figure_trajectories,
)
from gcs.experiments.paper import OURS
from gcs.experiments.results import collect
from protocol.states import Planner

PNG = b"\x89PNG\r\n\x1a\n"


def _is_png(path: Path, min_bytes: int = 10_000) -> bool:
    return path.read_bytes()[:8] == PNG and path.stat().st_size > min_bytes


def test_figures_from_stored_results(tmp_path: Path) -> None:
    spec = GridSpec(planners=(Planner.IAPF, Planner.HL_APF), uavs=(10, 12), runs=2, steps=30)
    grid = expand_grid(spec)
    with RunStore(tmp_path / "res") as store:
        run_grid(grid.runs(), store, SerialExecutor())
        res = collect(grid, store)
    u10 = [r for r in res if r.setting.uavs == 10]
    assert _is_png(figure_planner_curves(u10, tmp_path / "f5.png", title="Fig. 5"))
    assert _is_png(figure_curves([("a", res[0]), ("b", res[1])], tmp_path / "f7.png", title="t"))
    groups = {n: [r for r in res if r.setting.uavs == n] for n in (10, 12)}
    assert _is_png(figure_final_bars(groups, tmp_path / "f8.png", title="Fig. 8"))
    fig4 = figure_trajectories(grid.settings[:2], 0, tmp_path / "f4.png", title="Fig. 4")
    assert _is_png(fig4, 30_000)


def test_reproduce_paper_smoke(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "results" / "paper"
    report = tmp_path / "EXPERIMENTS.md"
    discussion = tmp_path / "discussion.md"
    discussion.write_text("We tried *everything*.\n\n- item\n")
    argv = [
        "reproduce", "paper", "--out", str(out), "--report", str(report), "--runs", "2",
        "--steps", "25", "--discussion", str(discussion), "--workers", "2",
        "--figures", str(tmp_path / "figures"),
    ]  # fmt: skip
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert "| Table 4 set 1: HL-APF, 10 UAVs, CS_ACT + cool-down | 19.62 |" in cap.out
    # 15 distinct settings x 2 seeds (sharing: 3.2 within 3.3, set 1 and no failure = default
    # HL-APF; --runs gives every experiment 2, Table 4 too), the sensitivity's 3 sets x 2 UAV
    # counts x 2, and ours: "beyond" adds 9 settings (the horizon planner's 4, the other three
    # with 4 failures at 20 UAVs, IAPF's and HAPF-ACO's at 10; HL-APF's at 10 is Fig. 9's),
    # the two unseen layouts 4 each, x 2
    assert "76 runs computed" in cap.err
    for name in ("fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "horizon-runs", "horizon-curves"):
        assert _is_png(tmp_path / "figures" / f"{name}.png"), name
    for exp in ("sect3.2", "sect3.3", "sect3.4", "sect3.5", "sensitivity", *OURS):
        for f in ("finals.csv", "curves.npz", "summary.json", "summary.md"):
            assert (out / exp / f).stat().st_size > 0
    text = report.read_text()
    for heading in ("## 3.2", "## 3.3", "## 3.4", "## 3.5", "## Sensitivity", "## Gaps", "## Disc"):
        assert heading in text
    beyond = text[text.index("## Beyond the paper") : text.index("## Discussion")]
    assert "| vs HL-APF: targets | vs HL-APF: coverage (points) |" in beyond
    assert "| paper | 10 | none |" in beyond and "| unseen-2 | 10 | none |" in beyond
    assert "Where the horizon planner does not win:" in beyond
    for exp in OURS:
        assert f"--scenario {'paper' if exp == 'beyond' else exp} --planners horizon," in beyond
    assert "19.62" in text and "96.0" in text and "19.9" in text and "99.8" in text
    assert "We tried *everything*.\n\n- item\n" in text
    assert text.index("BEGIN HUMAN DISCUSSION") < text.index("We tried") < text.index("END HUMAN")
    for link in re.findall(r"!\[[^]]*\]\(([^)]+)\)", text):
        assert (report.parent / link).is_file(), link
    assert "runs per setting: 2, seeds 0..1, the same seeds" in text and "hlapf-gcs" in text
    # everything is reused the second time
    assert main(argv) == 0
    assert "all 76 runs were already stored" in capsys.readouterr().err
