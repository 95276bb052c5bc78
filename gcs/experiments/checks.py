"""Compare our results with the paper's: published means and published orderings.

Orderings are judged on paired differences: every setting runs the same seeds,
so `left - right` is computed run by run on the seeds both have, and its mean
and t-based 95 % interval say whether the ordering holds and whether the
difference is distinguishable from zero with this many runs. This removes
the mission-to-mission spread that unpaired means would carry.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from gcs.experiments.paper import COVERAGE_TOLERANCE, TARGETS_TOLERANCE, Claim, Published
from gcs.experiments.record import PAPER_COVERAGE
from gcs.experiments.results import SettingResults
from gcs.experiments.stats import Describe, describe


def tolerance(metric: str) -> float:
    """How close counts as equal: 0.3 targets, 2 points of coverage."""
    return COVERAGE_TOLERANCE if metric == "coverage" else TARGETS_TOLERANCE


@dataclass(frozen=True, kw_only=True)
class NumberCheck:
    """Our mean next to a published mean."""

    published: Published
    """The paper's number."""
    targets: Describe
    """Our targets found."""
    coverage: Describe
    """Our coverage in the reading compared with the paper's (`PAPER_COVERAGE`), fraction."""
    coverage_sensed: Describe
    """Our coverage of cells sensed only (eq. 2 as written), fraction."""

    @property
    def targets_gap(self) -> float | None:
        """Ours minus the paper's, targets."""
        return (
            None if self.targets.mean is None else self.targets.mean - self.published.targets_found
        )

    @property
    def coverage_gap_points(self) -> float | None:
        """Ours minus the paper's, points of coverage."""
        if self.coverage.mean is None:
            return None
        return 100.0 * (self.coverage.mean - self.published.coverage)

    @property
    def within_tolerance(self) -> bool:
        """Both means within 0.3 targets and 2 points."""
        t, c = self.targets_gap, self.coverage_gap_points
        return (
            t is not None
            and c is not None
            and abs(t) <= TARGETS_TOLERANCE
            and abs(c) <= 100.0 * COVERAGE_TOLERANCE
        )


@dataclass(frozen=True, kw_only=True)
class ClaimCheck:
    """A published ordering judged on our paired runs."""

    claim: Claim
    """What the paper says."""
    difference: Describe
    """left - right over the shared seeds."""

    @property
    def holds(self) -> bool | None:
        """Whether our mean difference agrees with the claim (None: no data)."""
        d = self.difference.mean
        if d is None:
            return None
        tol = tolerance(self.claim.metric)
        if self.claim.relation == "greater":
            return d > 0
        if self.claim.relation == "similar":
            return abs(d) <= tol
        return d >= -tol

    @property
    def significant(self) -> bool | None:
        """For `greater`: the interval excludes 0 (None if it cannot be judged)."""
        lo, hi = self.difference.ci_low, self.difference.ci_high
        if lo is None or hi is None:
            return None
        if self.claim.relation == "greater":
            return lo > 0
        if self.claim.relation == "similar":
            tol = tolerance(self.claim.metric)
            return -tol <= lo and hi <= tol
        return lo >= -tolerance(self.claim.metric)


def check_number(published: Published, res: SettingResults) -> NumberCheck:
    """Our means for a published number."""
    return NumberCheck(
        published=published,
        targets=res.describe("targets_found"),
        coverage=res.describe(PAPER_COVERAGE),
        coverage_sensed=res.describe("coverage"),
    )


def paired_difference(left: SettingResults, right: SettingResults, metric: str) -> Describe:
    """left - right, run by run, over the seeds both have."""
    a, b = left.by_seed(), right.by_seed()
    seeds = sorted(set(a) & set(b))
    diffs = [float(a[s].finals[metric] or 0) - float(b[s].finals[metric] or 0) for s in seeds]
    return describe(np.array(diffs, dtype=np.float64))


def check_claim(claim: Claim, by_key: Mapping[str, SettingResults]) -> ClaimCheck:
    """Judge one ordering (a coverage claim in the reading compared with the paper's)."""
    metric = PAPER_COVERAGE if claim.metric == "coverage" else claim.metric
    return ClaimCheck(
        claim=claim,
        difference=paired_difference(by_key[claim.left], by_key[claim.right], metric),
    )


def check_all(
    published: Sequence[Published],
    claims: Sequence[Claim],
    results: Mapping[str, Sequence[SettingResults]],
) -> tuple[list[NumberCheck], list[ClaimCheck]]:
    """Every published number and ordering against `results` (experiment -> settings)."""
    index = {exp: {r.key: r for r in rs} for exp, rs in results.items()}
    numbers = [check_number(p, index[p.experiment][p.key]) for p in published]
    orders = [check_claim(c, index[c.experiment]) for c in claims]
    return numbers, orders
