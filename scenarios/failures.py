"""UAV failures of a run (Sect. 3.5): which UAVs fail when, drawn from the seed; and outages.

An outage (`Outage`, `--outage UAV@STEP:BACK`) is not in the paper: a UAV out of
the mission for a while and back, as a vehicle whose link was lost and that
came back is re-admitted by `gcs serve` (docs/model.md, "Outages and rejoins").
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from scenarios.model import Scenario
from scenarios.seeding import Stream, check_seed, rng


def failure_schedule(scenario: Scenario, seed: int) -> dict[int, list[int]]:
    """Iteration -> UAV indices that fail then; which ones is drawn from the seed."""
    if not scenario.failures:  # nothing to draw (the stream is the failures' alone)
        check_seed(seed)
        return {}
    gen = rng(seed, Stream.FAILURE)
    remaining = list(range(scenario.uavs.count))
    out: dict[int, list[int]] = {}
    for f in sorted(scenario.failures, key=lambda f: f.step):
        picked = sorted(int(i) for i in gen.choice(remaining, size=f.count, replace=False))
        remaining = [i for i in remaining if i not in picked]
        out.setdefault(f.step, []).extend(picked)
    return out


_OUTAGE = re.compile(r"^\s*(\d+)\s*@\s*(\d+)\s*:\s*(\d+)\s*$")


def parse_outage(text: str) -> tuple[int, int, int]:
    """`2@40:55` -> (2, 40, 55): UAV 2 out from step 40, back at step 55 (ValueError if not)."""
    m = _OUTAGE.match(text)
    if not m:
        raise ValueError(f"{text!r}: expected UAV@STEP:BACK, e.g. 2@40:55")
    return int(m.group(1)), int(m.group(2)), int(m.group(3))


@dataclass(frozen=True, kw_only=True)
class OutageSchedule:
    """The scenario's outages by step: who goes out and who comes back at each iteration."""

    out: dict[int, list[int]]
    """Iteration -> UAV indices out from it."""
    back: dict[int, list[int]]
    """Iteration -> UAV indices in again from it."""

    @classmethod
    def of(cls, scenario: Scenario) -> OutageSchedule:
        """The schedule of `scenario.outages` (UAV lists in index order)."""
        out: dict[int, list[int]] = {}
        back: dict[int, list[int]] = {}
        for o in scenario.outages:
            out.setdefault(o.step, []).append(o.uav)
            back.setdefault(o.back, []).append(o.uav)
        return cls(
            out={k: sorted(v) for k, v in out.items()},
            back={k: sorted(v) for k, v in back.items()},
        )
