"""Beyond the paper: the horizon planner against each of the paper's planners, paired by seed.

The experiments are `paper.OURS` (the paper's mission with 10 and 20 UAVs, with
and without 4 failures at step 100, and the unseen layouts). Every setting of
the horizon planner is compared with the same setting (UAVs, failures, seeds)
of each other planner by the paired difference of the final targets found
and coverage (known threats counted, the reading compared with the paper's),
with its t-based 95 % interval (`checks.paired_difference`): "wins" means the
interval lies above zero.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from gcs.experiments.checks import paired_difference
from gcs.experiments.paper import OURS, PLANNERS_BEYOND
from gcs.experiments.record import PAPER_COVERAGE
from gcs.experiments.results import SettingResults
from gcs.experiments.stats import Describe
from protocol.states import Planner

NEW_PLANNER = PLANNERS_BEYOND[0]
"""The planner compared: `horizon`."""
Metric = Literal["targets_found", "coverage"]
METRICS: tuple[Metric, ...] = ("targets_found", "coverage")


@dataclass(frozen=True, kw_only=True)
class Comparison:
    """`left` (the horizon planner) minus `right` (another planner) in one setting."""

    experiment: str
    """Experiment key (`beyond`, `unseen-1`, ...)."""
    left: SettingResults
    """The horizon planner's setting."""
    right: SettingResults
    """The other planner's, with the same UAVs, failures and seeds."""
    metric: Metric
    """Final value compared (coverage: known threats counted)."""
    difference: Describe
    """left - right over the shared seeds."""

    @property
    def verdict(self) -> Literal["wins", "loses", "tie"]:
        """wins: the interval is above zero; loses: below; tie otherwise (or too few runs)."""
        lo, hi = self.difference.ci_low, self.difference.ci_high
        if lo is not None and lo > 0:
            return "wins"
        if hi is not None and hi < 0:
            return "loses"
        return "tie"


def _twin(
    r: SettingResults, planner: Planner, pool: Sequence[SettingResults]
) -> SettingResults | None:
    """The setting of `planner` with `r`'s UAVs, override set and failures."""
    s = r.setting
    for o in pool:
        t = o.setting
        if (t.planner, t.uavs, t.set_name, t.failures) == (planner, s.uavs, s.set_name, s.failures):
            return o
    return None


def comparisons(results: Mapping[str, Sequence[SettingResults]]) -> list[Comparison]:
    """Every horizon setting of `paper.OURS` against each other planner, both metrics."""
    out: list[Comparison] = []
    for exp in OURS:
        pool = results.get(exp, ())
        for left in (r for r in pool if r.setting.planner == NEW_PLANNER):
            for planner in PLANNERS_BEYOND[1:]:
                right = _twin(left, planner, pool)
                if right is None:
                    continue
                for metric in METRICS:
                    column = PAPER_COVERAGE if metric == "coverage" else metric
                    out.append(
                        Comparison(
                            experiment=exp,
                            left=left,
                            right=right,
                            metric=metric,
                            difference=paired_difference(left, right, column),
                        )
                    )
    return out
