"""Run every experiment of Section 3 and write its outputs, figures and EXPERIMENTS.md.

All four experiments share one store (`OUT/runs.jsonl`): their runs are
listed together, deduplicated by run id (a setting used by several
experiments runs once) and computed by one executor. Each experiment then
gets its derived files in `OUT/<experiment>/`, the figures go into `OUT/`,
and the report is written only when every run is stored, so a partial
report never looks like a finished one.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from gcs.experiments.beyond import Comparison, comparisons
from gcs.experiments.checks import ClaimCheck, NumberCheck, check_all
from gcs.experiments.executors import Executor
from gcs.experiments.figures import (
    figure_curves,
    figure_final_bars,
    figure_planner_curves,
    figure_trajectories,
)
from gcs.experiments.files import atomic_write_text
from gcs.experiments.grid import Grid
from gcs.experiments.outputs import write_outputs
from gcs.experiments.paper import (
    PLANNERS_BEYOND,
    PUBLISHED,
    UAV_COUNTS_33,
    fig9_keys,
    paper_claims,
)
from gcs.experiments.provenance import provenance
from gcs.experiments.report import ReportInputs, render, table4_markdown
from gcs.experiments.results import SettingResults, collect
from gcs.experiments.runner import RunOutcome, run_grid
from gcs.experiments.store import RunStore


@dataclass(kw_only=True)
class Reproduction:
    """What `reproduce_paper` did and wrote."""

    grids: dict[str, Grid]
    """Experiment key -> grid."""
    outcome: RunOutcome
    """The run of all their runs."""
    results: dict[str, list[SettingResults]] = field(default_factory=dict)
    """Experiment key -> results."""
    figures: dict[str, Path] = field(default_factory=dict)
    """Figure name -> PNG."""
    tables: dict[str, Path] = field(default_factory=dict)
    """Table name -> markdown file."""
    numbers: list[NumberCheck] = field(default_factory=list)
    """Published numbers against ours (when complete)."""
    claims: list[ClaimCheck] = field(default_factory=list)
    """Published orderings against ours (when complete)."""
    comparisons: list[Comparison] = field(default_factory=list)
    """Beyond the paper: the horizon planner against the others (when complete)."""
    report: Path | None = None
    """EXPERIMENTS.md, if written (only when complete)."""


def paper_figures(
    grids: Mapping[str, Grid],
    results: Mapping[str, Sequence[SettingResults]],
    out_dir: Path,
    *,
    seed: int,
) -> dict[str, Path]:
    """Figs. 4-9 of Section 3 from the results (Figs. 4 and 6 re-simulate `seed`)."""
    by = {exp: {r.key: r for r in rs} for exp, rs in results.items()}
    steps = grids["sect3.2"].settings[0].steps
    figs: dict[str, Path] = {}
    figs["fig4"] = figure_trajectories(
        grids["sect3.2"].settings, seed, out_dir / "fig4.png", title="Fig. 4: trajectories, 10 UAVs"
    )
    figs["fig5"] = figure_planner_curves(
        results["sect3.2"], out_dir / "fig5.png", title="Fig. 5: three planners, 10 UAVs"
    )
    g33 = grids["sect3.3"]
    figs["fig6"] = figure_trajectories(
        [g33.setting(f"hl-apf-u{n}-default-none") for n in UAV_COUNTS_33[1:]],
        seed,
        out_dir / "fig6.png",
        title="Fig. 6: HL-APF trajectories, 15 and 20 UAVs",
    )
    figs["fig7"] = figure_curves(
        [(f"HL-APF, {n} UAVs", by["sect3.3"][f"hl-apf-u{n}-default-none"]) for n in UAV_COUNTS_33],
        out_dir / "fig7.png",
        title="Fig. 7: HL-APF with 10, 15 and 20 UAVs",
    )
    figs["fig8"] = figure_final_bars(
        {n: [r for r in results["sect3.3"] if r.setting.uavs == n] for n in UAV_COUNTS_33},
        out_dir / "fig8.png",
        title="Fig. 8: three planners with 10, 15 and 20 UAVs",
    )
    figs["fig9"] = figure_curves(
        [(label, by["sect3.5"][key]) for label, key in fig9_keys(steps)],
        out_dir / "fig9.png",
        title="Fig. 9: HL-APF, 10 UAVs, 4 disabled",
    )
    if "beyond" in grids:
        ours = [by["beyond"][f"{p}-u10-default-none"] for p in PLANNERS_BEYOND]
        figs["horizon-runs"] = figure_trajectories(
            [r.setting for r in ours[:2][::-1]],
            seed,
            out_dir / "horizon-runs.png",
            title="Beyond the paper: HL-APF and the horizon planner, 10 UAVs",
        )
        figs["horizon-curves"] = figure_planner_curves(
            ours, out_dir / "horizon-curves.png", title="Beyond the paper: four planners, 10 UAVs"
        )
    return figs


def reproduce_paper(
    *,
    grids: Mapping[str, Grid],
    out_dir: str | Path,
    report_path: str | Path | None,
    executor: Executor,
    command: str = "gcs reproduce paper",
    discussion_path: str | Path = "docs/experiments-discussion.md",
    max_new_runs: int | None = None,
    progress: bool = False,
    store_messages: list[str] | None = None,
    figures_dir: str | Path | None = None,
) -> Reproduction:
    """Run Section 3's `grids` (`paper_experiments`) into `out_dir`; write `report_path`
    (None: no report) once complete.

    Figures go to `figures_dir` (default `out_dir`), e.g. a committed folder
    while the bulky runs stay in an ignored one. Where a reduced run may
    write is the caller's choice (`gcs reproduce` asks `paper.shortfall`).
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    base_seed = grids["sect3.2"].spec.base_seed
    all_runs = [r for g in grids.values() for r in g.runs()]
    prov = provenance(command)
    with RunStore(out) as store:
        if store_messages is not None:
            store_messages.extend(store.report.messages(store.path))
        outcome = run_grid(
            all_runs,
            store,
            executor,
            max_new_runs=max_new_runs,
            progress=progress,
            description="Section 3",
        )
        rep = Reproduction(grids=dict(grids), outcome=outcome)
        for k, g in grids.items():
            rep.results[k] = collect(g, store)
            write_outputs(rep.results[k], out / k, g.spec, prov)
    if not outcome.complete:
        return rep
    run_steps = grids["sect3.2"].settings[0].steps
    numbers, claims = check_all(PUBLISHED, paper_claims(run_steps), rep.results)
    rep.numbers, rep.claims = numbers, claims
    rep.comparisons = comparisons(rep.results)
    fig_dir = Path(figures_dir) if figures_dir is not None else out
    rep.figures = paper_figures(grids, rep.results, fig_dir, seed=base_seed)
    rep.tables["table4"] = atomic_write_text(out / "table4.md", table4_markdown(numbers))
    if report_path is not None:
        disc = Path(discussion_path)
        report = Path(report_path)
        inputs = ReportInputs(
            grids=grids,
            results=rep.results,
            numbers=numbers,
            claims=claims,
            figures=rep.figures,
            tables=rep.tables,
            provenance=prov,
            out_dir=out,
            executor=executor.description,
            elapsed_s=time.perf_counter() - t0,
            computed=outcome.computed,
            reused=outcome.already_stored,
            discussion=disc.read_text(encoding="utf-8") if disc.is_file() else None,
            discussion_path=disc,
            comparisons=rep.comparisons,
        )
        rep.report = atomic_write_text(report, render(inputs, report))
    return rep
