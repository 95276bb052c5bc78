"""Only a full reproduction writes EXPERIMENTS.md and the committed figures.

"Full" is the published settings as `gcs.experiments.paper` defines them
(`paper_experiments()` with its defaults): a trial with fewer runs or steps
writes its report and figures beside its results, unless `--report` says where.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from gcs.cli.main import main
from gcs.cli.reproduce import destinations
from gcs.experiments import paper
from gcs.experiments.paper import paper_experiments, shortfall

SENTINEL = b"the committed one"


def test_the_published_settings_are_full_whatever_the_first_seed() -> None:
    assert shortfall(paper_experiments()) == []
    assert shortfall(paper_experiments(steps=250, base_seed=1000)) == []
    assert shortfall(paper_experiments(runs=200)) == []


def test_fewer_runs_or_steps_or_another_scenario_fall_short() -> None:
    assert shortfall(paper_experiments(runs=2)) == ["runs per setting 2 (full: 100, sect3.4: 200)"]
    assert shortfall(paper_experiments(runs=2, steps=50)) == [
        "runs per setting 2 (full: 100, sect3.4: 200)",
        "steps per run 50 (published: 250)",
    ]
    assert shortfall(paper_experiments(scenario="paper-15")) == [
        "scenario 'paper-15' (published: 'paper')"
    ]


def test_full_follows_the_specs_own_runs_per_experiment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(paper.EXPERIMENT_RUNS, "sect3.4", 500)  # Table 4 with more seeds
    grids = paper_experiments()
    assert len(grids["sect3.4"].seeds) == 500 and len(grids["sect3.2"].seeds) == 100
    assert shortfall(grids) == []
    assert shortfall(paper_experiments(runs=100)) == ["runs per setting in sect3.4 100 (full: 500)"]


def options(**kw: object) -> argparse.Namespace:
    base = {"out": "results/paper", "report": None, "figures": "docs/figures", "quiet": True}
    return argparse.Namespace(**{**base, **kw})


def test_where_the_report_and_figures_go() -> None:
    full, reduced = paper_experiments(), paper_experiments(runs=3)
    assert destinations(options(), full) == (Path("EXPERIMENTS.md"), Path("docs/figures"))
    assert destinations(options(figures=None), full) == (
        Path("EXPERIMENTS.md"),
        Path("results/paper"),
    )
    beside = (Path("results/paper/EXPERIMENTS.md"), Path("results/paper"))
    assert destinations(options(), reduced) == beside
    assert destinations(options(report="trial.md"), reduced) == (
        Path("trial.md"),
        Path("docs/figures"),
    )


def committed(root: Path) -> None:
    (root / "docs" / "figures").mkdir(parents=True)
    for name in ("EXPERIMENTS.md", *(f"docs/figures/fig{i}.png" for i in range(4, 10))):
        (root / name).write_bytes(SENTINEL)


def untouched(root: Path) -> bool:
    names = ("EXPERIMENTS.md", *(f"docs/figures/fig{i}.png" for i in range(4, 10)))
    return all((root / n).read_bytes() == SENTINEL for n in names)


ARGV = ["reproduce", "paper", "--out", "results/paper", "--figures", "docs/figures"]


def test_a_trial_run_writes_beside_its_results(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    committed(tmp_path)
    assert main([*ARGV, "--runs", "1", "--steps", "10", "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert (
        "a reduced run (runs per setting 1 (full: 100, sect3.4: 200); "
        "steps per run 10 (published: 250)):"
        " the report and the figures go to results/paper/, not EXPERIMENTS.md or docs/figures"
    ) in err
    assert untouched(tmp_path)
    out = tmp_path / "results" / "paper"
    assert "## 3.2" in (out / "EXPERIMENTS.md").read_text()
    assert all((out / f"fig{i}.png").stat().st_size > 10_000 for i in range(4, 10))
    # where --report says, it writes
    assert main([*ARGV, "--runs", "1", "--steps", "10", "--workers", "1", "--report", "x.md"]) == 0
    assert (tmp_path / "x.md").is_file()
    assert (tmp_path / "docs" / "figures" / "fig4.png").read_bytes() != SENTINEL


@pytest.mark.slow
def test_a_full_reproduction_writes_the_committed_report_and_figures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # one seed per setting stands in for the published 100: "full" is the spec's own default
    monkeypatch.setattr(paper, "EXPERIMENT_RUNS", dict.fromkeys(paper.EXPERIMENTS, 1))
    monkeypatch.chdir(tmp_path)
    committed(tmp_path)
    assert main([*ARGV, "--workers", "1", "--quiet"]) == 0
    report = (tmp_path / "EXPERIMENTS.md").read_text()
    assert "## 3.5" in report and "docs/figures/fig9.png" in report
    assert all(
        (tmp_path / f"docs/figures/fig{i}.png").read_bytes() != SENTINEL for i in range(4, 10)
    )
    assert not (tmp_path / "results" / "paper" / "EXPERIMENTS.md").exists()
