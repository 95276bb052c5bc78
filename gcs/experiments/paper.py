"""Section 3 of the paper as grids, published numbers and published claims.

The experiments (Sect. 3.2-3.5) are grids over the paper's mission; where two
experiments use the same setting (HL-APF, 10 UAVs, default = Table 4 set 1 =
Fig. 9 without failure) the run ids are equal and the runs are computed once.
The published numbers and the orderings the text claims are data here, so
that the report compares them mechanically instead of by hand.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

from gcs.experiments.grid import FailureSetting, Grid, GridSpec, OverrideSet, expand_grid
from protocol.states import Planner
from scenarios import load_scenario

PAPER_STEPS = 250
"""Iterations of every run in the paper (Sect. 3.2)."""
PUBLISHED_RUNS = 100
"""Monte Carlo runs per setting behind the paper's means (Sect. 3)."""
PLANNERS_32 = (Planner.HL_APF, Planner.IAPF, Planner.HAPF_ACO)
UAV_COUNTS_33 = (10, 15, 20)
TABLE4_SETS = (
    OverrideSet(name="set1", overrides=("cs.use_activation=true", "cs.use_cooldown=true")),
    OverrideSet(name="set2", overrides=("cs.use_activation=false",)),
    OverrideSet(name="set3", overrides=("cs.use_cooldown=false",)),
)
"""Table 4: CS_ACT + cool-down; only cool-down; only CS_ACT."""
SENSITIVITY_SETS = (
    OverrideSet(name="straight", overrides=("target_motion.heading_model=fixed",)),
    OverrideSet(
        name="straight-spent",
        overrides=("target_motion.heading_model=fixed", "iapf.prior_expiry=searched"),
    ),
    OverrideSet(
        name="release-0.1",
        overrides=(
            "target_motion.heading_model=fixed",
            "iapf.prior_expiry=searched",
            "iapf.urp_stencil=field",
            "uavs.separation_rule=snapshot",
        ),
    ),
)
"""The readings we did not keep (docs/model.md): targets with a random direction flying one
heading in a straight line; the same with spent priors; release 0.1's whole reading."""
FIG9_FAILURE_STEPS = (50, 100, 150, 200)
FIG9_FAILED_UAVS = 4
PLANNERS_BEYOND = (Planner.HORIZON, Planner.HL_APF, Planner.HAPF_ACO, Planner.IAPF)
"""Beyond the paper: our horizon planner (docs/planners.md) first, then the paper's three."""
UAV_COUNTS_BEYOND = (10, 20)
UNSEEN_SCENARIOS = ("unseen-1", "unseen-2")
"""Layouts drawn from a seed (scripts/draw_scenario.py) after every planner was tuned."""

TARGETS_TOLERANCE = 0.3
"""How close to a published mean number of targets counts as reproduced (issue 5)."""
COVERAGE_TOLERANCE = 0.02
"""How close to a published mean coverage (fraction) counts as reproduced: 2 points."""

EXPERIMENTS = {
    "sect3.2": "3.2 Algorithm comparison (Figs. 4, 5)",
    "sect3.3": "3.3 Number of UAVs (Figs. 6, 7, 8)",
    "sect3.4": "3.4 CS mechanisms (Table 4)",
    "sect3.5": "3.5 Robustness to UAV failures (Fig. 9)",
    "sensitivity": "Sensitivity: straight-line targets and release 0.1's reading",
    "beyond": "Beyond the paper: the horizon planner on the paper's mission",
    "unseen-1": "Beyond the paper: layout unseen-1, which no planner was tuned on",
    "unseen-2": "Beyond the paper: layout unseen-2, which no planner was tuned on",
}
OURS = ("beyond", *UNSEEN_SCENARIOS)
"""The experiments that are ours, not the paper's (no published numbers or orderings)."""
EXPERIMENT_RUNS = {key: PUBLISHED_RUNS for key in EXPERIMENTS} | {"sect3.4": 2 * PUBLISHED_RUNS}
"""Seeds per setting of each experiment unless `--runs` says otherwise (then that
many for all): a full reproduction has at least these (`shortfall`). Table 4 runs
twice the paper's 100: its sets differ by 0.1-0.25 targets in the paper, which
100 paired seeds cannot order."""


def fig9_failures(steps: int) -> tuple[FailureSetting, ...]:
    """No failure, then 4 UAVs at 50, 100, 150, 200 (scaled if a run is shorter than 250)."""
    scaled = [max(1, round(k * steps / PAPER_STEPS)) for k in FIG9_FAILURE_STEPS]
    return ((), *(((FIG9_FAILED_UAVS, k),) for k in scaled))


def paper_grids(
    *,
    runs: int | None = None,
    base_seed: int = 0,
    steps: int | None = None,
    scenario: str = "paper",
) -> dict[str, GridSpec]:
    """The four experiments of Section 3 and ours (`steps` other than 250 only for smoke runs).

    `runs` None gives each experiment its EXPERIMENT_RUNS; with every default
    these are the published settings (`shortfall` compares against them).
    Fig. 9's failure steps are scaled to the runs' length if it is not 250, and so
    is the failure of "beyond" (4 UAVs at 100). The unseen layouts are their own
    scenarios whatever `scenario` says.
    """
    run_steps = steps if steps is not None else load_scenario(scenario).steps

    def spec(
        key: str,
        planners: tuple[Planner, ...],
        uavs: tuple[int, ...],
        sets: tuple[OverrideSet, ...] = (OverrideSet(name="default"),),
        failures: tuple[FailureSetting, ...] = ((),),
        on: str = scenario,
    ) -> GridSpec:
        return GridSpec(
            scenario=on,
            planners=planners,
            uavs=uavs,
            sets=sets,
            failures=failures,
            steps=steps,
            runs=EXPERIMENT_RUNS[key] if runs is None else runs,
            base_seed=base_seed,
        )

    return {
        "sect3.2": spec("sect3.2", PLANNERS_32, (10,)),
        "sect3.3": spec("sect3.3", PLANNERS_32, UAV_COUNTS_33),
        "sect3.4": spec("sect3.4", (Planner.HL_APF,), (10,), sets=TABLE4_SETS),
        "sect3.5": spec("sect3.5", (Planner.HL_APF,), (10,), failures=fig9_failures(run_steps)),
        "sensitivity": spec("sensitivity", (Planner.HL_APF,), (10, 20), sets=SENSITIVITY_SETS),
        "beyond": spec(
            "beyond",
            PLANNERS_BEYOND,
            UAV_COUNTS_BEYOND,
            failures=((), fig9_failures(run_steps)[2]),
        ),
        **{name: spec(name, PLANNERS_BEYOND, (10,), on=name) for name in UNSEEN_SCENARIOS},
    }


def paper_experiments(
    *,
    runs: int | None = None,
    base_seed: int = 0,
    steps: int | None = None,
    scenario: str = "paper",
) -> dict[str, Grid]:
    """`paper_grids` expanded (every scenario loaded and checked)."""
    specs = paper_grids(runs=runs, base_seed=base_seed, steps=steps, scenario=scenario)
    return {key: expand_grid(spec) for key, spec in specs.items()}


def shortfall(grids: Mapping[str, Grid]) -> list[str]:
    """How `grids` fall short of Section 3 as published; empty for a full reproduction.

    The published settings are `paper_experiments()` with its defaults: the
    same settings (resolved scenarios, so `--steps 250` is no shortfall) and
    at least as many runs per setting; the first seed is free.
    """
    published = paper_experiments()
    runs: dict[str, tuple[int, int]] = {}
    out: list[str] = []
    for key, ref in published.items():
        got = grids.get(key)
        if got is None:
            out.append(f"no {key}")
            continue
        if len(got.seeds) < len(ref.seeds):
            runs[key] = (len(got.seeds), len(ref.seeds))
        steps, ref_steps = got.settings[0].steps, ref.settings[0].steps
        if steps != ref_steps:
            out.append(f"steps per run {steps} (published: {ref_steps})")
        elif [(s.key, s.scenario_hash) for s in got.settings] != [
            (s.key, s.scenario_hash) for s in ref.settings
        ]:
            out.append(f"scenario {got.spec.scenario!r} (published: {ref.spec.scenario!r})")
    if len(runs) == len(published) and len({n for n, _ in runs.values()}) == 1:
        n = next(iter(runs.values()))[0]
        full = Counter(ref_n for _, ref_n in runs.values()).most_common(1)[0][0]
        others = "".join(f", {k}: {r}" for k, (_, r) in runs.items() if r != full)
        out.insert(0, f"runs per setting {n} (full: {full}{others})")
    else:
        for key, (n, ref_n) in runs.items():
            out.insert(0, f"runs per setting in {key} {n} (full: {ref_n})")
    return list(dict.fromkeys(out))


def fig9_keys(steps: int) -> list[tuple[str, str]]:
    """(label, setting key) of the Fig. 9 curves."""
    out = [("no failure", "hl-apf-u10-default-none")]
    for (fs,) in fig9_failures(steps)[1:]:
        c, k = fs
        out.append((f"{c} UAVs fail at {k}", f"hl-apf-u10-default-{c}@{k}"))
    return out


@dataclass(frozen=True, kw_only=True)
class Published:
    """A published mean to compare ours with."""

    experiment: str
    """Experiment key (`sect3.4`)."""
    key: str
    """Setting key in that experiment's grid."""
    source: str
    """Where the paper gives it (`Table 4 set 1`)."""
    description: str
    """The setting in the paper's words."""
    targets_found: float
    """Published mean number of targets found (of 20)."""
    coverage: float
    """Published mean coverage, fraction."""

    @property
    def label(self) -> str:
        """`Table 4 set 1: HL-APF, 10 UAVs, CS_ACT + cool-down`."""
        return f"{self.source}: {self.description}"


TABLE4_MECHANISMS = {"set1": "CS_ACT + cool-down", "set2": "only cool-down", "set3": "only CS_ACT"}

PUBLISHED = (
    Published(
        experiment="sect3.4",
        key="hl-apf-u10-set1-none",
        source="Table 4 set 1",
        description="HL-APF, 10 UAVs, CS_ACT + cool-down",
        targets_found=19.62,
        coverage=0.960,
    ),
    Published(
        experiment="sect3.4",
        key="hl-apf-u10-set2-none",
        source="Table 4 set 2",
        description="HL-APF, 10 UAVs, only cool-down",
        targets_found=19.5,
        coverage=0.961,
    ),
    Published(
        experiment="sect3.4",
        key="hl-apf-u10-set3-none",
        source="Table 4 set 3",
        description="HL-APF, 10 UAVs, only CS_ACT",
        targets_found=19.37,
        coverage=0.945,
    ),
    Published(
        experiment="sect3.3",
        key="hl-apf-u20-default-none",
        source="Sect. 3.3",
        description="HL-APF, 20 UAVs",
        targets_found=19.9,
        coverage=0.998,
    ),
)

Relation = Literal["greater", "similar", "not_worse"]


@dataclass(frozen=True, kw_only=True)
class Claim:
    """An ordering the paper states: `left` RELATION `right` in `metric` (paired by seed)."""

    experiment: str
    """Experiment key."""
    source: str
    """Where the paper says it."""
    left: str
    """Setting key."""
    right: str
    """Setting key."""
    metric: Literal["targets_found", "coverage"]
    """Final value compared."""
    relation: Relation
    """greater: mean difference > 0; similar: |difference| within the tolerance;
    not_worse: difference >= -tolerance."""


def _both(
    experiment: str, source: str, left: str, right: str, relation: Relation
) -> tuple[Claim, Claim]:
    return (
        Claim(
            experiment=experiment,
            source=source,
            left=left,
            right=right,
            metric="targets_found",
            relation=relation,
        ),
        Claim(
            experiment=experiment,
            source=source,
            left=left,
            right=right,
            metric="coverage",
            relation=relation,
        ),
    )


def paper_claims(steps: int = PAPER_STEPS) -> tuple[Claim, ...]:
    """Every ordering Section 3 claims, in the order of the text."""
    f = [key for _, key in fig9_keys(steps)]  # none, @50, @100, @150, @200
    s34 = "sect3.4"
    return (
        *_both("sect3.2", "Fig. 5", "hl-apf-u10-default-none", "iapf-u10-default-none", "greater"),
        *_both(
            "sect3.2", "Fig. 5", "hl-apf-u10-default-none", "hapf-aco-u10-default-none", "greater"
        ),
        *_both(
            "sect3.3", "Fig. 7", "hl-apf-u15-default-none", "hl-apf-u10-default-none", "greater"
        ),
        *_both(
            "sect3.3", "Fig. 7", "hl-apf-u20-default-none", "hl-apf-u15-default-none", "greater"
        ),
        *_both(
            "sect3.3", "Fig. 8", "hl-apf-u10-default-none", "iapf-u20-default-none", "not_worse"
        ),
        *_both(
            "sect3.3", "Fig. 8", "hl-apf-u10-default-none", "hapf-aco-u20-default-none", "not_worse"
        ),
        Claim(
            experiment=s34,
            source="Table 4, sets 1 vs 2",
            left="hl-apf-u10-set1-none",
            right="hl-apf-u10-set2-none",
            metric="targets_found",
            relation="greater",
        ),
        Claim(
            experiment=s34,
            source="Table 4, sets 1 vs 2",
            left="hl-apf-u10-set1-none",
            right="hl-apf-u10-set2-none",
            metric="coverage",
            relation="similar",
        ),
        *_both(
            s34, "Table 4, sets 1 vs 3", "hl-apf-u10-set1-none", "hl-apf-u10-set3-none", "greater"
        ),
        *_both("sect3.5", "Fig. 9", f[2], f[1], "greater"),
        *_both("sect3.5", "Fig. 9", f[3], f[2], "greater"),
        *_both("sect3.5", "Fig. 9", f[4], f[3], "greater"),
        *_both("sect3.5", "Fig. 9", f[4], f[0], "similar"),
    )
